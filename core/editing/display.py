"""What the editor shows at a frame, computed without Qt: the pose between two frames, the ghosts drawn with
the dancer, the metrics panel's values and the bones' diagnostic colours. The display controller and the video
export both read them here."""
from __future__ import annotations

import numpy as np

DIAGNOSTICS = ("none", "bone-length error", "foot skating")


def motion_metrics(motion: np.ndarray, skeleton, fps: float, beats_s, ms_per_step: float | None = None,
                   fit: dict | None = None) -> dict:
    """``{name: (value, unit, tooltip)}`` for the metrics panel; a metric that cannot be computed is None.
    ``fit`` (``EditorModel.generation_fit``): what the motion was before it was put on the rig shown."""
    from core.metrics import (
        MetricError,
        bas_bailando,
        bas_fact,
        bone_length_consistency,
        foot_skating_ratio,
        pfc,
        symmetry_error,
    )

    def safe(fn):
        try:
            return fn()
        except MetricError:
            return None

    person = (None, "", "Whether the motion is a person's (core.plausibility): bones, height, floor, reach, speed.")
    if len(motion) >= 2:
        from core.plausibility import PlausibilityError, judge
        try:
            j = judge(motion, skeleton, fps)
            person = (j.plausible, "", j.line())
        except PlausibilityError:
            pass
    beats = None if beats_s is None else np.asarray(beats_s, dtype=np.float64)
    has_beats = beats is not None and beats.size > 0
    out = {
        "BAS (FACT)": (safe(lambda: bas_fact(motion, beats, fps)) if has_beats else None, "",
                       "Beat Alignment Score as FACT / AIST++ computes it: mean over kinematic beats of "
                       "exp(-d^2 / 2 sigma^2) to the nearest music beat, sigma = 3 frames, no smoothing. "
                       "Higher is better (paper: ground truth 0.237, MoFusion 0.253)."),
        "BAS (Bailando)": (safe(lambda: bas_bailando(motion, beats, fps)) if has_beats else None, "",
                           "Beat Alignment Score as Bailando computes it: smoothed joint speed, mean over "
                           "music beats, sigma = 3 frames. Higher is better."),
        "PFC": (safe(lambda: pfc(motion, skeleton, fps)), "",
                "Physical Foot Contact (EDGE): feet moving while the body accelerates; lower is better."),
        "Foot skating": (safe(lambda: 100.0 * foot_skating_ratio(motion, skeleton, fps)), "%",
                         "Share of frame transitions where a foot on the floor slides faster than 0.5 m/s."),
        "Bone-length std": (safe(lambda: 1000.0 * bone_length_consistency(motion, skeleton)["mean"]), "mm",
                            "Mean over bones of the length's standard deviation over time (paper's L_s), of the "
                            "motion shown: 0 for a rigid skeleton, and the motion shown is the rig."),
        "Bones as generated": (None if fit is None else 1000.0 * float(fit["generated_bone_std_m"]), "mm",
                               "The same standard deviation of the motion as the model generated it, before it "
                               "was put on the rig shown (0 once on the character's bones; unknown for a motion "
                               "opened or imported)."),
        "Rig fit error": (None if fit is None else 1000.0 * float(fit["rig_error_mean_m"]), "mm",
                          "Mean distance between the generated joints and the rig's, which the BVH plays back"
                          + ("" if fit is None else f"; worst {1000.0 * float(fit['rig_error_max_m']):.1f} mm") + "."),
        "Person-like": person,
        "L/R symmetry": (safe(lambda: 1000.0 * symmetry_error(motion, skeleton)), "mm",
                         "Mean |left bone - right bone| length difference (paper's L_a); 0 when symmetric."),
        "Frames": (int(len(motion)), f"@ {fps:g} fps", "Length of the motion."),
    }
    if ms_per_step is not None:
        out["Sampling"] = (float(ms_per_step), "ms/step", "Mean wall time per denoising step of the last run.")
    return out


def bone_diagnostic(name: str, motion: np.ndarray, skeleton, fps: float) -> np.ndarray | None:
    """Per-bone values to colour the skeleton by, with the metrics panel's own definitions (``core.metrics``)."""
    if name == "bone-length error":
        from core.metrics import bone_length_consistency
        return 1000.0 * np.asarray(bone_length_consistency(motion, skeleton)["per_bone"], dtype=np.float64)
    if name == "foot skating":
        from core.metrics.physical import skating_transitions
        values = np.zeros(len(skeleton.bones))
        if len(motion) < 2:
            return values
        share = 100.0 * skating_transitions(motion, skeleton, fps).mean(axis=0)       # left, right
        for k, foot in enumerate(("left_foot", "right_foot")):
            j = skeleton.index(foot)
            for b, (_, child) in enumerate(skeleton.bones):
                if child == j:
                    values[b] = share[k]
        return values
    return None


def pose_at(motion: np.ndarray, frame: int, frac: float = 0.0) -> np.ndarray:
    """The pose ``frac`` of the way from ``frame`` to the next (joint positions blended linearly; clamped to
    the motion's frames), so playback shows a new pose on every display refresh, not only 30 a second."""
    n = len(motion)
    f = min(max(int(frame), 0), n - 1)
    if frac <= 0.0 or f + 1 >= n:
        return motion[f]
    return (1.0 - frac) * motion[f] + frac * motion[f + 1]


def ghost_poses(model, frame: int, frac: float = 0.0, keyframes: bool = True, candidates: bool = True) -> list:
    """The faint skeletons drawn with the dancer at ``frame``: the pinned keyframes' poses and the other
    candidates' (the view shows both; a video export draws those asked for)."""
    out = list(model.pins.keyframe_poses(model.skeleton.n_joints)) if keyframes and model.pins else []
    if candidates:
        out += [pose_at(c, frame, frac) for k, c in enumerate(model.candidates) if k != model.candidate_index]
    return out
