"""``mofusion eval``: the evaluation suite from the command line.

Two ways in::

    mofusion eval --checkpoint CKPT [--split demo:eval] --out DIR        # generate, then measure
    mofusion eval --generated DIR --reference demo:eval --out DIR        # measure given .npz files

``add_eval_parser(subparsers)`` registers the subcommand (with ``func`` set) on ``core.cli``'s parser.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _spacings(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of frame counts") from None
    if not values:
        raise argparse.ArgumentTypeError("give at least one keyframe spacing, e.g. 15,30")
    return values


def add_eval_parser(subparsers) -> argparse.ArgumentParser:
    from core.request_settings import add_options  # torch-free, like the rest of --help

    e = subparsers.add_parser(
        "eval", help="evaluate a checkpoint on a dataset split, or a folder of generated .npz motions",
        description="Measure dances: BAS (FACT and Bailando definitions), FID_k/FID_g, Div_k/Div_g, "
                    "multimodality, PFC, foot skating, bone-length consistency, symmetry, in-betweening, "
                    "forecasting, music use and attention on beats. Writes report.md, results.json and PNG "
                    "plots to --out.")
    src = e.add_argument_group("what to evaluate (a checkpoint, or --generated)")
    src.add_argument("--checkpoint", help="checkpoint folder or .safetensors file (default without --generated: "
                                          "the bundled demo model)")
    src.add_argument("--split", default="demo:eval",
                     help="data the checkpoint is evaluated on: demo:eval (held-out song and clips), demo:train, "
                          "aistpp:test, aistpp:val, or a folder of real .npz motions (default demo:eval)")
    src.add_argument("--generated", help="folder of generated .npz motions to measure instead of generating")
    src.add_argument("--reference", help="real motions for FID/diversity: a folder of .npz files or a split "
                                         "(default: the split's own real motions)")
    src.add_argument("--beats", help="JSON of music beat times (s, on the song's clock) for --generated files "
                                     "without 'audio' metadata: a list, or {file stem: list}")
    src.add_argument("--data-root", help="dataset folder (demo: the shared data folder, default $MOFUSION_DATA; "
                                         "aistpp: the AIST++ root)")
    src.add_argument("--music-dir", help="AIST++ music folder (default <data-root>/music)")
    src.add_argument("--cache-dir", help="where the parsed demo corpus is cached (default $MOFUSION_CACHE or "
                                         "~/.cache/mofusion)")
    g = e.add_argument_group("generation")
    # the request's settings the suite varies, each as RequestSettings declares it
    add_options(g, ("sampler", "steps", "eta", "guidance_music", "enforcement", "rigid", "seed"),
                helps={"seed": "item i uses seed SEED + i", "guidance_music": "music guidance weight (1 = none)"})
    g.add_argument("--plant-feet", action="store_true",
                   help="hold the feet during their contacts, as the app does (default: the network's motion)")
    g.add_argument("--device", default="auto")
    g.add_argument("--threads", type=int, help="torch CPU threads (default: all cores; on a busy machine 1 is "
                                              "often much faster)")
    m = e.add_argument_group("protocol")
    m.add_argument("--max-items", type=int, help="evaluate only the first N motions")
    m.add_argument("--frames", type=int, help="cut motions to their first N frames (default: the model's window)")
    m.add_argument("--mm-samples", type=int, default=5, help="samples per input for multimodality (paper: 50)")
    m.add_argument("--mm-inputs", type=int, default=3, help="inputs that get --mm-samples samples (0: off)")
    m.add_argument("--spacings", type=_spacings, default=(15, 30),
                   help="in-betweening keyframe spacings in frames (default 15,30)")
    m.add_argument("--seed-frames", type=int, default=40, help="forecasting seed length (default 40)")
    m.add_argument("--shuffle", default="blocks", choices=["blocks", "shift"],
                   help="music-use test: permute 0.5 s blocks of mel frames, or roll the mel by k + 1/2 beats")
    m.add_argument("--no-attention", action="store_true", help="skip recording the cross-attention")
    e.add_argument("--out", required=True, help="folder for report.md, results.json and the plots")
    e.add_argument("--quiet", action="store_true")
    e.set_defaults(func=cmd_eval)
    return e


def cmd_eval(args) -> int:
    from core.evaluation.report import write_report
    from core.evaluation.suite import EvalSettings, EvaluationError, evaluate_checkpoint, evaluate_folder
    from core.request_settings import from_options

    settings = EvalSettings(sampling=from_options(args, fail=EvaluationError), max_items=args.max_items,
                            max_frames=args.frames, mm_samples=args.mm_samples, mm_inputs=args.mm_inputs,
                            inbetween_spacings=args.spacings, forecast_seed=args.seed_frames,
                            shuffle=args.shuffle, attention=not args.no_attention, device=args.device,
                            threads=args.threads)
    log = None if args.quiet else (lambda text: print(text, file=sys.stderr))
    common = dict(data_root=args.data_root, cache_dir=args.cache_dir, music_dir=args.music_dir, log=log)
    if args.generated:
        if args.checkpoint:
            print("note: --checkpoint is ignored with --generated (the files are measured as they are)",
                  file=sys.stderr)
        results = evaluate_folder(args.generated, reference=args.reference, beats=args.beats, settings=settings,
                                  **common)
    else:
        if args.beats:
            print("note: --beats applies to --generated files only", file=sys.stderr)
        results = evaluate_checkpoint(args.checkpoint, split=args.split, reference=args.reference,
                                      settings=settings, **common)
    written = write_report(results, Path(args.out))
    if not args.quiet:
        for c in results["checks"]:
            verdict = "not run" if c["passed"] is None else ("PASS" if c["passed"] else "FAIL")
            print(f"{verdict:7s} {c['name']}")
        print(f"report: {written['report']}  ({results['run']['seconds']:.1f} s)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Run ``eval`` on its own (``python -m core.evaluation.cli ...``), with core.cli's error handling."""
    parser = argparse.ArgumentParser(prog="mofusion")
    sub = parser.add_subparsers(dest="command", required=True)
    add_eval_parser(sub)
    args = parser.parse_args(["eval", *(sys.argv[1:] if argv is None else argv)])
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError, KeyError) as e:
        print(f"mofusion: error: {e.args[0] if isinstance(e, KeyError) and e.args else e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
