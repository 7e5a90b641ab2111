"""One loss curve over several training stages (each run started from the previous one's weights), for the
model card: the stages' log.csv files joined on a common step axis, smoothed, with the stage boundaries.

    python scripts/plot_training_stages.py runs/demo_stage1:1000 runs/demo_stage2:3500 runs/demo:9000 \
        --out docs/demo_model_loss.png

Each argument is ``RUN_FOLDER:STEPS`` (the step of the checkpoint the next stage started from, or the shipped
one); rows written twice by a resumed run keep their last value.
"""
from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

TERMS = ("loss", "da", "kinematic", "m", "f", "v")


def read_log(path: Path, last_step: int) -> dict[int, dict[str, float]]:
    rows: dict[int, dict[str, float]] = {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            step = int(float(r["step"]))
            if step <= last_step:
                rows[step] = {k: float(v) for k, v in r.items() if k in TERMS and v not in ("", None)}
    return dict(sorted(rows.items()))


def smooth(y: np.ndarray, n: int) -> np.ndarray:
    if len(y) < n:
        return y
    k = np.ones(n) / n
    return np.convolve(np.pad(y, (n // 2, n - 1 - n // 2), mode="edge"), k, mode="valid")


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("stages", nargs="+", metavar="RUN:STEPS")
    ap.add_argument("--out", required=True)
    ap.add_argument("--smooth", type=int, default=9, help="rows in the moving average")
    args = ap.parse_args()
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    offset, xs, series, bounds = 0, [], {t: [] for t in TERMS}, []
    for spec in args.stages:
        folder, _, steps = spec.rpartition(":")
        rows = read_log(Path(folder) / "log.csv", int(steps))
        if not rows:
            raise SystemExit(f"{folder}/log.csv has no rows up to step {steps}")
        for step, r in rows.items():
            xs.append(offset + step)
            for t in TERMS:
                series[t].append(r.get(t, np.nan))
        offset += int(steps)
        bounds.append((offset, Path(folder).name))
    x = np.asarray(xs)
    fig, ax = plt.subplots(figsize=(8, 4))
    for t in TERMS:
        y = np.asarray(series[t])
        if np.isfinite(y).any():
            ax.plot(x, smooth(y, args.smooth), label=t, lw=1.2)
    for b, name in bounds[:-1]:
        ax.axvline(b, color="0.5", ls="--", lw=0.8)
        ax.text(b, 0.98, f" end of {name}", rotation=90, va="top", fontsize=7,
                transform=ax.get_xaxis_transform())
    ax.set_yscale("log")
    ax.set_xlabel("training step (all stages)")
    ax.set_ylabel(f"loss (moving average of {args.smooth} logged rows)")
    ax.legend(loc="upper right", fontsize=8, ncol=3)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}: {len(x)} rows over {offset} steps in {len(bounds)} stages")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
