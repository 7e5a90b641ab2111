"""Does the song's tempo come out at a dancer's level, on songs as a user gives them?

    python bench/tempo.py [--seconds 120] [--out bench/reports/tempo.md]

- **Songs with exact tempo maps** (``music/sectoid``, their ``notes.mid``): the first ``--seconds`` of each, as
  it is and stretched 0.6-1.5x (librosa's time stretch, pitch kept). The true tempo is the map's (the median
  beat interval over the excerpt) times the rate, 57-225 BPM in all. Hit: within 4 %.
- **The ballroom pairs' songs** (``dance/dance_with_melody``, 90 s from the dance's start), at 0.8x and 1.25x,
  against the tempo found at 1x times the rate (the estimate must move with the song), with the pair's style
  and without one; and how often the tempo found without a style is the style's level (the tempo found with
  it, at 1x, 0.8x and 1.25x: a slowed waltz read at its crotchets, not its quavers).

Each row gives the app's estimator (:func:`core.features.tempo.estimate_tempo`) beside librosa's tracker with
its defaults (what the app used before: a prior at 120 BPM). A benchmark prints; it never asserts.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np  # noqa: E402
from _common import ROOT, load_average, machine, table

from core.paths import data_root  # noqa: E402

RATES = (0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.25, 1.4, 1.5)
PAIR_RATES = (0.8, 1.25)
STYLES = {"C": "cha-cha", "R": "rumba", "T": "tango", "W": "waltz"}


def envelope(y, sr):
    from core.features.beats import BEAT_HOP, _onset_strength
    return _onset_strength(y, sr, BEAT_HOP), sr / BEAT_HOP


def stretched(y, rate):
    import librosa
    return y if rate == 1.0 else librosa.effects.time_stretch(y, rate=rate).astype(np.float32)


def old_tracker(env, fps) -> float:
    import librosa
    _, frames = librosa.beat.beat_track(onset_envelope=env, sr=fps, hop_length=1, start_bpm=120.0, units="frames")
    return float(60.0 / np.median(np.diff(frames / fps))) if len(frames) > 1 else float("nan")


def new_tracker(env, fps, style=None) -> float:
    from core.features.tempo import estimate_tempo
    est = estimate_tempo(env, fps, style=style)
    return est.bpm if est is not None else float("nan")


def hit(est, true, tol=0.04) -> bool:
    return bool(np.isfinite(est) and abs(est / true - 1.0) <= tol)


def fold(est, true) -> str:
    r = est / true
    for name, v in (("x2", 2.0), ("x1/2", 0.5), ("x3/2", 1.5), ("x2/3", 2 / 3), ("x3", 3.0), ("x1/3", 1 / 3)):
        if abs(r / v - 1) <= 0.04:
            return name
    return f"x{r:.2f}"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="excerpt of each tempo-map song (default 120)")
    ap.add_argument("--pairs", type=int, default=0, help="only the first N pairs (default all)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "tempo.md"))
    args = ap.parse_args(argv)
    import json

    from core.features import load_audio
    from core.features.beats import tempo_map_beats
    t0 = time.perf_counter()
    out = ["# Song tempo at a dancer's level", "", f"`python bench/tempo.py --seconds {args.seconds:g}`", ""]

    # --- songs with tempo maps ---
    rows, new_hits, old_hits, misses = [], [], [], []
    sect = data_root() / "music" / "sectoid"
    for song in sorted(p.name for p in sect.iterdir() if (p / "notes.mid").exists()):
        clip = load_audio(sect / song / "mix.ogg")
        y = clip.samples[: int(args.seconds * clip.sr)]
        beats = tempo_map_beats(sect / song / "notes.mid", duration=len(y) / clip.sr)
        base = 60.0 / float(np.median(np.diff(beats)))
        cells = [song, f"{base:.1f}"]
        for rate in RATES:
            env, fps = envelope(stretched(y, rate), clip.sr)
            true = base * rate
            new, old = new_tracker(env, fps), old_tracker(env, fps)
            new_hits.append(hit(new, true))
            old_hits.append(hit(old, true))
            if not hit(new, true):
                misses.append(f"{song} at {rate:g}x: {new:.1f} for {true:.1f} ({fold(new, true)})")
            cells.append(f"{new:.0f}{'' if hit(new, true) else '*'} / {old:.0f}{'' if hit(old, true) else '*'}")
        rows.append(cells)
        print(f"{song} done ({time.perf_counter() - t0:.0f} s)", flush=True)
    out += ["## Songs with exact tempo maps (sectoid), stretched", "",
            "Each cell: this estimator / librosa's tracker with its defaults, BPM; `*` misses the true tempo "
            "(the map's times the rate) by more than 4 %.", "",
            table(["song", "map BPM"] + [f"{r:g}x" for r in RATES], rows), "",
            f"Within 4 % of the true tempo: **{np.mean(new_hits):.1%}** of {len(new_hits)} "
            f"(librosa's defaults: {np.mean(old_hits):.1%}).", ""]
    if misses:
        out += ["Missed: " + "; ".join(misses) + ".", ""]

    # --- ballroom pairs ---
    pairs_dir = data_root() / "dance" / "dance_with_melody"
    folders = sorted(p for p in pairs_dir.iterdir() if (p / "audio.mp3").exists())
    if args.pairs:
        folders = folders[: args.pairs]
    per_style: dict[str, dict[str, list]] = {}
    prow, pmiss = [], []
    for f in folders:
        style = STYLES[f.name.split("_")[1]]
        cfg = json.loads((f / "config.json").read_text())
        clip = load_audio(f / "audio.mp3")
        s = int(cfg["start_position"] / 25 * clip.sr)
        y = clip.samples[s: s + 90 * clip.sr]
        env1, fps = envelope(y, clip.sr)
        at1 = {"styled": new_tracker(env1, fps, style), "unstyled": new_tracker(env1, fps),
               "librosa": old_tracker(env1, fps)}
        cells = [f.name, style, f"{at1['styled']:.1f}", f"{at1['unstyled']:.1f}", f"{at1['librosa']:.1f}"]
        d = per_style.setdefault(style, {"styled": [], "unstyled": [], "librosa": [], "bpm": [], "level": []})
        d["bpm"].append(at1["styled"])
        d["level"].append(hit(at1["unstyled"], at1["styled"]))
        for rate in PAIR_RATES:
            env, _ = envelope(stretched(y, rate), clip.sr)
            got = {"styled": new_tracker(env, fps, style), "unstyled": new_tracker(env, fps),
                   "librosa": old_tracker(env, fps)}
            d["level"].append(hit(got["unstyled"], got["styled"]))
            for k, v in got.items():
                ok = hit(v, at1[k] * rate)
                d[k].append(ok)
                if k == "styled" and not ok:
                    pmiss.append(f"{f.name} at {rate:g}x: {v:.1f} for {at1[k] * rate:.1f} ({fold(v, at1[k] * rate)})")
            cells.append(" / ".join(f"{got[k]:.0f}{'' if hit(got[k], at1[k] * rate) else '*'}"
                                    for k in ("styled", "unstyled", "librosa")))
        prow.append(cells)
    print(f"pairs done ({time.perf_counter() - t0:.0f} s)", flush=True)
    srows = []
    for style, d in sorted(per_style.items()):
        srows.append([style, len(d["bpm"]), f"{np.median(d['bpm']):.1f}", f"{np.mean(d['styled']):.0%}",
                      f"{np.mean(d['unstyled']):.0%}", f"{np.mean(d['librosa']):.0%}", f"{np.mean(d['level']):.0%}"])
    allk = {k: [x for d in per_style.values() for x in d[k]] for k in ("styled", "unstyled", "librosa", "level")}
    srows.append(["all", sum(len(d["bpm"]) for d in per_style.values()),
                  f"{np.median([x for d in per_style.values() for x in d['bpm']]):.1f}",
                  f"{np.mean(allk['styled']):.0%}", f"{np.mean(allk['unstyled']):.0%}", f"{np.mean(allk['librosa']):.0%}",
                  f"{np.mean(allk['level']):.0%}"])
    out += ["## Ballroom pairs' songs at 0.8x and 1.25x", "",
            "Share of the stretched songs whose tempo is within 4 % of the tempo found at 1x times the rate: with "
            "the pair's style, without a style, and librosa's tracker with its defaults. Last column: share of the "
            "songs at 1x, 0.8x and 1.25x whose tempo without a style is within 4 % of the one with it (the "
            "style's level).", "",
            table(["style", "songs", "median BPM at 1x (styled)", "styled", "no style", "librosa defaults",
                   "no style at the style's level"], srows),
            ""]
    if pmiss:
        out += ["Moved to another level (styled): " + "; ".join(pmiss) + ".", ""]
    out += ["<details><summary>per song: BPM at 1x (styled, no style, librosa), then at 0.8x and 1.25x "
            "(styled / no style / librosa)</summary>", "",
            table(["song", "style", "1x styled", "1x none", "1x librosa", "0.8x", "1.25x"], prow), "", "</details>", "",
            f"{machine()}; {load_average()}; {time.perf_counter() - t0:.0f} s."]
    text = "\n".join(out) + "\n"
    print(text)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
