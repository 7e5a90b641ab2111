"""The in-betweener on each motion source's held-out clips (``core.data.motion_corpus.HOLDOUT``): what
``bench/inbetween.py --per-source`` prints, and its ``--progress`` rows per source.

Each source gives up to ``per_source`` crops of ``window`` frames (half a window apart at least) spread evenly over its held-out clips (shorter
clips whole); keys every 15 and 30 frames (the first and last frame among them). Errors are the mean joint
error over the free frames (``inbetween_error``), averaged over the crops, as ratios to linear interpolation's
and to the Hermite curve's.
"""
from __future__ import annotations

from collections import Counter

import numpy as np
from _common import ROOT
from anchors import interpolants

SPACINGS = (15, 30)


def trained_on(card: dict) -> set[str]:
    """The clip names an in-betweener's data card lists as training data (a dance corpus's training dances and
    other mocap, or a motion corpus's training clips), without their source folders."""
    if card.get("kind") == "motion":
        return {c for v in card.get("sources", {}).values() for c in v.get("train_clips", [])}
    names = {d["name"] for d in card.get("dances", []) if d.get("split") == "train"}
    return names | {c.rsplit("/", 1)[-1] for c in card.get("mocap", {}).get("clips", [])}


def seen_held_out(card: dict) -> dict[str, list[str]]:
    """Per source, the clips this bench holds out that the in-betweener's data card says it trained on (the
    bundled one predates the split: it trained on the DeepMimic spin and the fifth climb)."""
    from core.data.motion_corpus import HOLDOUT
    seen = trained_on(card)
    return {s: [n for n in names if n in seen] for s, names in HOLDOUT.items()}


def held_out_crops(window: int = 240, per_source: int = 8) -> dict[str, list[np.ndarray]]:
    """``{source: [crop (N, 22, 3)]}`` from the held-out clips of every source."""
    from core.data.motion_corpus import build_motion_corpus, eval_examples
    from core.paths import data_root
    corpus = build_motion_corpus(data_root(), cache_dir=ROOT / ".cache" / "motion_corpus")
    out = {}
    for source, examples in eval_examples(corpus).items():
        starts = []                           # (example, start) of every window, half a window apart
        for k, e in enumerate(examples):
            n = e.n_frames
            starts += [(k, s) for s in range(0, max(n - window, 0) + 1, window // 2)]
        pick = np.linspace(0, len(starts) - 1, min(per_source, len(starts))).round().astype(int)
        out[source] = [examples[k].positions[s:s + window].astype(np.float64) for k, s in (starts[i] for i in pick)]
    return out


def measure(ib, crops: dict[str, list[np.ndarray]], choose: bool = True) -> dict[tuple[str, int], dict]:
    """Per (source, spacing): the mean errors (m) of linear, Hermite, the in-betweener alone and (with ``choose``)
    the app's choice on the keys, and how often each interpolant was chosen."""
    from core.evaluation.metric_families import keyframe_frames
    from core.inbetweening import solve
    from core.metrics.editing import inbetween_error, linear_interpolation
    net, norm, _ = ib
    hermite = interpolants()["hermite (pin_base)"]
    out = {}
    for source, items in crops.items():
        for spacing in SPACINGS:
            e = {"linear": [], "hermite": [], "alone": [], "chosen": []}
            picks: Counter = Counter()
            for real in items:
                keys = keyframe_frames(real.shape[0], spacing)
                mask = np.zeros(real.shape[0], dtype=bool)
                mask[keys] = True
                e["linear"].append(inbetween_error(linear_interpolation(real, keys), real, keys))
                e["hermite"].append(inbetween_error(hermite(real, keys), real, keys))
                e["alone"].append(inbetween_error(solve(net, norm, real[None], mask, choose=False)[0][0], real, keys))
                if choose:
                    pos, chosen = solve(net, norm, real[None], mask, choose=True)
                    e["chosen"].append(inbetween_error(pos[0], real, keys))
                    picks[chosen[0]] += 1
            out[(source, spacing)] = {k: float(np.mean(v)) for k, v in e.items() if v} | {"chosen_by": dict(picks),
                                                                                      "crops": len(items)}
    return out


def source_table_rows(results: dict[tuple[str, int], dict], seen: dict[str, list[str]]) -> list[list[str]]:
    """Rows: source and keys, linear's error (cm), Hermite / linear, and the in-betweener alone and the app's
    choice, each to linear and to Hermite; then the held-out clips the in-betweener trained on (``seen``)."""
    rows = []
    for (source, spacing), r in results.items():
        lin, her = r["linear"], r["hermite"]
        row = [f"{source}, every {spacing}", str(r["crops"]), f"{100 * lin:.2f}", f"{her / lin:.3f}",
               f"{r['alone'] / lin:.3f}", f"{r['alone'] / her:.3f}"]
        if "chosen" in r:
            row += [f"{r['chosen'] / lin:.3f}", f"{r['chosen'] / her:.3f}",
                    ", ".join(f"{k} {v}" for k, v in sorted(r["chosen_by"].items()))]
        rows.append(row + [", ".join(seen.get(source, [])) or "none"])
    return rows


SOURCE_HEADS = ["held-out source, keys", "crops", "linear (cm)", "Hermite / linear", "in-betweener alone / linear",
                "alone / Hermite", "the app's choice / linear", "choice / Hermite", "chosen",
                "held-out clips its data card trained on"]
