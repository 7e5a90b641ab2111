"""What the editor shows at a frame, computed without Qt: the pose between two frames, the ghosts drawn with
the dancer, the root's trail, the metrics panel's values, the motion's kinematic beats and the bones'
diagnostic colours. The views that follow the model (the viewport, the timeline) and the display controller
read them here; :func:`shown` is what the 3D view shows at the model's clock, whoever steps it (playback, a
live take, a video export)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DIAGNOSTICS = ("none", "bone-length error", "foot skating")
DIAGNOSTIC_UNITS = {"bone-length error": "bone length std (mm)", "foot skating": "foot skating (% of frames)"}


@dataclass(frozen=True)
class Overlays:
    """What is drawn with the dancer: the pinned keyframes' poses and the other candidates' as ghosts, and the
    root's path on the floor. The window shows all three (:data:`ON_SCREEN`); a video draws those asked for
    (``EditorModel.rendering``)."""

    keyframes: bool = True
    candidates: bool = True
    trail: bool = True


ON_SCREEN = Overlays()


@dataclass(frozen=True, eq=False)
class Shown:
    """The pose the 3D view shows and the ghosts drawn with it."""

    pose: np.ndarray
    ghosts: list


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


def shown(model) -> Shown | None:
    """What the 3D view shows at ``model``'s clock (``current_frame`` and ``subframe``, an
    ``EditorModel``): a live take's frame while one is shown (no ghosts), else the sampling preview while
    sampling (its other samples as ghosts), else the motion with the ghosts of :data:`ON_SCREEN`. While a video
    is rendered (``model.rendering``) it is the motion itself with that video's overlays. None: nothing to show
    (no skeleton, no motion)."""
    if model.skeleton is None:
        return None
    f, a = model.current_frame, model.subframe
    video = model.rendering
    if video is None and model.live_pose is not None:
        return Shown(model.live_pose, [])
    if video is None and model.preview is not None:
        prev = model.preview
        k = min(f, prev.shape[1] - 1)
        ghosts = ghost_poses(model, f, a, candidates=False)
        ghosts += [pose_at(prev[j], k, a) for j in range(1, prev.shape[0])]
        return Shown(pose_at(prev[0], k, a), ghosts)
    if model.motion is None:
        return None
    ov = video or ON_SCREEN
    return Shown(pose_at(model.motion, f, a), ghost_poses(model, f, a, keyframes=ov.keyframes,
                                                           candidates=ov.candidates))


def trail(model) -> np.ndarray | None:
    """The root's path the 3D view draws (``(N, 3)`` float64), or None: no motion of two frames, a live take
    shown, or a video rendered without it."""
    video = model.rendering
    if model.motion is None or len(model.motion) < 2 or not (video or ON_SCREEN).trail:
        return None
    if video is None and model.live_pose is not None:
        return None
    return model.motion[:, 0].astype(np.float64)


def diagnostic_values(model) -> tuple[np.ndarray | None, str]:
    """The per-bone values the skeleton is coloured by for ``model.diagnostic`` and their colour bar's title,
    or ``(None, "")`` (no diagnostic chosen, no motion)."""
    name = model.diagnostic
    if name == "none" or model.motion is None or model.skeleton is None:
        return None, ""
    return bone_diagnostic(name, model.motion, model.skeleton, model.fps), DIAGNOSTIC_UNITS.get(name, "")


def kinematic_beats(model) -> np.ndarray | None:
    """The motion's kinematic beats in seconds (``core.metrics.motion_beats``) for the timeline, or None (no
    motion, too short, or a motion the metric refuses)."""
    from core.metrics import MetricError, motion_beats
    if model.motion is None or model.skeleton is None or model.n_frames < 3:
        return None
    try:
        return motion_beats(model.motion, model.fps)
    except MetricError:
        return None
