"""The pass/fail quality checks of ``mofusion eval``, each with its rule and the numbers it was judged on."""
from __future__ import annotations

import numpy as np

BONE_STD_LIMIT_CM = 2.0      # the most a bone's length may vary (std over frames) in a dance
MUSIC_MARGIN_SE = 2.0        # true-song BAS above shuffled-song BAS by this many standard errors


def _paired_margin(rows: list[dict], key: str) -> tuple[float, float] | None:
    """Mean and standard error of ``true - shuffled`` over the dances scored both ways (None below 2)."""
    d = [r[key]["true"] - r[key]["shuffled"] for r in rows
         if r.get(key, {}).get("true") is not None and r[key].get("shuffled") is not None]
    if len(d) < 2:
        return None
    d = np.asarray(d, dtype=np.float64)
    return float(d.mean()), float(d.std(ddof=1) / np.sqrt(len(d)))


def quality_checks(results: dict) -> list[dict]:
    """The four quality checks of the evaluation issue, with their numbers; ``passed`` None when not run."""
    m = results["metrics"]
    checks = []
    ib = m["inbetweening"]
    rows = [(s, ib.get(f"every_{s}", {}).get("model_cm"), ib.get(f"every_{s}", {}).get("linear_cm"))
            for s in (15, 30)]
    ok = None if any(r[1] is None or r[2] is None for r in rows) else all(r[1] < r[2] for r in rows)
    checks.append({"name": "in-betweening beats linear interpolation",
                   "rule": "mean joint error on the generated frames < linear interpolation's, keyframes every "
                           "15 and every 30 frames",
                   "passed": ok, "numbers": {f"every_{s}": {"model_cm": a, "linear_cm": b} for s, a, b in rows}})
    mu = m["music_use"]
    pairs = {d: (mu[d]["true"], mu[d]["shuffled"]) for d in ("bas_fact", "bas_bailando")}
    margins = {d: _paired_margin(mu.get("per_item", []), d) for d in pairs}
    ok = None
    if not any(a is None or b is None for a, b in pairs.values()):
        # "Higher" must stand out from the noise: the per-dance difference true - shuffled (same seed, same
        # dance) averaged, more than MUSIC_MARGIN_SE standard errors above zero, in both definitions.
        ok = all(mg is not None and mg[0] > MUSIC_MARGIN_SE * mg[1] for mg in margins.values())
    checks.append({"name": "the dance follows its music",
                   "rule": "BAS for the true song > BAS for the same song shuffled in time, in both definitions "
                           "(FACT and Bailando), scored against the true beats: the mean per-dance difference more "
                           f"than {MUSIC_MARGIN_SE:g} standard errors above zero",
                   "passed": ok, "numbers": {d: {"true": a, "shuffled": b,
                                                 "margin": None if margins[d] is None else margins[d][0],
                                                 "margin_se": None if margins[d] is None else margins[d][1]}
                                             for d, (a, b) in pairs.items()}})
    worst = m["physical"]["bone_std_cm_max_bone"]["model"]
    checks.append({"name": "bone lengths stay constant",
                   "rule": f"per-bone std of the length across frames (mean over the dances) <= "
                           f"{BONE_STD_LIMIT_CM:g} cm for every bone",
                   "passed": None if worst is None else bool(worst <= BONE_STD_LIMIT_CM),
                   "numbers": {"worst_bone_cm": worst, "mean_cm": m["physical"]["bone_std_cm_mean"]["model"],
                               "limit_cm": BONE_STD_LIMIT_CM}})
    fc = m["forecasting"]
    seam, p99 = fc["seam_speed_max_mps"], fc["real_p99_mps"]
    checks.append({"name": "forecasts continue their seed without a jump",
                   "rule": f"speed at the seam after {fc['seed_frames']} seed frames (fastest joint) <= the 99th "
                           "percentile of the real held-out motion's frame-to-frame speed, for every forecast",
                   "passed": None if seam is None or p99 is None else bool(seam <= p99),
                   "numbers": {"max_seam_speed_mps": seam, "mean_seam_speed_mps": fc["seam_speed_mps"],
                               "real_p99_mps": p99}})
    return checks
