"""Does the song's tempo come out at a dancer's level, and does that level follow the song's rate?

    python bench/tempo.py [--seconds 120] [--cache DIR] [--out bench/reports/tempo.md]

- **Songs with exact tempo maps** (``music/sectoid``, their ``notes.mid``): the first ``--seconds`` of each,
  stretched 0.6x, 0.7x, ..., 1.5x (librosa's time stretch, pitch kept). The true tempo is the map's (the median
  beat interval over the excerpt) times the rate, 57-225 BPM in all. Hit: within 4 %. Flip: two neighbouring
  rates of one song found at different octaves of the true tempo (the rounded log2 of found / true differs), the
  jump the tempo lock turns into a dancer suddenly twice as fast.
- **The ballroom pairs' songs** (``dance/dance_with_melody``, 90 s from the dance's start), at 0.8x and 1.25x,
  against the tempo found at 1x times the rate (the estimate must move with the song), with the pair's style
  and without one; flips are a stretched version found at another octave than 1x times the rate; and how often
  the tempo found without a style is the style's level (the tempo found with it, at 1x, 0.8x and 1.25x).
- **The pairs' whole songs** at 0.8x, 0.9x, 1x, 1.1x and 1.25x without a style (the app reads the whole song a
  user opens): octave flips between neighbouring rates, and whether 0.8x and 1.25x agree.
- **The live tempo** (:func:`core.live.tempo.estimate_live_tempo`, no style) on the 4 s windows it hears, one a
  second: the sectoid songs' first 60 s at 1x against their maps, and click tracks at 60-200 BPM.

Each row gives the app's estimator (:func:`core.features.tempo.estimate_tempo`) beside librosa's tracker with
its defaults (what the app used before: a prior at 120 BPM). ``--cache`` keeps the onset envelopes of the
stretched songs (derived numbers, outside the repository: the ballroom songs carry no license) so that a change
of the level rule is measured again in seconds. A benchmark prints; it never asserts.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np  # noqa: E402
from _common import ROOT, load_average, machine, table, write_report

from core.paths import data_root  # noqa: E402

RATES = tuple(round(0.6 + 0.1 * i, 1) for i in range(10))
PAIR_RATES = (0.8, 1.25)
STYLES = {"C": "cha-cha", "R": "rumba", "T": "tango", "W": "waltz"}
PAIR_SECONDS = 90


def envelope(y, sr):
    from core.features.beats import BEAT_HOP, _onset_strength
    return _onset_strength(y, sr, BEAT_HOP), sr / BEAT_HOP


def stretched(y, rate):
    import librosa
    return y if rate == 1.0 else librosa.effects.time_stretch(y, rate=rate).astype(np.float32)


def cached_envelopes(cache: Path | None, key: str, load, rates) -> tuple[dict[float, np.ndarray], float]:
    """{rate: onset envelope} of the audio ``load()`` gives, stretched to each rate, and the envelope's fps;
    read from ``cache/key.npz`` when it holds them."""
    path = cache / f"{key}.npz" if cache is not None else None
    if path is not None and path.exists():
        z = np.load(path)
        if all(f"r{r:g}" in z for r in rates):
            return {r: z[f"r{r:g}"] for r in rates}, float(z["fps"])
    y, sr = load()
    envs = {}
    for r in rates:
        envs[r], fps = envelope(stretched(y, r), sr)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez(path, fps=fps, **{f"r{r:g}": e for r, e in envs.items()})
    return envs, fps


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


def octave(est, true) -> int:
    """The octave of the true tempo the estimate is nearest (0: the true level, 1: its double, -1: its half)."""
    return int(np.round(np.log2(est / true))) if np.isfinite(est) and est > 0 else 99


def flips(estimates, trues) -> int:
    """Neighbouring entries found at different octaves of their true tempi."""
    k = [octave(e, t) for e, t in zip(estimates, trues, strict=True)]
    return int(sum(a != b for a, b in zip(k, k[1:], strict=False)))


def fold(est, true) -> str:
    r = est / true
    for name, v in (("x2", 2.0), ("x1/2", 0.5), ("x3/2", 1.5), ("x2/3", 2 / 3), ("x3", 3.0), ("x1/3", 1 / 3)):
        if abs(r / v - 1) <= 0.04:
            return name
    return f"x{r:.2f}"


def mark(est, true) -> str:
    return f"{est:.0f}{'' if hit(est, true) else '*'}"


def sectoid_section(seconds: float, cache: Path | None) -> list[str]:
    from core.features import load_audio
    from core.features.beats import tempo_map_beats

    rows, hits, old_hits, misses, n_flips, old_flips = [], [], [], [], 0, 0
    sect = data_root() / "music" / "sectoid"
    for song in sorted(p.name for p in sect.iterdir() if (p / "notes.mid").exists()):
        def load(song=song):
            clip = load_audio(sect / song / "mix.ogg")
            return clip.samples[: int(seconds * clip.sr)], clip.sr
        envs, fps = cached_envelopes(cache, f"sectoid_{song}_{seconds:g}s", load, RATES)
        length = len(envs[1.0]) / fps
        beats = tempo_map_beats(sect / song / "notes.mid", duration=length)
        base = 60.0 / float(np.median(np.diff(beats)))
        trues = [base * r for r in RATES]
        new = [new_tracker(envs[r], fps) for r in RATES]
        old = [old_tracker(envs[r], fps) for r in RATES]
        hits += [hit(e, t) for e, t in zip(new, trues, strict=True)]
        old_hits += [hit(e, t) for e, t in zip(old, trues, strict=True)]
        misses += [f"{song} at {r:g}x: {e:.1f} for {t:.1f} ({fold(e, t)})"
                   for r, e, t in zip(RATES, new, trues, strict=True) if not hit(e, t)]
        f_new, f_old = flips(new, trues), flips(old, trues)
        n_flips, old_flips = n_flips + f_new, old_flips + f_old
        rows.append([song, f"{base:.1f}"] + [f"{mark(e, t)} / {mark(o, t)}" for e, o, t in zip(new, old, trues,
                                                                                             strict=True)]
                    + [f"{f_new} / {f_old}"])
    out = ["## Songs with exact tempo maps (sectoid), stretched, no style named", "",
           "Each cell: this estimator / librosa's tracker with its defaults, BPM; `*` misses the true tempo "
           "(the map's times the rate) by more than 4 %. Flips: neighbouring rates found at different octaves.", "",
           table(["song", "map BPM"] + [f"{r:g}x" for r in RATES] + ["flips"], rows), "",
           f"Within 4 % of the true tempo: **{np.mean(hits):.1%}** of {len(hits)} (librosa's defaults: "
           f"{np.mean(old_hits):.1%}); octave flips between neighbouring rates: **{n_flips}** (librosa's defaults: "
           f"{old_flips}).", ""]
    if misses:
        out += ["Missed: " + "; ".join(misses) + ".", ""]
    return out


def pairs_section(cache: Path | None, n_pairs: int) -> list[str]:
    from core.features import load_audio

    pairs_dir = data_root() / "dance" / "dance_with_melody"
    folders = sorted(p for p in pairs_dir.iterdir() if (p / "audio.mp3").exists())
    folders = folders[:n_pairs] if n_pairs else folders
    rates = (1.0, *PAIR_RATES)
    per_style: dict[str, dict[str, list]] = {}
    prow, pmiss = [], []
    for f in folders:
        style = STYLES[f.name.split("_")[1]]

        def load(f=f):
            cfg = json.loads((f / "config.json").read_text())
            clip = load_audio(f / "audio.mp3")
            s = int(cfg["start_position"] / 25 * clip.sr)
            return clip.samples[s: s + PAIR_SECONDS * clip.sr], clip.sr
        envs, fps = cached_envelopes(cache, f"pair_{f.name}_{PAIR_SECONDS}s", load, rates)
        got = {r: {"styled": new_tracker(envs[r], fps, style), "unstyled": new_tracker(envs[r], fps),
                   "librosa": old_tracker(envs[r], fps)} for r in rates}
        d = per_style.setdefault(style, {k: [] for k in ("styled", "unstyled", "librosa", "level", "bpm")}
                                 | {f"flips_{k}": 0 for k in ("styled", "unstyled", "librosa")})
        d["bpm"].append(got[1.0]["styled"])
        d["level"] += [hit(got[r]["unstyled"], got[r]["styled"]) for r in rates]
        cells = [f.name, style] + [f"{got[1.0][k]:.1f}" for k in ("styled", "unstyled", "librosa")]
        for k in ("styled", "unstyled", "librosa"):
            trues = [got[1.0][k] * r for r in (PAIR_RATES[0], 1.0, PAIR_RATES[1])]
            found = [got[r][k] for r in (PAIR_RATES[0], 1.0, PAIR_RATES[1])]
            d[f"flips_{k}"] += flips(found, trues)
            d[k] += [hit(got[r][k], got[1.0][k] * r) for r in PAIR_RATES]
        for r in PAIR_RATES:
            want = got[1.0]["styled"] * r
            if not hit(got[r]["styled"], want):
                pmiss.append(f"{f.name} at {r:g}x: {got[r]['styled']:.1f} for {want:.1f} "
                             f"({fold(got[r]['styled'], want)})")
            cells.append(" / ".join(mark(got[r][k], got[1.0][k] * r) for k in ("styled", "unstyled", "librosa")))
        prow.append(cells)

    def row(name, ds):
        cat = {k: [x for d in ds for x in d[k]] for k in ("styled", "unstyled", "librosa", "level", "bpm")}
        fl = {k: sum(d[f"flips_{k}"] for d in ds) for k in ("styled", "unstyled", "librosa")}
        return [name, len(cat["bpm"]), f"{np.median(cat['bpm']):.1f}"] + \
            [f"{np.mean(cat[k]):.0%} / {fl[k]}" for k in ("styled", "unstyled", "librosa")] + \
            [f"{np.mean(cat['level']):.0%}"]
    srows = [row(style, [d]) for style, d in sorted(per_style.items())] + [row("all", list(per_style.values()))]
    out = ["## Ballroom pairs' songs at 0.8x and 1.25x", "",
           "Each cell: the share of the stretched songs whose tempo is within 4 % of the tempo found at 1x times "
           "the rate / the octave flips (0.8x-1x and 1x-1.25x found at different octaves of 1x times the rate): "
           "with the pair's style, without a style, and librosa's tracker with its defaults. Last column: share of "
           "the songs at 1x, 0.8x and 1.25x whose tempo without a style is within 4 % of the one with it (the "
           "style's level).", "",
           table(["style", "songs", "median BPM at 1x (styled)", "styled", "no style", "librosa defaults",
                  "no style at the style's level"], srows), ""]
    if pmiss:
        out += ["Moved to another level (styled): " + "; ".join(pmiss) + ".", ""]
    out += ["<details><summary>per song: BPM at 1x (styled, no style, librosa), then at 0.8x and 1.25x "
            "(styled / no style / librosa)</summary>", "",
            table(["song", "style", "1x styled", "1x none", "1x librosa", "0.8x", "1.25x"], prow), "",
            "</details>", ""]
    return out


WHOLE_RATES = (0.8, 0.9, 1.0, 1.1, 1.25)


def whole_songs_section(cache: Path | None, n_pairs: int) -> list[str]:
    """The pairs' whole songs, as the app and the quality check's tempo row read a song (all of it), at five
    neighbouring rates: without a style, the octave of the tempo found against the styled level at 1x times the
    rate at each rate, the flips between neighbouring rates and whether 0.8x and 1.25x agree (what the tempo
    check's ratio compares)."""
    from core.features import load_audio

    pairs_dir = data_root() / "dance" / "dance_with_melody"
    folders = sorted(p for p in pairs_dir.iterdir() if (p / "audio.mp3").exists())
    folders = folders[:n_pairs] if n_pairs else folders
    n_flips, ends, at_level, rows = 0, 0, [], []
    for f in folders:
        style = STYLES[f.name.split("_")[1]]

        def load(f=f):
            clip = load_audio(f / "audio.mp3")
            return clip.samples, clip.sr
        envs, fps = cached_envelopes(cache, f"whole_{f.name}", load, WHOLE_RATES)
        found = [new_tracker(envs[r], fps) for r in WHOLE_RATES]
        level = new_tracker(envs[1.0], fps, style)
        trues = [level * r for r in WHOLE_RATES]
        octs = [octave(e, t) for e, t in zip(found, trues, strict=True)]
        at_level += [o == 0 for o in octs]
        fl = flips(found, trues)
        n_flips += fl
        ends += octs[0] != octs[-1]
        if fl:
            rows.append([f.name, style, f"{level:.1f}"] + [f"{e:.0f} ({o:+d})" for e, o in zip(found, octs,
                                                                                            strict=True)])
    out = ["## The pairs' whole songs at five rates, no style named", "",
           "The whole song, as the app reads a song a user opens and as the quality check's tempo row reads the "
           "stretched test songs. Octave: of the tempo found against the style's level at 1x times the rate (0: "
           "that level, +1 its double).", "",
           f"Octave flips between neighbouring rates ({', '.join(f'{r:g}x' for r in WHOLE_RATES)}): **{n_flips}** "
           f"over {len(folders)} songs; 0.8x and 1.25x at different octaves: **{ends}** of {len(folders)}; at the "
           f"style's level: {np.mean(at_level):.0%} of {len(at_level)}.", ""]
    if rows:
        out += [table(["song with a flip", "style", "styled 1x BPM"] + [f"{r:g}x" for r in WHOLE_RATES], rows), ""]
    return out


LIVE_WINDOW_S = 4.0
CLICK_BPMS = (60, 75, 90, 110, 130, 150, 175, 200)


def live_share(y, sr, true) -> float:
    """The share of the 4 s windows (one a second) whose live tempo is within 4 % of ``true``."""
    from core.features.beats import BEAT_HOP, _onset_strength
    from core.live.tempo import estimate_live_tempo

    n = int(LIVE_WINDOW_S * sr)
    found = [estimate_live_tempo(_onset_strength(y[s: s + n], sr, BEAT_HOP), sr / BEAT_HOP).bpm
             for s in range(0, len(y) - n + 1, sr)]
    return float(np.mean([hit(f, true) for f in found]))


def click_train(bpm, sr, seconds=16.0):
    t = np.arange(int(0.03 * sr)) / sr
    click = (0.8 * np.sin(2 * np.pi * 1500 * t) * np.exp(-t * 120)).astype(np.float32)
    y = np.zeros(int(seconds * sr), np.float32)
    for b in np.arange(0.0, seconds - 1e-9, 60.0 / bpm):
        i = int(round(b * sr))
        y[i:i + click.size] += click[:y.size - i]
    return y


def live_section() -> list[str]:
    from core.features import load_audio
    from core.features.beats import tempo_map_beats

    sect = data_root() / "music" / "sectoid"
    rows = []
    for song in sorted(p.name for p in sect.iterdir() if (p / "notes.mid").exists()):
        clip = load_audio(sect / song / "mix.ogg")
        y = clip.samples[: 60 * clip.sr]
        true = 60.0 / float(np.median(np.diff(tempo_map_beats(sect / song / "notes.mid", duration=60.0))))
        rows.append([song, f"{true:.1f}", f"{live_share(y, clip.sr, true):.0%}"])
    clicks = [live_share(click_train(b, 16000), 16000, b) for b in CLICK_BPMS]
    rows.append([f"clicks {CLICK_BPMS[0]}-{CLICK_BPMS[-1]} BPM", "", f"{np.mean(clicks):.0%}"])
    return ["## The live tempo on 4 s windows", "",
            "Share of the windows (one a second) whose live tempo, no style named, is within 4 % of the map's.", "",
            table(["input", "map BPM", "within 4 %"], rows), ""]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=120.0, help="excerpt of each tempo-map song (default 120)")
    ap.add_argument("--pairs", type=int, default=0, help="only the first N pairs (default all)")
    ap.add_argument("--cache", default="", help="a folder outside the repository for the onset envelopes")
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "tempo.md"))
    args = ap.parse_args(argv)
    cache = Path(args.cache) if args.cache else None
    t0 = time.perf_counter()
    out = ["# Song tempo at a dancer's level", "", f"`python bench/tempo.py --seconds {args.seconds:g}`", ""]
    out += sectoid_section(args.seconds, cache)
    print(f"sectoid done ({time.perf_counter() - t0:.0f} s)", flush=True)
    out += pairs_section(cache, args.pairs)
    print(f"pairs done ({time.perf_counter() - t0:.0f} s)", flush=True)
    out += whole_songs_section(cache, args.pairs)
    print(f"whole songs done ({time.perf_counter() - t0:.0f} s)", flush=True)
    out += live_section()
    out += [f"{machine()}; {load_average()}; {time.perf_counter() - t0:.0f} s" +
            (f" (onset envelopes kept in {cache})." if cache is not None else ".")]
    text = "\n".join(out) + "\n"
    return write_report(text, args.out)


if __name__ == "__main__":
    sys.exit(main())
