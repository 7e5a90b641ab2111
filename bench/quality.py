"""Quality of a music-to-dance checkpoint on the dance corpus's test songs: the checks of the model card.

    python bench/quality.py [--checkpoint DIR] [--quick] [--steps 20] [--windows 3] [--threads 1] [--out DIR]

Runs :func:`core.evaluation.dance.run_dance_checks` (tempo following, the style from the music and from a
prompt, beat alignment beside the real dances' margin, in-betweening on the test dances and on a source no
training run sees, bones, feet, root jitter, the forecasting seam), prints the checks and writes
``report.md`` and ``results.json`` (default ``bench/reports/quality/``). ``--quick`` (one window per song, no
tempo and style-prompt checks) compares training checkpoints in a few minutes; the card's numbers come from a
full run. A benchmark prints; it never asserts. The corpus is cached in ``.cache/corpus`` (git-ignored).
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from _common import ROOT, machine

from core.evaluation.dance import DanceCheckSettings, report_markdown, run_dance_checks  # noqa: E402
from core.pipeline import Pipeline, demo_checkpoint  # noqa: E402
from core.request_settings import RequestSettings, add_options, from_options  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", help="checkpoint to measure (default: the bundled demo model)")
    ap.add_argument("--quick", action="store_true", help="one window per song, no tempo or style-prompt checks")
    ap.add_argument("--tempo", action="store_true", help="with --quick: run the tempo check anyway")
    ap.add_argument("--windows", type=int, default=None,
                    help="10 s windows per test song (default 3; 1 with --quick)")
    add_options(ap, ("sampler", "steps", "guidance_music", "guidance_text", "guide_until", "full_pass_every", "seed",
                     "tempo_lock"))
    ap.add_argument("--no-foot-cleanup", action="store_true", help="measure the dances as sampled")
    ap.add_argument("--style-prompts", action="store_true", help="with --quick: run the style-prompt check anyway")
    ap.add_argument("--tempo-context", action="store_true",
                    help="the tempo check tracks beats on 30 s of song each side of a window, not the whole song")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "quality"))
    ap.add_argument("--data-root", help="the shared data folder (default $MOFUSION_DATA or ../shared/data)")
    args = ap.parse_args(argv)

    ckpt = Path(args.checkpoint) if args.checkpoint else demo_checkpoint()
    if not ckpt.exists():
        print(f"no checkpoint at {ckpt}", file=sys.stderr)
        return 2
    pipe = Pipeline.from_checkpoint(ckpt, device="cpu", threads=args.threads)
    sampling = from_options(args, base=RequestSettings(plant_feet=not args.no_foot_cleanup))
    settings = DanceCheckSettings(sampling=sampling, windows_per_song=args.windows or (1 if args.quick else 3),
                                  tempo=args.tempo or not args.quick,
                                  style_prompts=args.style_prompts or not args.quick,
                                  oos_items=4 if args.quick else 8, click_seeds=1 if args.quick else 3,
                                  tempo_whole_song=not args.tempo_context)
    results = run_dance_checks(pipe, settings, data_root=args.data_root, cache_dir=ROOT / ".cache" / "corpus")
    results["run"]["machine"] = machine()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps(results, indent=1, default=float))
    (out / "report.md").write_text(report_markdown(results) + f"\nMachine: {machine()}. Command: "
                                   f"`python bench/quality.py {' '.join(argv or sys.argv[1:])}`.\n")
    print()
    for c in results["checks"]:
        verdict = "report" if c["passed"] is None else ("PASS" if c["passed"] else "FAIL")
        print(f"{verdict:7s} {c['name']}: {json.dumps(c['numbers'], default=float)[:300]}")
    print(f"\nreport: {out / 'report.md'}  ({results['run']['seconds']:.0f} s; {machine()})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
