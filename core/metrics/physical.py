"""Physical plausibility: EDGE's foot contact score, foot skating, bone-length consistency and symmetry.

All take world joint positions ``(N, J, 3)`` in metres, Y up, and a :class:`core.skeleton.Skeleton`.
"""
from __future__ import annotations

import numpy as np
from scipy.ndimage import uniform_filter1d

from core.metrics.checks import MetricError, positions_array, positive

UP = 1             # Y up (EDGE's code has Z up: up_dir = 2)
FLAT = (0, 2)      # the horizontal plane
PFC_SCALE = 10000  # EDGE prints mean(scores) * 10000

# GMD (Karunratanakul et al. ICCV 2023; korrawe/guided-motion-diffusion, data_loaders/humanml/utils/metrics.py,
# ``calculate_skating_ratio``) thresholds, reused by OmniControl and other MDM follow-ups.
SKATING_HEIGHT_M = 0.05
SKATING_SPEED_MPS = 0.50
SKATING_WINDOW = 5


def _joints(skeleton, names) -> list[int]:
    try:
        return [skeleton.index(n) for n in names]
    except KeyError as e:
        raise MetricError(f"this metric needs the joint {e.args[0]}") from None


def pfc(positions, skeleton, fps: float = 30.0) -> float:
    """Physical Foot Contact score of one clip (EDGE, Tseng et al. CVPR 2023, ``eval/eval_pfc.py``); lower is better.

    ``root_a``: the root's acceleration (finite differences at ``dt = 1/fps``) with its upward component
    clamped at >= 0, its norm divided by its maximum over the clip. ``foot_v``: horizontal displacement per
    frame (m/frame, ``p[i+1] - p[i]`` for i = 1..N-2) of ankle and toe joints; per side the smaller of the two.
    Score ``= mean_i( min_left_v * min_right_v * root_a ) * 10000`` (m^2/frame^2 times 10^4). EDGE reports the
    mean of this over clips, so the mean of :func:`pfc` over a set is EDGE's number. Like EDGE's, it depends on
    the frame rate (per-frame velocities); EDGE evaluates at 30 fps. A root without acceleration (where EDGE
    divides 0 by 0) scores 0.
    """
    p = positions_array(positions, min_frames=3, n_joints=skeleton.n_joints)
    dt = 1.0 / positive(fps, "fps")
    root = p[:, 0]
    root_v = (root[1:] - root[:-1]) / dt
    root_a = (root_v[1:] - root_v[:-1]) / dt
    root_a[:, UP] = np.maximum(root_a[:, UP], 0.0)
    root_a = np.linalg.norm(root_a, axis=-1)
    scale = root_a.max()
    if scale <= 0:
        return 0.0
    root_a = root_a / scale
    feet = p[:, _joints(skeleton, ("left_ankle", "left_foot", "right_ankle", "right_foot"))][..., list(FLAT)]
    foot_v = np.linalg.norm(feet[2:] - feet[1:-1], axis=-1)  # (N-2, 4)
    left = np.minimum(foot_v[:, 0], foot_v[:, 1])
    right = np.minimum(foot_v[:, 2], foot_v[:, 3])
    return float(np.mean(left * right * root_a) * PFC_SCALE)


def foot_skating_ratio(positions, skeleton, fps: float = 30.0, height_threshold: float = SKATING_HEIGHT_M,
                       speed_threshold: float = SKATING_SPEED_MPS, window: int = SKATING_WINDOW,
                       floor_height: float = 0.0) -> float:
    """Fraction of frame transitions in which a foot skates (GMD ``calculate_skating_ratio``); in [0, 1].

    Feet: the toe joints ``left_foot``/``right_foot`` (HumanML3D joints 10, 11, as GMD). A foot is in contact
    over a transition when its height above ``floor_height`` is below ``height_threshold`` (0.05 m) in both
    frames; it skates when in contact and its horizontal speed (m/s, ``|dp_xz| * fps``) exceeds
    ``speed_threshold`` (0.5 m/s) both on that transition and averaged over a centred ``window`` (5 frames,
    ``uniform_filter1d(mode='constant')``, i.e. zero-padded at the ends). A transition counts when either foot
    skates. GMD hard-codes 20 fps (HumanML3D); here ``fps`` is the motion's.
    """
    skating = skating_transitions(positions, skeleton, fps, height_threshold, speed_threshold, window,
                                  floor_height)
    return float(np.mean(skating.any(axis=1)))


def skating_transitions(positions, skeleton, fps: float = 30.0, height_threshold: float = SKATING_HEIGHT_M,
                        speed_threshold: float = SKATING_SPEED_MPS, window: int = SKATING_WINDOW,
                        floor_height: float = 0.0) -> np.ndarray:
    """``(N - 1, 2)`` bool: whether the left / right foot skates on each frame transition, as
    :func:`foot_skating_ratio` defines it (the editor colours each foot by its own share)."""
    p = positions_array(positions, min_frames=2, n_joints=skeleton.n_joints)
    fps = positive(fps, "fps")
    feet = p[:, _joints(skeleton, ("left_foot", "right_foot"))]  # (N, 2, 3)
    speed = np.linalg.norm(feet[1:][..., list(FLAT)] - feet[:-1][..., list(FLAT)], axis=-1) * fps  # (N-1, 2)
    speed_avg = uniform_filter1d(speed, size=int(window), axis=0, mode="constant", origin=0)
    height = feet[..., UP] - float(floor_height)
    contact = (height[:-1] < height_threshold) & (height[1:] < height_threshold)
    return contact & (speed > speed_threshold) & (speed_avg > speed_threshold)


def bone_length_consistency(positions, skeleton) -> dict:
    """Per-bone standard deviation of the length over frames (metres): the quantity MoFusion's skeleton
    consistency loss L_s (eq. 6) penalises as a variance. Returns ``{"mean": m, "max": m, "per_bone": (B,)}``;
    a rigid skeleton gives 0."""
    p = positions_array(positions, min_frames=1, n_joints=skeleton.n_joints)
    std = skeleton.bone_lengths(p).std(axis=0)
    return {"mean": float(std.mean()), "max": float(std.max()), "per_bone": std}


def symmetry_error(positions, skeleton) -> float:
    """Mean ``|BL(left bone) - BL(right bone)|`` over frames and ``skeleton.symmetric_bone_pairs`` (metres):
    MoFusion's anatomical symmetry term L_a as a metric; 0 for a left/right symmetric body."""
    p = positions_array(positions, min_frames=1, n_joints=skeleton.n_joints)
    pairs = skeleton.symmetric_bone_pairs
    if not pairs:
        raise MetricError(f"skeleton {skeleton.name!r} has no left/right bone pairs")
    bl = skeleton.bone_lengths(p)
    left, right = (np.array(x) for x in zip(*pairs, strict=True))
    return float(np.abs(bl[:, left] - bl[:, right]).mean())
