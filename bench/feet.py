"""Feet on songs outside ballroom: foot skating of the app's dances to rock songs and drum loops, beside the real
test dances played at the rates the tempo lock plays a dance at. Prints a Markdown table; asserts nothing.

    python bench/feet.py [--checkpoint DIR] [--threads 2] [--seeds 6] [--full-pass-every 1] [--out bench/reports/feet.md]

The measurement is :func:`core.evaluation.feet.feet_outside_ballroom` (the quality check's row "feet on songs
outside ballroom"): each song 10 s from 20 s in (a loop: where 10 s fit), ``--seeds`` dances through the app's
request (tempo lock, foot cleanup) and the same dances as sampled, against the real test dances played at each
song's lock rate (the skating ratio rises with the playback rate for real motion too).
"""
from __future__ import annotations

import argparse
import sys
import time

from _common import ROOT, load_average, machine, table, write_report


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", default=str(ROOT / "assets" / "demo_model"))
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=None, help="dances a song (default core.evaluation.feet.SEEDS)")
    ap.add_argument("--full-pass-every", type=int, default=None,
                    help="RequestSettings.full_pass_every of the dances (default: the request's default)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "feet.md"))
    args = ap.parse_args(argv)
    from core.diffusion.tempo_lock import RATE_RANGE
    from core.evaluation.dance import DanceCheckSettings, _corpus, _Generator, test_windows
    from core.evaluation.feet import SECONDS, SEEDS, SKATING_MARGIN, feet_outside_ballroom
    from core.pipeline import Pipeline

    args.seeds = SEEDS if args.seeds is None else args.seeds
    t0 = time.perf_counter()
    pipe = Pipeline.from_checkpoint(args.checkpoint, threads=args.threads)
    checks = DanceCheckSettings()
    if args.full_pass_every is not None:
        checks = DanceCheckSettings(sampling=checks.sampling.replaced(full_pass_every=args.full_pass_every))
    gen = _Generator(pipe, checks)
    wins = test_windows(_corpus(None, ROOT / ".cache" / "corpus"), int(round(SECONDS * pipe.fps)), 3)
    out = feet_outside_ballroom(pipe, gen, wins, seeds=args.seeds)
    rows = [[name, f"{v['bpm']:.0f}", f"{v['rate']:.2f}", f"{v['skating']:.3f}", f"{v['skating_as_sampled']:.3f}",
             f"{v['real_at_rate']:.3f}",
             "yes" if v["within"] else f"no (+{v['skating'] - v['real_at_rate'] - SKATING_MARGIN:.3f})",
             f"{v['lowest_foot_m']:+.3f}"] for name, v in out["songs"].items()]
    person = gen.plausibility(0)
    text = "\n".join([
        "# Feet on songs outside ballroom", "",
        f"`python bench/feet.py --threads {args.threads} --seeds {args.seeds}"
        f"{'' if args.full_pass_every is None else f' --full-pass-every {args.full_pass_every}'}`; {machine()}; "
        f"{load_average()}; "
        f"{time.perf_counter() - t0:.0f} s. Reference tempo {out['reference_bpm']:.1f} BPM; the lock's rate is the "
        f"song's tempo over it, clipped to {RATE_RANGE[0]:g}-{RATE_RANGE[1]:g}.", "",
        "The real test dances played faster (the anchor): skating " +
        ", ".join(f"{v:.3f} at {r}x" for r, v in out["real_at_rates"].items()) + ".", "",
        table(["song", "BPM found", "lock's rate", "skating, with the cleanup", "as sampled",
               "real dances at that rate", f"within real + {SKATING_MARGIN}", "lowest foot (m)"], rows), "",
        f"Mean over the songs: {out['skating_mean']:.3f} against the real dances' {out['real_at_rate_mean']:.3f} at "
        f"the songs' rates; {out['within']} of {out['of']} songs within the rule.", "",
        f"Every dance a person's: {person['plausible']} ({person['implausible']} of {person['of']} not; "
        f"{person['worst']}).", ""])
    return write_report(text, args.out)


if __name__ == "__main__":
    sys.exit(main())
