"""Feet on songs outside ballroom: foot skating of the app's dances to rock songs and drum loops, beside the real
test dances played at the rates the tempo lock plays a dance at. Prints a Markdown table; asserts nothing.

    python bench/feet.py [--checkpoint DIR] [--threads 2] [--seeds 2] [--out bench/reports/feet.md]

The model was trained on ballroom (87 BPM at its median); the tempo lock makes a dance to a faster song at the
style's reference tempo and plays it up to 1.6x as fast (``core.diffusion.tempo_lock.RATE_RANGE``). The skating
ratio (``core.metrics.physical.foot_skating_ratio``: low-foot frames whose foot moves faster than a threshold)
rises with the playback rate for any motion, real dances too, so the anchor is the real test dances played 1x,
1.25x and 1.6x as fast (``core.evaluation.tempo.played_at``), the quality check's rule (real + 0.05) read at the
rate the song gives. Each song: 10 s from 20 s in (a loop: from its start), ``--seeds`` dances at the app's
defaults (tempo lock, foot cleanup), through the request path of the app (``core.evaluation.dance._Generator``).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
from _common import ROOT, load_average, machine, table, write_report

from core.paths import data_root  # noqa: E402

LOOPS = ("loop_amen_full.flac", "loop_breakbeat.flac", "loop_electric.flac", "loop_industrial.flac")
ANCHOR_RATES = (0.6, 0.8, 1.0, 1.25, 1.6)
SKATING_MARGIN = 0.05          # the quality check's feet rule: real + 0.05


def songs() -> dict[str, Path]:
    sect = data_root() / "music" / "sectoid"
    out = {p.name: p / "mix.ogg" for p in sorted(sect.iterdir()) if (p / "mix.ogg").exists()}
    out.update({name: data_root() / "music" / "loops_cc0" / name for name in LOOPS
                if (data_root() / "music" / "loops_cc0" / name).exists()})
    return out


def real_anchor() -> dict[float, float]:
    """The real test dances' mean skating ratio played at each of :data:`ANCHOR_RATES`."""
    from core.evaluation.dance import _corpus, test_windows
    from core.evaluation.tempo import played_at
    from core.metrics.physical import foot_skating_ratio
    from core.skeleton import SMPL22
    wins = test_windows(_corpus(None, ROOT / ".cache" / "corpus"), 300, 3)
    return {r: float(np.mean([foot_skating_ratio(played_at(w.source, w.start_frame, 300, r), SMPL22, 30.0)
                              for w in wins])) for r in ANCHOR_RATES}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "assets" / "demo_model"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "feet.md"))
    args = ap.parse_args(argv)
    from core.diffusion.tempo_lock import RATE_RANGE
    from core.evaluation.dance import DanceCheckSettings, _Generator
    from core.features.audio import load_audio
    from core.metrics.physical import foot_skating_ratio
    from core.pipeline import Pipeline

    t0 = time.perf_counter()
    pipe = Pipeline.from_checkpoint(args.checkpoint, threads=args.threads)
    sk, fps = pipe.skeleton, pipe.fps
    gen = _Generator(pipe, DanceCheckSettings())
    ref = pipe.reference_tempo()
    anchor = real_anchor()
    feet = [i for i, n in enumerate(sk.joint_names) if "toe" in n.lower() or "foot" in n.lower()]
    rows = []
    for name, path in songs().items():
        clip = load_audio(path)
        music = pipe.music_condition(clip)
        bpm = 60.0 / float(np.median(np.diff(music.beats))) if len(music.beats) > 1 else float("nan")
        rate = float(np.clip(bpm / ref, *RATE_RANGE)) if np.isfinite(bpm) else 1.0
        start = min(20.0, max(0.0, clip.duration - 11.0))
        got = []
        for seed in range(args.seeds):
            raw = gen(300, music, start=start, seed=seed, raw=True)[1]          # as sampled
            app = pipe.request(300, music=music, music_start=start,              # the app's request: feet planted
                               settings=gen.s.sampling.replaced(seed=seed, tempo_lock=True))
            out = pipe.sample(app).positions[0]
            got.append((foot_skating_ratio(out, sk, fps), foot_skating_ratio(raw, sk, fps),
                        float(out[:, feet, 1].min())))
        g = np.asarray(got)
        real_here = float(np.interp(rate, ANCHOR_RATES, [anchor[r] for r in ANCHOR_RATES]))
        ok = g[:, 0].mean() <= real_here + SKATING_MARGIN
        rows.append([name, f"{bpm:.0f}", f"{rate:.2f}", f"{g[:, 0].mean():.3f}", f"{g[:, 1].mean():.3f}",
                     f"{real_here:.3f}", "yes" if ok else f"no (+{g[:, 0].mean() - real_here - SKATING_MARGIN:.3f})",
                     f"{g[:, 2].min():+.3f}"])
        print(rows[-1], flush=True)
    person = gen.plausibility(0)
    text = "\n".join([
        "# Feet on songs outside ballroom", "",
        f"`python bench/feet.py --threads {args.threads} --seeds {args.seeds}`; {machine()}; {load_average()}; "
        f"{time.perf_counter() - t0:.0f} s. Reference tempo {ref:.1f} BPM; the lock's rate is the song's tempo "
        f"over it, clipped to {RATE_RANGE[0]:g}-{RATE_RANGE[1]:g}.", "",
        "The real test dances played faster (the anchor): skating " +
        ", ".join(f"{anchor[r]:.3f} at {r:g}x" for r in ANCHOR_RATES) + ".", "",
        table(["song", "BPM found", "lock's rate", "skating, with the cleanup", "as sampled",
               "real dances at that rate", "within real + 0.05", "lowest foot (m)"], rows), "",
        f"Every dance a person's: {person['plausible']} ({person['implausible']} of {person['of']} not; "
        f"{person['worst']}).", ""])
    return write_report(text, args.out)


if __name__ == "__main__":
    sys.exit(main())
