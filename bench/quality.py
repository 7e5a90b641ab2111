"""Quality of the bundled demo model on its held-out data (issue: quality benchmark). Writes the report.

    python bench/quality.py [--checkpoint DIR] [--items 16] [--steps 20] [--frames 240] [--threads 1] [--out DIR]

Runs the evaluation suite (``core.evaluation``, the same code as ``mofusion eval``) with settings sized for a
few minutes on 2 CPU cores, on held-out pairs of the demo corpus: half on the held-out song (the original,
unmirrored side of the training clips, the two dances first), half the held-out clips on the other songs.
FID/diversity and the real-speed percentile use every held-out pair as the reference set. Writes
``bench/reports/quality/report.md``, ``results.json`` and the PNG plots, and prints the issue's four checks:

1. in-betweening (keyframes every 15 and 30 frames) beats linear interpolation of the same keyframes;
2. BAS for the true song > BAS for the same song shuffled in time;
3. per-bone std of the length across frames <= 2 cm;
4. forecasting from 40 seed frames: the speed at the seam <= the real motion's 99th percentile.

A benchmark prints; it never asserts. The corpus is cached in ``.cache/corpus`` (git-ignored).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from _common import ROOT, machine, table

from core.evaluation import EvalSettings, evaluate_checkpoint, load_items, write_report  # noqa: E402
from core.evaluation.suite import spread  # noqa: E402
from core.pipeline import demo_checkpoint  # noqa: E402

HOLDOUT_SONG = "metal_madness"


def pick_items(items, n: int):
    """Half on the held-out song (unmirrored, dances first), half from the held-out clips on other songs."""
    on_song = sorted((i for i in items if i.song == HOLDOUT_SONG and not i.mirrored),
                     key=lambda i: ("dance" not in (i.clip or ""), i.clip or i.name))
    others = spread([i for i in items if i.song != HOLDOUT_SONG], len(items))
    picked = []
    while len(picked) < n and (on_song or others):
        for queue in (on_song, others):
            if queue and len(picked) < n:
                picked.append(queue.pop(0))
    return picked


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", help="checkpoint to measure (default: the bundled demo model)")
    ap.add_argument("--items", type=int, default=16, help="held-out pairs to generate for (default 16)")
    ap.add_argument("--steps", type=int, default=20, help="DPM-Solver++ steps (default 20)")
    ap.add_argument("--frames", type=int, default=240,
                    help="frames per dance at 30 fps (default 240: 8 s, the demo model's training window)")
    ap.add_argument("--guidance", type=float, default=2.5, help="music guidance weight (default 2.5)")
    ap.add_argument("--mm-samples", type=int, default=5, help="samples per input for multimodality")
    ap.add_argument("--mm-inputs", type=int, default=4, help="inputs that get --mm-samples samples")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--threads", type=int, default=1,
                    help="torch threads (default 1: on shared cores, OpenMP threads that wait for a busy core "
                         "spin, and 2 threads ran 20-30x slower than 1 here)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "quality"))
    ap.add_argument("--enforcement", default="propagate", choices=["propagate", "replace_xt", "replace_x0"],
                    help="how pins are enforced (default propagate, the app's default)")
    ap.add_argument("--rigid", action="store_true",
                    help="sample with rigid bones (a sampling option; the default measures the model alone)")
    ap.add_argument("--data-root", help="the shared data folder (default $MOFUSION_DATA or ../shared/data)")
    args = ap.parse_args(argv)

    ckpt = args.checkpoint or demo_checkpoint()
    if not Path(ckpt).exists():
        print(f"no checkpoint at {ckpt}: train the demo model first (mofusion train --config configs/demo.json) "
              "or pass --checkpoint", file=sys.stderr)
        return 2
    settings = EvalSettings(sampler="dpmpp", steps=args.steps, guidance=args.guidance, seed=args.seed, max_frames=args.frames,
                            min_frames=120, mm_samples=args.mm_samples, mm_inputs=args.mm_inputs,
                            inbetween_spacings=(15, 30, 60), forecast_seed=40, shuffle="blocks", device="cpu",
                            threads=args.threads, rigid=args.rigid,
                            enforcement=args.enforcement)
    cache = ROOT / ".cache" / "corpus"
    t0 = time.perf_counter()
    held_out = load_items("demo:eval", data_root=args.data_root, cache_dir=cache)
    chosen = pick_items([i for i in held_out if i.n_frames >= settings.min_frames], args.items)
    print(f"{len(held_out)} held-out pairs loaded in {time.perf_counter() - t0:.1f} s; generating for {len(chosen)}")
    results = evaluate_checkpoint(ckpt, split=chosen, reference=held_out, settings=settings,
                                  data_root=args.data_root, cache_dir=cache, log=print)
    results["run"]["split"] = f"demo:eval ({len(chosen)} of {len(held_out)} held-out pairs, see bench/quality.py)"
    results["run"]["reference"] = f"demo:eval (all {len(held_out)} held-out pairs)"
    results["run"]["machine"] = machine()
    written = write_report(results, args.out)

    m = results["metrics"]
    ba, ph = m["beat_alignment"], m["physical"]
    print()
    print(table(["metric", "ground truth", "model"], [
        ["BAS (FACT)", ba["fact"]["ground_truth"], ba["fact"]["model"]],
        ["BAS (Bailando)", ba["bailando"]["ground_truth"], ba["bailando"]["model"]],
        ["FID_k", m["fid"]["fid_k"]["ground_truth"], m["fid"]["fid_k"]["model"]],
        ["FID_g", m["fid"]["fid_g"]["ground_truth"], m["fid"]["fid_g"]["model"]],
        ["Div_k", m["diversity"]["div_k"]["ground_truth"], m["diversity"]["div_k"]["model"]],
        ["PFC", ph["pfc"]["ground_truth"], ph["pfc"]["model"]],
        ["foot skating ratio", ph["foot_skating_ratio"]["ground_truth"], ph["foot_skating_ratio"]["model"]],
        ["L/R symmetry (cm)", ph["symmetry_cm"]["ground_truth"], ph["symmetry_cm"]["model"]],
    ]))
    print()
    for c in results["checks"]:
        verdict = "not run" if c["passed"] is None else ("PASS" if c["passed"] else "FAIL")
        numbers = "; ".join(f"{k}: {_fmt(v)}" for k, v in c["numbers"].items())
        print(f"{verdict:7s} {c['name']}  ({numbers})")
    print(f"\nreport: {written['report']}  ({results['run']['seconds']:.0f} s; {machine()})")
    return 0


def _fmt(v) -> str:
    if isinstance(v, dict):
        return ", ".join(f"{k} {_fmt(x)}" for k, x in v.items())
    return "–" if v is None else (f"{v:.3f}" if isinstance(v, float) else str(v))


if __name__ == "__main__":
    sys.exit(main())
