"""How near the truth are the app's in-betweens, and how do its candidates vary?

    python bench/inbetween.py [--inbetweener FOLDER] [--strengths 0.2,0.35,0.5,1] [--windows 3] [--candidates 3]

On the test dances (``--windows`` windows of 10 s per test song, with their music, the app's defaults: tempo
lock, foot cleanup) and on the motion source no training run sees (CMU subject 01, 8 crops, no music), keys
every 15 and 30 frames (the first and last frame among them). Each row is the mean joint error over the free
frames against linear interpolation's (``inbetween_error``; 1.0 = linear):

- the anchors: linear interpolation, the Hermite curve the diffusion model's pins start from, and the
  in-betweener alone (its regression estimate);
- chosen on the keys: the in-betweener where it predicts the request's inner keys (each left out in turn) clearly
  best, else Hermite or linear (``core.inbetweening``; what the pipeline joins the keys with);
- the app's in-between: the first candidate at the app's defaults, what ``bench/quality.py`` measures (the
  estimate with the feet planted);
- textured candidates: the other candidates of a ``--candidates`` request, the estimate re-noised to each
  ``--strengths`` fraction of the schedule and denoised (``RequestSettings.inbetween_strength``; 1 = every
  candidate from noise, the diffusion model alone), their error and their distance to the first (cm); the keys'
  largest error (must be 0).

With ``--per-source``: the in-betweener alone and the app's choice on the keys (no diffusion) on the held-out
clips of every motion source (``bench/inbetween_sources.py``), and with ``--progress`` too, per source at each
checkpoint.

A benchmark prints (and writes ``--out``); it never asserts.
"""
from __future__ import annotations

import argparse
import sys
import time
from collections import Counter

import numpy as np
from _common import ROOT, load_average, machine, table
from anchors import interpolants


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--checkpoint", default=None, help="diffusion model (default: the bundled demo model)")
    ap.add_argument("--inbetweener", default=None,
                    help="folder holding inbetweener.safetensors (default: the checkpoint's own, if any)")
    ap.add_argument("--strengths", default="0.2,0.35,0.5,1")
    ap.add_argument("--windows", type=int, default=3, help="test windows per test song")
    ap.add_argument("--oos", type=int, default=8, help="CMU crops")
    ap.add_argument("--candidates", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=None, help="report file (default: bench/reports/inbetween.md; with "
                    "--per-source inbetween_sources.md, and with --progress too inbetween_sources_progress.md)")
    ap.add_argument("--progress", default=None, metavar="RUN",
                    help="instead: the in-betweener alone at each checkpoint of a training run (RUN/checkpoints)")
    ap.add_argument("--per-source", action="store_true",
                    help="the held-out clips of every motion source instead of the test dances and CMU crops")
    ap.add_argument("--crops", type=int, default=8, help="--per-source: crops per source")
    args = ap.parse_args(argv)
    if args.out is None:
        name = {(True, True): "inbetween_sources_progress.md", (True, False): "inbetween_sources.md"}.get(
            (args.per_source, bool(args.progress)), "inbetween.md")
        args.out = str(ROOT / "bench" / "reports" / name)
    if args.progress and args.per_source:
        return progress_per_source(args, argv)
    if args.progress:
        return progress(args, argv)
    if args.per_source:
        return per_source(args, argv)

    from core.constraints import Constraint
    from core.evaluation.dance import DanceCheckSettings, _corpus, _Generator, oos_clips, test_windows
    from core.evaluation.metric_families import keyframe_frames
    from core.metrics.editing import inbetween_error, linear_interpolation
    from core.pipeline import Pipeline
    from core.request_settings import RequestSettings

    t0 = time.perf_counter()
    pipe = Pipeline.from_checkpoint(args.checkpoint, threads=args.threads)
    if args.inbetweener:
        pipe.use_inbetweener(args.inbetweener)
    if pipe.inbetweener is None:
        print("error: this model has no in-betweener; pass --inbetweener FOLDER", file=sys.stderr)
        return 2
    strengths = [float(v) for v in args.strengths.split(",") if v.strip()]
    n = 300
    wins = test_windows(_corpus(None, ROOT / ".cache" / "corpus"), n, args.windows)
    sets = {"test dances": [(w.positions, w.music, w.start_s) for w in wins]}
    if args.oos:
        sets["CMU (never trained on)"] = [(c, None, 0.0) for c in oos_clips(None, 240, args.oos)]

    hermite_curve = interpolants()["hermite (pin_base)"]

    rows, spread_rows = [], []
    chosen, seconds = [], {}
    results = {}
    for name, items in sets.items():
        for spacing in (15, 30):
            errs = {k: [] for k in ["linear", "hermite", "in-betweener alone", "chosen on the keys",
                                    "the app (first candidate)"]
                    + [f"s={s:g}" for s in strengths]}
            spread = {s: [] for s in strengths}
            key_err = 0.0
            for i, (real, music, start) in enumerate(items):
                keys = keyframe_frames(real.shape[0], spacing)
                free = np.setdiff1d(np.arange(real.shape[0]), keys)
                c = Constraint.keyframes(real, keys)
                errs["linear"].append(inbetween_error(linear_interpolation(real, keys), real, keys))
                errs["hermite"].append(inbetween_error(hermite_curve(real, keys), real, keys))
                errs["in-betweener alone"].append(inbetween_error(raw_estimate(pipe, real, keys), real, keys))
                errs["chosen on the keys"].append(inbetween_error(pipe.most_likely_inbetween(c), real, keys))
                chosen.append(f"{name} {spacing}: {pipe.inbetween_choice[0]}")
                gen = _Generator(pipe, DanceCheckSettings())          # what bench/quality.py measures
                t1 = time.perf_counter()
                p = gen(real.shape[0], music, start, seed=i, constraint=c)
                seconds.setdefault("the app's in-between (1 candidate)", []).append(time.perf_counter() - t1)
                errs["the app (first candidate)"].append(inbetween_error(p, real, keys))
                for s in strengths:
                    settings = RequestSettings(inbetween_strength=s, candidates=args.candidates, seed=i,
                                               tempo_lock=music is not None)
                    req = pipe.request(real.shape[0], music=music if pipe.has_music else None, music_start=start,
                                       settings=settings, constraint=c)
                    t1 = time.perf_counter()
                    cands = pipe.sample(req).positions
                    seconds.setdefault(f"{args.candidates} candidates, strength {s:g}", []).append(
                        time.perf_counter() - t1)
                    textured = cands if s >= 1.0 else cands[1:]      # strength 1: every candidate from noise
                    errs[f"s={s:g}"].append(np.mean([inbetween_error(t, real, keys) for t in textured]))
                    key_err = max(key_err, float(np.abs(cands[:, keys] - real[keys]).max()))
                    d = np.linalg.norm(textured[:, free] - cands[:1, free], axis=-1)
                    spread[s].append(float(d.mean()))
            lin = np.mean(errs["linear"])
            results[f"{name} every {spacing}"] = {k: float(np.mean(v) / lin) for k, v in errs.items()} | {
                f"spread_cm s={s:g}": 100 * float(np.mean(v)) for s, v in spread.items()}
            rows.append([f"{name}, keys every {spacing}", f"{100 * lin:.2f}"]
                        + [f"{np.mean(v) / lin:.3f}" for k, v in errs.items() if k != "linear"])
            spread_rows += [[f"{name}, keys every {spacing}", f"{s:g}", f"{100 * np.mean(v):.2f}"]
                            for s, v in spread.items()]
            print(rows[-1], f"keys max error {key_err:.2e} m", f"({time.perf_counter() - t0:.0f} s)", flush=True)

    heads = ["keys", "linear (cm)", "Hermite", "in-betweener alone", "chosen on the keys", "the app's in-between"] + \
        [f"textured candidates, strength {s:g}" for s in strengths]
    ib_cfg = pipe.inbetweener[2]
    out = ["# In-betweening: the in-betweener's estimate and the diffusion on top of it", "",
           f"`python bench/inbetween.py {' '.join(argv if argv is not None else sys.argv[1:])}`, {machine()}, "
           f"{load_average()}; in-betweener: {args.inbetweener or 'bundled'} "
           f"({ib_cfg.get('training', {}).get('steps', '?')} steps). Ratios to linear interpolation's mean joint "
           "error over the free frames (lower is better). The app's in-between is the first candidate at the app's "
           "defaults (the estimate, feet planted); textured candidates are the others, the estimate re-noised to the "
           "strength and denoised (strength 1: every candidate from noise, the diffusion model alone).", "",
           table(heads, rows), "",
           "Chosen on the keys (`core.inbetweening`: each inner key left out in turn; the in-betweener where it "
           "predicts them clearly best, below 0.9x the better interpolant's error, else that interpolant): "
           + ", ".join(f"{k} x{v}" for k, v in sorted(Counter(chosen).items())) + ".", "",
           f"Spread: the textured candidates' mean distance to the first (the most likely in-between; at strength 1 "
           f"the first diffusion sample), over free frames and joints, cm ({args.candidates} candidates a request):",
           "",
           table(["keys", "strength", "distance to the first (cm)"], spread_rows), "",
           "Seconds a request (the same run, median over the requests; the in-between's frame count as the "
           "test windows and crops):", "",
           table(["request", "median s", "range s"], [[k, f"{np.median(v):.3f}", f"{min(v):.3f}-{max(v):.3f}"]
                                                     for k, v in seconds.items()]), "",
           f"{time.perf_counter() - t0:.0f} s in all."]
    text = "\n".join(out) + "\n"
    print(text)
    if args.out:
        from pathlib import Path
        Path(args.out).write_text(text)
        Path(args.out).with_suffix(".json").write_text(__import__("json").dumps(results, indent=2))
    return 0


def raw_estimate(pipe, real, keys) -> np.ndarray:
    """The in-betweener alone (no choice on the keys), world positions of ``real``'s in-between."""
    from core.inbetweening import solve
    net, norm, _ = pipe.inbetweener
    k = np.zeros(real.shape[0], dtype=bool)
    k[keys] = True
    return solve(net, norm, real[None], k, pipe.device, choose=False)[0][0]


def progress(args, argv) -> int:
    """The training curve that matters: the in-betweener alone against linear and Hermite, per checkpoint."""
    from pathlib import Path

    from core.evaluation.dance import _corpus, oos_clips, test_windows
    from core.evaluation.metric_families import keyframe_frames
    from core.metrics.editing import inbetween_error, linear_interpolation
    from core.pipeline import Pipeline
    hermite_curve = interpolants()["hermite (pin_base)"]
    pipe = Pipeline.from_checkpoint(args.checkpoint, threads=args.threads)
    sets = {"test": [w.positions for w in test_windows(_corpus(None, ROOT / ".cache" / "corpus"), 300, args.windows)],
            "CMU": oos_clips(None, 240, args.oos)}
    folders = sorted(Path(args.progress).glob("checkpoints/step_*"))
    heads, rows, anchors = ["step"], [], {}
    for f in folders:
        pipe.use_inbetweener(f)
        row = [str(int(f.name.split("_")[1]))]
        for name, items in sets.items():
            for spacing in (15, 30):
                e = {"lin": [], "herm": [], "ib": []}
                for real in items:
                    keys = keyframe_frames(real.shape[0], spacing)
                    e["lin"].append(inbetween_error(linear_interpolation(real, keys), real, keys))
                    e["herm"].append(inbetween_error(hermite_curve(real, keys), real, keys))
                    e["ib"].append(inbetween_error(raw_estimate(pipe, real, keys), real, keys))
                lin = np.mean(e["lin"])
                anchors[f"{name} {spacing}"] = np.mean(e["herm"]) / lin
                row.append(f"{np.mean(e['ib']) / lin:.3f}")
        rows.append(row)
        print(row, flush=True)
    heads += [f"{k} (Hermite {v:.3f})" for k, v in anchors.items()]
    return _report(args, argv, "The in-betweener's training curve",
                   "The in-betweener alone (no diffusion, no foot cleanup) at each checkpoint kept; mean joint error "
                   "over the free frames against linear interpolation's, keys every 15 / 30 frames, on "
                   f"{len(sets['test'])} test-dance windows of 10 s and {len(sets['CMU'])} CMU crops (a source never "
                   "trained on). Bars (issue 23): <= 0.8 / 0.9 on the test dances, <= 1.0 on CMU, never worse than "
                   "Hermite.", table(heads, rows))


def _report(args, argv, title: str, what: str, *blocks: str) -> int:
    """Print a report (its command, the machine, the load, then ``blocks``) and write it to ``--out``."""
    text = "\n\n".join([f"# {title}",
                         f"`python bench/inbetween.py {' '.join(argv if argv is not None else sys.argv[1:])}`, "
                         f"{machine()}, {load_average()}. {what}", *blocks]) + "\n"
    print(text)
    if args.out:
        from pathlib import Path
        Path(args.out).write_text(text)
    return 0


def _inbetweener(folder):
    from core.io.inbetweener_file import load_inbetweener
    from core.paths import demo_checkpoint
    return load_inbetweener(folder or demo_checkpoint())


def per_source(args, argv) -> int:
    """Per held-out source, keys every 15 / 30: the in-betweener alone and the app's choice on the keys."""
    from inbetween_sources import SOURCE_HEADS, held_out_crops, measure, seen_held_out, source_table_rows
    t0 = time.perf_counter()
    configure_threads_once(args.threads)
    ib = _inbetweener(args.inbetweener)
    results = measure(ib, held_out_crops(per_source=args.crops))
    steps = ib[2].get("training", {}).get("steps", "?")
    if args.out:
        from pathlib import Path
        Path(args.out).with_suffix(".json").write_text(__import__("json").dumps(
            {f"{k[0]} every {k[1]}": v for k, v in results.items()}, indent=2))
    return _report(args, argv, "The in-betweener on every motion source's held-out clips",
                   f"In-betweener: {args.inbetweener or 'bundled'} ({steps} steps). Mean joint error over the free "
                   "frames, crops of 240 frames (8 s) from the clips `core.data.motion_corpus.HOLDOUT` keeps out of "
                   "training; the app's choice is `core.inbetweening`'s (the in-betweener where it predicts the "
                   "request's own inner keys clearly best, else Hermite or linear). Lower is better. The last column reads the "
                   "in-betweener's own data card: a run started from another in-betweener (`run.init_from`) also "
                   "carries what that one trained on (the bundled one trained on the DeepMimic spin and the fifth "
                   "climb).",
                   table(SOURCE_HEADS, source_table_rows(results, seen_held_out(ib[2].get("data_card", {})))), f"{time.perf_counter() - t0:.0f} s in all.")


def progress_per_source(args, argv) -> int:
    """The training curve per held-out source: the in-betweener alone / linear at each checkpoint of a run."""
    from pathlib import Path

    from inbetween_sources import held_out_crops, measure
    configure_threads_once(args.threads)
    crops = held_out_crops(per_source=args.crops)
    folders = sorted(Path(args.progress).glob("checkpoints/step_*"))
    if args.inbetweener:
        folders = [Path(args.inbetweener)] + folders
    rows, anchors = [], {}
    for f in folders:
        ib = _inbetweener(f)
        label = str(int(f.name.split("_")[1])) if f.name.startswith("step_") else \
            f"{f} ({ib[2].get('training', {}).get('steps', '?')} steps)"
        r = measure(ib, crops, choose=False)
        rows.append([label] + [f"{v['alone'] / v['linear']:.3f}" for v in r.values()])
        anchors = {f"{s} {k}": v["hermite"] / v["linear"] for (s, k), v in r.items()}
        print(rows[-1], flush=True)
    heads = ["step"] + [f"{k} (Hermite {v:.3f})" for k, v in anchors.items()]
    return _report(args, argv, "The in-betweener's training curve on every source's held-out clips",
                   "The in-betweener alone at each checkpoint kept: mean joint error over the free frames against "
                   "linear interpolation's, per held-out source and key spacing (15 / 30 frames).", table(heads, rows))


def configure_threads_once(threads: int) -> None:
    from core.device import configure_threads
    configure_threads(threads)


if __name__ == "__main__":
    raise SystemExit(main())
