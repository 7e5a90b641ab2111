"""The anchors of the dance checks, measured on real motion by the checks' own code (bench/reports/ab/anchors.md).

    python bench/anchors.py [--windows 3] [--feet-checkpoint DIR]

- in-betweening: linear, cubic Hermite (Catmull-Rom tangents, the model's ``pin_base``), PCHIP and a natural
  cubic spline through keyframes every 15 and 30 frames, on the dance test windows and on CMU subject 01 (never
  trained on): the mean joint error of each, and its ratio to linear interpolation's;
- tempo: the real test windows played at 0.8x and 1.25x, the three pace measures' ratios (what a model that
  follows the tempo should reach);
- feet: the foot cleanup (core/foot_cleanup.py) on the real test windows and on dances of a checkpoint: skating
  before and after, and how far it moves the joints, over a grid of its two thresholds.
A benchmark prints; it never asserts.
"""
from __future__ import annotations

import argparse
import sys

import numpy as np
from _common import ROOT, machine

from core.evaluation.dance import _corpus, oos_clips, test_windows  # noqa: E402
from core.evaluation.suite import keyframe_frames  # noqa: E402


def interpolants():
    import torch
    from scipy.interpolate import CubicSpline, PchipInterpolator

    from core.metrics.editing import linear_interpolation
    from core.model.unet import hermite_pins

    def hermite(real, keys):
        n = real.shape[0]
        flat = torch.as_tensor(real.reshape(n, -1).T[None], dtype=torch.float64)
        mask = torch.zeros_like(flat, dtype=torch.bool)
        mask[..., keys] = True
        return hermite_pins(torch.where(mask, flat, 0.0), mask)[0].T.numpy().reshape(real.shape)

    def scipy_fit(kind):
        def fit(real, keys):
            n = real.shape[0]
            flat = real.reshape(n, -1)
            f = PchipInterpolator(keys, flat[keys], axis=0) if kind == "pchip" else \
                CubicSpline(keys, flat[keys], axis=0, bc_type="natural")
            return f(np.arange(n)).reshape(real.shape)
        return fit
    return {"linear": linear_interpolation, "hermite (pin_base)": hermite, "pchip": scipy_fit("pchip"),
            "natural cubic spline": scipy_fit("natural")}


def inbetweening_table(wins, crops) -> list[str]:
    from core.metrics.editing import inbetween_error
    fns = interpolants()
    lines = ["| motions | keys every | " + " | ".join(fns) + " |", "|---|---|" + "---|" * len(fns)]
    for name, src in (("dance test windows", [w.positions for w in wins]), ("CMU subject 01", crops)):
        for spacing in (15, 30):
            err = {k: np.mean([inbetween_error(f(p, keyframe_frames(p.shape[0], spacing)), p,
                                               keyframe_frames(p.shape[0], spacing)) for p in src])
                   for k, f in fns.items()}
            lines.append(f"| {name} ({len(src)}) | {spacing} | " + " | ".join(
                f"{100 * v:.2f} cm ({v / err['linear']:.3f}x)" for v in err.values()) + " |")
    return lines


def tempo_table(wins) -> list[str]:
    from core.evaluation.tempo import pace, played_at, ratio_summary
    slow = [pace(played_at(w.source, w.start_frame, w.positions.shape[0], 0.8)) for w in wins]
    fast = [pace(played_at(w.source, w.start_frame, w.positions.shape[0], 1.25)) for w in wins]
    r = ratio_summary(slow, fast, [w.song for w in wins])
    return ["| measure | real windows 1.25x / 0.8x (mean ± s.e. over songs) |", "|---|---|"] + [
        f"| {m} | {v['ratio']:.3f} ± {v['se']:.3f} |" for m, v in r.items()]


def feet_table(sets: dict) -> list[str]:
    from core.foot_cleanup import plant_feet
    from core.metrics.physical import foot_skating_ratio
    from core.skeleton import SMPL22
    lines = ["| motions | contact speed < | glide if travel > | skating before | after | largest joint move | "
             "mean joint move |", "|---|---|---|---|---|---|---|"]
    for name, src in sets.items():
        for travel in (0.05, 0.15, 0.25):
            for speed in (0.5, 0.7, 1.0):
                b, a, mx, mean = [], [], [], []
                for p in src:
                    q = plant_feet(p, SMPL22, 30.0, speed=speed, max_travel=travel)
                    d = np.linalg.norm(q - p, axis=-1)
                    b.append(foot_skating_ratio(p, SMPL22, 30.0))
                    a.append(foot_skating_ratio(q, SMPL22, 30.0))
                    mx.append(d.max())
                    mean.append(d.mean())
                lines.append(f"| {name} | {speed} m/s | {travel} m | {np.mean(b):.3f} | {np.mean(a):.3f} | "
                             f"{100 * np.max(mx):.1f} cm | {100 * np.mean(mean):.2f} cm |")
    return lines


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--windows", type=int, default=3)
    ap.add_argument("--feet-checkpoint", help="also clean up dances of this checkpoint (default: the bundled one)")
    args = ap.parse_args(argv)
    from core.device import configure_threads
    configure_threads(1)
    corpus = _corpus(cache_dir=ROOT / ".cache" / "corpus")
    wins = test_windows(corpus, 300, args.windows)
    crops = oos_clips(n_frames=240, max_items=8)
    print(f"# Anchors of the dance checks\n\n{machine()}; `python bench/anchors.py {' '.join(argv or sys.argv[1:])}`\n")
    print("## In-betweening: interpolants through the real keys\n")
    print("\n".join(inbetweening_table(wins, crops)))
    print("\n## Tempo: the real test windows played faster and slower\n")
    print("\n".join(tempo_table(wins)))
    from core.pipeline import Pipeline
    pipe = Pipeline.from_checkpoint(args.feet_checkpoint, device="cpu", threads=1)
    raw = dict(plant_feet=False)      # as sampled: the table measures the cleanup itself
    dances = [pipe.sample(pipe.request(300, music=None, seed=i, **raw)).positions[0] if not pipe.has_music else
              pipe.sample(pipe.request(300, music=w.music, music_start=w.start_s, seed=i, **raw)).positions[0]
              for i, w in enumerate(wins)]
    print(f"\n## Feet: the foot cleanup on real dances and on dances of `{pipe.path}` (as sampled, no cleanup)\n")
    print("\n".join(feet_table({"real test windows": [w.positions for w in wins], "model dances": dances})))
    return 0


if __name__ == "__main__":
    sys.exit(main())
