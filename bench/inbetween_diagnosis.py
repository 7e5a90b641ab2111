"""Why does the model's in-betweening correction cost more than it gains over its own Hermite base?

    python bench/inbetween_diagnosis.py [--checkpoint DIR] [--windows 6] [--threads 1] [--out FILE]

On the dance test windows (whole poses every 15 / 30 frames, as ``bench/quality.py``), each estimate's mean joint
error on the free frames as a multiple of linear interpolation's, split into the root's path and the pose relative
to the root:

- the Hermite base alone (the model's ``pin_base``), and the linear one;
- ``x0`` at a noise level ``t``: one network pass on the true dance noised to ``t`` (``t = 999`` is a pass from
  almost pure noise: what the network believes the in-between to be before it has seen anything of it; at
  small ``t`` it has the truth nearly in hand), with the music, and with the music hidden;
- the noisy input itself (``x_t / sqrt(abar_t)``) at small ``t``: what passing ``x_t`` through would give;
- the sampler's result at the app's settings, with and without the tempo lock;

A benchmark prints; it never asserts. The figures decide which recipe change is A/B-tested
(``bench/reports/ab/inbetween_cause.md``).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np  # noqa: E402
import torch  # noqa: E402
from _common import ROOT, load_average, machine, table

from core.constraints import Constraint  # noqa: E402
from core.evaluation.dance import _corpus, test_windows  # noqa: E402
from core.evaluation.metric_families import keyframe_frames  # noqa: E402
from core.metrics.editing import linear_interpolation  # noqa: E402
from core.motion_repr import features_to_positions, positions_to_features  # noqa: E402
from core.pipeline import Pipeline, demo_checkpoint  # noqa: E402

T_LEVELS = (999, 900, 700, 500, 300, 100, 20)


def split_error(est: np.ndarray, real: np.ndarray, keys: np.ndarray) -> dict[str, float]:
    """Mean joint error (m) on the free frames, and its parts: the root's path and the pose about the root."""
    free = np.setdiff1d(np.arange(real.shape[0]), keys)
    e, r = est[free], real[free]
    total = float(np.linalg.norm(e - r, axis=-1).mean())
    root = float(np.linalg.norm(e[:, 0] - r[:, 0], axis=-1).mean())
    rel = float(np.linalg.norm((e - e[:, :1]) - (r - r[:, :1]), axis=-1).mean())
    return {"total": total, "root": root, "pose": rel}


def hermite_positions(pipe: Pipeline, real: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """The model's own base: its pin interpolant on the normalised features, as world positions."""
    from core.model.unet import PIN_INTERPOLANTS
    c = Constraint.keyframes(real, keys)
    feats = c.features()
    fmask = c.feature_mask()
    x = pipe.normalizer.normalize(torch.as_tensor(np.where(fmask, feats, pipe.normalizer.mean), dtype=torch.float32))
    x = x.T[None]
    m = torch.as_tensor(fmask.T[None].copy())
    kind = pipe.ucfg.pin_base if pipe.ucfg.pin_base != "none" else "hermite"
    base = PIN_INTERPOLANTS[kind](torch.where(m, x, 0.0), m)
    f = pipe.normalizer.denormalize(base[0].T.double()).numpy()
    return features_to_positions(f)


def x0_at(pipe: Pipeline, real: np.ndarray, keys: np.ndarray, t: int, music, rhythm, seed: int) -> np.ndarray:
    """One network pass on the real window noised to ``t``, the keys as pin inputs: M0_hat as world positions."""
    model, nz = pipe.model, pipe.normalizer
    c = Constraint.keyframes(real, keys)
    fmask = c.feature_mask()
    # the sampler solves a request with its first pinned root at x = z = 0 (core.diffusion.sampler)
    off = real[keys[0], 0].copy()
    off[1] = 0.0
    shifted = real - off
    x0 = nz.normalize(torch.as_tensor(positions_to_features(shifted), dtype=torch.float32)).T[None]
    g = torch.Generator().manual_seed(seed)
    noise = torch.randn(x0.shape, generator=g)
    tb = torch.full((1,), t, dtype=torch.long)
    xt = pipe.schedule.q_sample(x0, tb, noise)
    m = torch.as_tensor(fmask.T[None].copy())
    kw = {"pin_values": torch.where(m, x0, 0.0), "pin_mask": m}
    if music is not None:
        kw["music"] = torch.as_tensor(music, dtype=torch.float32)[None]
        if rhythm is not None and pipe.ucfg.rhythm_dim:
            kw["rhythm"] = torch.as_tensor(rhythm, dtype=torch.float32)[None]
    with torch.no_grad():
        eps = model(xt, tb, **kw)
        x0_hat = pipe.schedule.predict_x0(xt, tb, eps)
    f = nz.denormalize(x0_hat[0].T.double()).numpy()
    return features_to_positions(f) + off


def input_at(pipe: Pipeline, real: np.ndarray, keys: np.ndarray, t: int, seed: int) -> np.ndarray:
    """The noisy input itself as an estimate, ``x_t / sqrt(abar_t)``: what a network that passed x_t through
    would give (an anchor for the x0 rows at small t)."""
    nz = pipe.normalizer
    off = real[keys[0], 0].copy()
    off[1] = 0.0
    x0 = nz.normalize(torch.as_tensor(positions_to_features(real - off), dtype=torch.float32)).T[None]
    g = torch.Generator().manual_seed(seed)
    tb = torch.full((1,), t, dtype=torch.long)
    xt = pipe.schedule.q_sample(x0, tb, torch.randn(x0.shape, generator=g))
    est = xt / float(pipe.schedule.alphas_cumprod[t]) ** 0.5
    return features_to_positions(nz.denormalize(est[0].T.double()).numpy()) + off


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", help="checkpoint (default: the bundled demo model)")
    ap.add_argument("--windows", type=int, default=1, help="10 s windows per test song (default 1)")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=2, help="noise draws per x0 estimate (default 2)")
    ap.add_argument("--no-samples", action="store_true", help="skip the sampler runs (x0 passes only)")
    ap.add_argument("--out", default=str(ROOT / "bench" / "reports" / "ab" / "inbetween_diagnosis.json"))
    args = ap.parse_args(argv)
    t0 = time.perf_counter()
    ckpt = Path(args.checkpoint) if args.checkpoint else demo_checkpoint()
    pipe = Pipeline.from_checkpoint(ckpt, device="cpu", threads=args.threads)
    corpus = _corpus(cache_dir=ROOT / ".cache" / "corpus")
    n = 300
    wins = test_windows(corpus, n, args.windows)
    rows: dict[str, dict[int, list[dict]]] = {}

    def add(name, spacing, err):
        rows.setdefault(name, {}).setdefault(spacing, []).append(err)

    for w in wins:
        mel = w.music.window(w.start_s, n, pipe.fps)
        rhythm = w.music.rhythm(w.start_s, n, pipe.fps) if pipe.ucfg.rhythm_dim else None
        for spacing in (15, 30):
            keys = keyframe_frames(n, spacing)
            real = w.positions.astype(np.float64)
            lin = linear_interpolation(real, keys)
            add("linear", spacing, split_error(lin, real, keys))
            add("hermite base", spacing, split_error(hermite_positions(pipe, real, keys), real, keys))
            for t in (20, 100):
                errs = [split_error(input_at(pipe, real, keys, t, s), real, keys) for s in range(args.seeds)]
                add(f"x_t itself at t={t}", spacing, {k: float(np.mean([e[k] for e in errs])) for k in errs[0]})
            for t in T_LEVELS:
                for label, mu in (("music", mel), ("no music", None)):
                    errs = [split_error(x0_at(pipe, real, keys, t, mu, rhythm, s), real, keys) for s in range(args.seeds)]
                    add(f"x0 at t={t}, {label}", spacing, {k: float(np.mean([e[k] for e in errs])) for k in errs[0]})
            if not args.no_samples:
                c = Constraint.keyframes(real, keys)
                for lock in (True, False):
                    req = pipe.request(n, w.music, w.start_s, constraint=c, tempo_lock=lock, plant_feet=False, seed=0)
                    p = pipe.sample(req).positions[0].astype(np.float64)
                    add(f"sample, tempo lock {'on' if lock else 'off'}", spacing, split_error(p, real, keys))
        print(f"{w.song}@{w.start_frame} done ({time.perf_counter() - t0:.0f} s)", flush=True)

    out = {}
    table_rows = []
    for name, per in rows.items():
        out[name] = {}
        cells = [name]
        for spacing in (15, 30):
            lin = np.mean([e["total"] for e in rows["linear"][spacing]])
            mean = {k: float(np.mean([e[k] for e in per[spacing]])) for k in ("total", "root", "pose")}
            out[name][spacing] = mean | {"ratio": float(mean["total"] / lin)}
            cells += [f"{mean['total'] / lin:.3f}", f"{100 * mean['root']:.2f}", f"{100 * mean['pose']:.2f}"]
        table_rows.append(cells)
    print()
    print(table(["estimate", "15: x linear", "15: root cm", "15: pose cm", "30: x linear", "30: root cm",
                 "30: pose cm"], table_rows))
    print(f"\n{len(wins)} windows; {machine()}; {load_average()}; {time.perf_counter() - t0:.0f} s; checkpoint {ckpt}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"rows": out, "windows": [f"{w.song}@{w.start_frame}" for w in wins],
                                          "checkpoint": str(ckpt), "machine": machine()}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
