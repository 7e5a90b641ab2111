"""The metric families of ``mofusion eval``: each turns the generated and the real motions into one JSON-ready
dict of numbers (model and ground-truth columns) and, when it cannot run, the reason; :func:`measure` runs
them all. A metric that cannot be computed on an input (:class:`core.metrics.MetricError`) counts as missing.
"""
from __future__ import annotations

import numpy as np

FAMILIES = ("beat_alignment", "fid", "diversity", "multimodality", "physical", "inbetweening", "forecasting",
            "music_use", "attention")


# --- small helpers -------------------------------------------------------------------------------------------
def keyframe_frames(n_frames: int, spacing: int) -> np.ndarray:
    """Keyframes every ``spacing`` frames from frame 0, plus the last frame (so no frame is extrapolated)."""
    return np.unique(np.concatenate([np.arange(0, n_frames, int(spacing)), [n_frames - 1]]))


def transition_speeds(positions: np.ndarray, fps: float) -> np.ndarray:
    """Per transition, the fastest joint's speed in m/s (the definition of :func:`core.metrics.seam_velocity`)."""
    p = np.asarray(positions, dtype=np.float64)
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1) * float(fps)


def _mean(values):
    v = [float(x) for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else None


def _try(fn, *args, **kw):
    """``fn(...)`` or None when the metric cannot be computed on this input (MetricError)."""
    from core.metrics import MetricError

    try:
        return fn(*args, **kw)
    except MetricError:
        return None


def _cm(x):
    return None if x is None else 100.0 * float(x)


# --- the metric families -------------------------------------------------------------------------------------
def _bas_family(items, gens) -> tuple[dict, str | None]:
    from core.metrics import bas_bailando, bas_fact

    rows = []
    for it, g in zip(items, gens, strict=True):
        if not it.has_beats:
            continue
        rows.append({"item": it.name, "song": it.song,
                     "fact_model": _try(bas_fact, g, it.beats, it.fps),
                     "fact_ground_truth": _try(bas_fact, it.positions, it.beats, it.fps),
                     "bailando_model": _try(bas_bailando, g, it.beats, it.fps),
                     "bailando_ground_truth": _try(bas_bailando, it.positions, it.beats, it.fps)})
    out = {"fact": {"model": None, "ground_truth": None}, "bailando": {"model": None, "ground_truth": None},
           "per_item": rows, "per_song": {}}
    if not rows:
        return out, "no motion has music beats (give NPZ metadata 'audio'/'music_start' or --beats)"
    for d in ("fact", "bailando"):
        out[d] = {"model": _mean(r[f"{d}_model"] for r in rows),
                  "ground_truth": _mean(r[f"{d}_ground_truth"] for r in rows), "n": len(rows)}
    songs = sorted({r["song"] or "?" for r in rows})
    for s in songs:
        sel = [r for r in rows if (r["song"] or "?") == s]
        out["per_song"][s] = {k: _mean(r[k] for r in sel) for k in
                              ("fact_model", "fact_ground_truth", "bailando_model", "bailando_ground_truth")}
        out["per_song"][s]["n"] = len(sel)
    return out, None


def _features(motions, kind: str, skeleton, fps: float):
    from core.metrics import MetricError, geometric_features, kinetic_features

    try:
        if kind == "k":
            return np.stack([kinetic_features(m, fps) for m in motions])
        return np.stack([geometric_features(m, skeleton) for m in motions])
    except MetricError:
        return None


def _fid_div_family(gens, reals, refs, skeleton, fps) -> tuple[dict, dict, str | None]:
    from core.metrics import diversity, frechet_distance

    fid = {"fid_k": {"model": None, "ground_truth": None}, "fid_g": {"model": None, "ground_truth": None}}
    div = {"div_k": {"model": None, "ground_truth": None}, "div_g": {"model": None, "ground_truth": None}}
    reason = None
    for kind in ("k", "g"):
        fg, fr, fref = (_features(m, kind, skeleton, fps) for m in (gens, reals, refs))
        if fg is None or fref is None:
            reason = (f"{'kinetic' if kind == 'k' else 'geometric'} features cannot be computed on these "
                      f"motions (skeleton {skeleton.name!r}, or clips under 3 frames)")
            continue
        if len(gens) >= 2 and len(refs) >= 2:
            real_ok = fr is not None and len(fr) >= 2
            fid[f"fid_{kind}"] = {"model": _try(frechet_distance, fg, fref),
                                  "ground_truth": _try(frechet_distance, fr, fref) if real_ok else None}
            div[f"div_{kind}"] = {"model": _try(diversity, fg, fref),
                                  "ground_truth": _try(diversity, fr, fref) if real_ok else None}
        else:
            reason = "FID and diversity need at least 2 generated and 2 reference motions"
    fid["n_generated"], fid["n_reference"] = len(gens), len(refs)
    return fid, div, reason


def _multimodality_family(groups, refs, skeleton, fps) -> tuple[dict, str | None]:
    from core.metrics import multimodality
    from core.metrics.fid import normalize_by_reference

    out = {"mm_k": {"model": None}, "mm_g": {"model": None}, "samples_per_input": None, "n_inputs": 0,
           "pairs": "all unordered pairs of each input's samples"}
    groups = [g for g in groups if len(g) >= 2]
    if not groups:
        return out, "no input has 2 or more samples"
    out["samples_per_input"] = int(min(len(g) for g in groups))
    out["n_inputs"] = len(groups)
    for kind in ("k", "g"):
        fref = _features(refs, kind, skeleton, fps)
        feats = [_features(g, kind, skeleton, fps) for g in groups]
        if fref is None or any(f is None for f in feats):
            continue
        normed = [normalize_by_reference(f, fref)[0] for f in feats]
        out[f"mm_{kind}"] = {"model": _try(multimodality, normed, n_pairs=None)}
    return out, None


def _physical_family(items, gens) -> dict:
    from core.metrics import bone_length_consistency, foot_skating_ratio, pfc, symmetry_error

    sk = items[0].skeleton
    fps = items[0].fps
    out = {}

    def both(fn):
        return {"model": _mean(_try(fn, g) for g in gens),
                "ground_truth": _mean(_try(fn, it.positions) for it in items)}

    out["pfc"] = both(lambda p: pfc(p, sk, fps))
    out["foot_skating_ratio"] = both(lambda p: foot_skating_ratio(p, sk, fps))
    out["symmetry_cm"] = {k: _cm(v) for k, v in both(lambda p: symmetry_error(p, sk)).items()}
    per_bone = {}
    for who, motions in (("model", gens), ("ground_truth", [it.positions for it in items])):
        stds = [r["per_bone"] for r in (_try(bone_length_consistency, m, sk) for m in motions) if r is not None]
        per_bone[who] = None if not stds else 100.0 * np.stack(stds)        # (clips, bones) cm
    out["bone_std_cm_mean"] = {k: None if v is None else float(v.mean()) for k, v in per_bone.items()}
    out["bone_std_cm_max_bone"] = {k: None if v is None else float(v.mean(axis=0).max()) for k, v in per_bone.items()}
    out["bone_std_cm_worst"] = {k: None if v is None else float(v.max()) for k, v in per_bone.items()}
    names = [f"{sk.joint_names[p]}-{sk.joint_names[c]}" for p, c in sk.bones]
    out["per_bone_std_cm"] = {"bones": names, **{k: None if v is None else v.mean(axis=0).tolist()
                                                  for k, v in per_bone.items()}}
    out["rig_fit_error_cm"] = {k: _cm(_mean(_try(_rig_error, m, sk) for m in motions))
                               for k, motions in (("model", gens), ("ground_truth", [it.positions for it in items]))}
    # every figure above is on a person's motion only where this says so (core.plausibility)
    from core.plausibility import judge_all
    for who, motions in (("model", gens), ("ground_truth", [it.positions for it in items])):
        summary = judge_all([m for m in motions if np.asarray(m).shape[0] >= 2], sk, fps)
        out.setdefault("plausible", {})[who] = {"all": summary["plausible"], "implausible": summary["implausible"],
                                                 "of": summary["of"], "worst": summary["worst"]}
    return out


def _rig_error(positions, skeleton) -> float:
    """Mean distance between a motion's joints and the closest rig's (what a BVH of it plays back), metres."""
    from core.rig import fit_rig
    return fit_rig(np.asarray(positions, np.float64), skeleton).error_mean_m


def _inbetween_family(items, results: dict, spacings) -> tuple[dict, str | None]:
    from core.metrics import inbetween_error, linear_interpolation

    out = {"spacings": list(spacings)}
    reason = None
    for s in spacings:
        rows = []
        for i, it in enumerate(items):
            g = results.get((i, s))
            if g is None:
                continue
            keys = keyframe_frames(it.n_frames, s)
            rows.append({"item": it.name,
                         "model_cm": _cm(_try(inbetween_error, g, it.positions, keys)),
                         "linear_cm": _cm(_try(inbetween_error, linear_interpolation(it.positions, keys),
                                               it.positions, keys))})
        out[f"every_{s}"] = {"model_cm": _mean(r["model_cm"] for r in rows),
                             "linear_cm": _mean(r["linear_cm"] for r in rows), "n": len(rows), "per_item": rows}
        if not rows:
            reason = f"no motion long enough for keyframes every {s} frames"
    return out, reason


def _forecast_family(items, results: dict, n_seed: int, refs) -> tuple[dict, str | None]:
    from core.metrics import forecast_error, seam_velocity, zero_velocity

    out = {"seed_frames": int(n_seed), "model_cm": None, "zero_velocity_cm": None, "seam_speed_mps": None,
           "seam_speed_max_mps": None, "ground_truth_seam_speed_mps": None, "real_p95_mps": None,
           "real_p99_mps": None, "fraction_within_clip_p99": None, "per_item": []}
    pooled = [transition_speeds(r.positions, r.fps) for r in refs if r.n_frames >= 2]
    if pooled:
        p95, p99 = np.percentile(np.concatenate(pooled), [95, 99])
        out["real_p95_mps"], out["real_p99_mps"] = float(p95), float(p99)
    rows = []
    for i, it in enumerate(items):
        g = results.get(i)
        if g is None:
            continue
        sv = _try(seam_velocity, g, n_seed, it.fps, reference=it.positions)
        gt = _try(seam_velocity, it.positions, n_seed, it.fps, reference=it.positions)
        rows.append({"item": it.name,
                     "model_cm": _cm(_try(forecast_error, g, it.positions, n_seed)),
                     "zero_velocity_cm": _cm(_try(forecast_error, zero_velocity(it.positions, n_seed),
                                                  it.positions, n_seed)),
                     "seam_speed_mps": None if sv is None else sv.seam_speed,
                     "clip_p99_mps": None if sv is None else sv.p99,
                     "within_clip_p99": None if sv is None else bool(not sv.exceeds_p99),
                     "ground_truth_seam_speed_mps": None if gt is None else gt.seam_speed})
    out["per_item"] = rows
    if not rows:
        return out, f"no motion is longer than the {n_seed} seed frames"
    for k in ("model_cm", "zero_velocity_cm", "seam_speed_mps", "ground_truth_seam_speed_mps"):
        out[k] = _mean(r[k] for r in rows)
    seams = [r["seam_speed_mps"] for r in rows if r["seam_speed_mps"] is not None]
    out["seam_speed_max_mps"] = float(max(seams)) if seams else None
    within = [r["within_clip_p99"] for r in rows if r["within_clip_p99"] is not None]
    out["fraction_within_clip_p99"] = float(np.mean(within)) if within else None
    return out, None


def _music_use_family(items, true_gens: dict, shuffled: dict) -> tuple[dict, str | None]:
    """``true_gens[i]``: item i's dance for its music; ``shuffled[i] = (dance, moved beats, shuffle info)``."""
    from core.metrics import bas_bailando, bas_fact

    infos = [v[2] for v in shuffled.values()]
    info = None
    if infos:
        info = dict(infos[0])
        if info["mode"] == "shift":
            info = {"mode": "shift", "description": "mel rolled circularly by k + 1/2 median beat periods, k a "
                                                    "random whole number per motion (offsets per motion below)"}
    out = {"shuffle": info, "per_item": []}
    for d in ("bas_fact", "bas_bailando"):
        out[d] = {"true": None, "shuffled": None, "ground_truth_true": None, "ground_truth_shuffled": None}
    rows = []
    for i, it in enumerate(items):
        if i not in shuffled:
            continue
        g_shuf, beats_shuf, item_info = shuffled[i]
        g_true = true_gens[i]
        row = {"item": it.name, "shuffle": item_info}
        for d, fn in (("bas_fact", bas_fact), ("bas_bailando", bas_bailando)):
            row[d] = {"true": _try(fn, g_true, it.beats, it.fps), "shuffled": _try(fn, g_shuf, it.beats, it.fps),
                      "ground_truth_true": _try(fn, it.positions, it.beats, it.fps),
                      "ground_truth_shuffled": _try(fn, it.positions, beats_shuf, it.fps) if beats_shuf.size else None}
        rows.append(row)
    out["per_item"] = rows
    if not rows:
        return out, "needs a music-conditioned model and motions with music beats"
    for d in ("bas_fact", "bas_bailando"):
        out[d] = {k: _mean(r[d][k] for r in rows) for k in
                  ("true", "shuffled", "ground_truth_true", "ground_truth_shuffled")}
        out[d]["n"] = len(rows)
    return out, None


def _attention_family(captures: list, window_s: float) -> tuple[dict, str | None]:
    from core.metrics import attention_beat_mass, attention_on_beat_curve

    out = {"levels": {}, "curve": {"offsets_s": None}, "window_s": float(window_s), "step": "last", "n": 0}
    if not captures:
        return out, "needs a music-conditioned model that records attention, and motions with music beats"
    from core.model.capture import LEVELS  # the captures hold torch tensors: torch is loaded already

    per_level: dict[str, list] = {}
    curves: dict[str, list] = {}
    offsets = None
    for capture, beats_ctx in captures:
        levels = [lvl for lvl in LEVELS if lvl in capture.maps] + ["all"]
        for lvl in levels:
            a = capture.music_attention(None if lvl == "all" else lvl)
            m = _try(attention_beat_mass, a, beats_ctx, window_s=window_s)
            c = _try(attention_on_beat_curve, a, beats_ctx)
            if m is not None:
                per_level.setdefault(lvl, []).append(m)
            if c is not None:
                offsets = c[0]
                curves.setdefault(lvl, []).append(c[1] / max(_nanmean(c[1]), 1e-12))
    for lvl, ms in per_level.items():
        frac = float(np.mean([m.fraction for m in ms]))
        uni = float(np.mean([m.uniform_fraction for m in ms]))
        out["levels"][lvl] = {"fraction": frac, "uniform_fraction": uni, "ratio": frac / uni if uni > 0 else None,
                              "n": len(ms)}
    if offsets is not None:
        out["curve"] = {"offsets_s": offsets.tolist(), "normalisation": "each curve divided by its own mean",
                        **{lvl: _nan_to_none(_nanmean_columns(np.stack(cs))) for lvl, cs in curves.items()}}
    out["n"] = len(captures)
    return out, None if out["levels"] else "no music beat lies within the attention maps"


def _nanmean(a) -> float:
    a = np.asarray(a, dtype=np.float64)
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def _nanmean_columns(a: np.ndarray) -> np.ndarray:
    """Column means ignoring NaN; NaN (without a warning) where a column has no number."""
    ok = np.isfinite(a)
    count = ok.sum(axis=0)
    total = np.where(ok, a, 0.0).sum(axis=0)
    return np.where(count > 0, total / np.maximum(count, 1), np.nan)


def _nan_to_none(a) -> list:
    return [None if not np.isfinite(x) else float(x) for x in np.asarray(a, dtype=np.float64)]


# --- all of them ---------------------------------------------------------------------------------------------
def measure(items, gens, groups, refs, settings, inbetween=None, forecast=None, true_gens=None, shuffled=None,
            captures=None, model_note=None) -> dict:
    """Every metric family on ``gens`` (one motion per item); ``inbetween`` None: the families that need the
    model to generate are reported as skipped. ``{"metrics": {family: ...}, "skipped": {family: why}}``."""
    sk, fps = items[0].skeleton, items[0].fps
    skipped = {}
    metrics = {}
    metrics["beat_alignment"], why = _bas_family(items, gens)
    if why:
        skipped["beat_alignment"] = why
    metrics["fid"], metrics["diversity"], why = _fid_div_family(gens, [it.positions for it in items],
                                                                [r.positions for r in refs], sk, fps)
    if why:
        skipped["fid"] = skipped["diversity"] = why
    metrics["multimodality"], why = _multimodality_family(groups, [r.positions for r in refs], sk, fps)
    if why:
        skipped["multimodality"] = why
    metrics["physical"] = _physical_family(items, gens)
    no_model = "needs a checkpoint: the suite must generate these itself (folder mode only measures given files)"
    if inbetween is None:
        metrics["inbetweening"], _ = _inbetween_family(items, {}, settings.inbetween_spacings)
        metrics["forecasting"], _ = _forecast_family(items, {}, settings.forecast_seed, refs)
        metrics["music_use"], _ = _music_use_family(items, {}, {})
        metrics["attention"], _ = _attention_family([], settings.attention_window_s)
        for fam in ("inbetweening", "forecasting", "music_use", "attention"):
            skipped[fam] = no_model
    else:
        metrics["inbetweening"], why = _inbetween_family(items, inbetween, settings.inbetween_spacings)
        if why:
            skipped["inbetweening"] = why
        metrics["forecasting"], why = _forecast_family(items, forecast, settings.forecast_seed, refs)
        if why:
            skipped["forecasting"] = why
        metrics["music_use"], why = _music_use_family(items, true_gens, shuffled)
        if why:
            skipped["music_use"] = model_note or why
        metrics["attention"], why = _attention_family(captures or [], settings.attention_window_s)
        if why:
            skipped["attention"] = model_note or (why if settings.attention else "turned off in the settings")
    return {"metrics": metrics, "skipped": skipped}


def measure_folder(gen_items, gens, groups, refs, settings) -> dict:
    """Folder mode: the model column from the files, the ground-truth column from the reference set."""
    from core.metrics import bas_bailando, bas_fact

    res = measure(gen_items, gens, groups, refs, settings)
    m = res["metrics"]
    # measure took the generated files as their own "real" items; put the reference set in those columns.
    ba = m["beat_alignment"]
    for d, fn in (("fact", bas_fact), ("bailando", bas_bailando)):
        ba[d]["ground_truth"] = _mean(_try(fn, r.positions, r.beats, r.fps) for r in refs if r.has_beats)
    for r in ba["per_item"]:
        r["fact_ground_truth"] = r["bailando_ground_truth"] = None
    for s in ba["per_song"].values():
        s["fact_ground_truth"] = s["bailando_ground_truth"] = None
    for s in {r.song or "?" for r in refs if r.has_beats}:
        sel = [r for r in refs if r.has_beats and (r.song or "?") == s]
        entry = ba["per_song"].setdefault(s, {"fact_model": None, "bailando_model": None, "n": 0})
        entry["fact_ground_truth"] = _mean(_try(bas_fact, r.positions, r.beats, r.fps) for r in sel)
        entry["bailando_ground_truth"] = _mean(_try(bas_bailando, r.positions, r.beats, r.fps) for r in sel)
    sk, fps = gen_items[0].skeleton, gen_items[0].fps
    ref_pos = [r.positions for r in refs]
    fid, div, _ = _fid_div_family(ref_pos, ref_pos, ref_pos, sk, fps)
    for name in ("fid_k", "fid_g"):
        m["fid"][name]["ground_truth"] = fid[name]["model"]
    for name in ("div_k", "div_g"):
        m["diversity"][name]["ground_truth"] = div[name]["model"]
    for name, v in _physical_family(refs, ref_pos).items():
        m["physical"][name]["ground_truth"] = v["model"]
    m["forecasting"]["real_p95_mps"], m["forecasting"]["real_p99_mps"] = (
        _forecast_family([], {}, settings.forecast_seed, refs)[0][k] for k in ("real_p95_mps", "real_p99_mps"))
    return res
