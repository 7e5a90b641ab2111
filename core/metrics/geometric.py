"""Geometric ("manual") motion features (the ``g`` of FID_g / Div_g), as in the AIST++ API.

Definition: ``aist_plusplus/features/manual.py`` (``extract_manual_features``, ``ManualFeatures``) with the
helpers of ``aist_plusplus/features/utils.py``; Bailando's ``utils/features/manual_new.py`` is the same list.
They are the boolean relational features of Mueller, Roeder & Clausen, "Efficient content-based retrieval of
motion capture data" (SIGGRAPH 2005), as adapted by fairmotion: 32 booleans per frame (is a wrist in front of
the body plane, is a knee bent, is a foot lifted, is a joint moving fast, ...), averaged over frames 1..N-1,
so each entry is the fraction of frames in which the relation holds (unitless, in [0, 1]).

Reproduced exactly, including two quirks of the reference:

- velocities are ``displacement / time_per_frame`` with ``time_per_frame = 1/120`` s whatever the motion's
  frame rate (the helpers' default, never overridden), so the "fast"/"move" thresholds are effectively
  per-frame displacement thresholds; ``time_per_frame`` is a parameter here, defaulting to the reference;
- ``f_move(j1, j2, j3, j4)`` ignores ``j4`` (it measures the velocity of ``j3`` relative to ``j1`` along
  ``j1 -> j2``).

The thresholds scale with three lengths of the SMPL rest pose (metres): humerus ``hl``, shoulder width
``sw``, hip width ``hw``, from the same coordinates the reference hard-codes.

Skeletons: the features are defined on the 24 SMPL joints. SMPL22 lacks ``left_hand``/``right_hand``; they
are mapped to the wrists (:func:`to_smpl24`). The hands only enter through ``y_min`` (the lowest joint of the
frame), so SMPL22 and SMPL24 features differ only in frames where a hand is the lowest point of the body.
"""
from __future__ import annotations

import numpy as np

from core.metrics.checks import MetricError, positions_array, positive
from core.skeleton import SMPL22, SMPL24

REFERENCE_TIME_PER_FRAME = 1.0 / 120.0  # feat_utils.velocity_*_above_threshold(time_per_frame=1/120)

# AIST++'s short joint names, in SMPL24 order.
_AIST_NAMES = (
    "root", "lhip", "rhip", "belly", "lknee", "rknee", "spine", "lankle", "rankle", "chest", "ltoes", "rtoes",
    "neck", "linshoulder", "rinshoulder", "head", "lshoulder", "rshoulder", "lelbow", "relbow", "lwrist",
    "rwrist", "lhand", "rhand",
)
_J = {n: i for i, n in enumerate(_AIST_NAMES)}

_L_SHOULDER = np.array([1.99113488e-01, 2.36807942e-01, -1.80702247e-02])
_R_SHOULDER = np.array([-1.91692337e-01, 2.36928746e-01, -1.23055102e-02])
_L_ELBOW = np.array([4.54445392e-01, 2.21158922e-01, -4.10167128e-02])
_L_HIP = np.array([5.64076714e-02, -3.23069185e-01, 1.09197125e-02])
_R_HIP = np.array([-6.24834076e-02, -3.31302464e-01, 1.50412619e-02])
HUMERUS_LENGTH = float(np.linalg.norm(_L_SHOULDER - _L_ELBOW))   # hl, metres
SHOULDER_WIDTH = float(np.linalg.norm(_L_SHOULDER - _R_SHOULDER))  # sw, metres
HIP_WIDTH = float(np.linalg.norm(_L_HIP - _R_HIP))                # hw, metres
_UNIT = {"hl": HUMERUS_LENGTH, "sw": SHOULDER_WIDTH, "hw": HIP_WIDTH}

# The 32 features in the reference's order: (kind, joints, threshold or angle range, unit of the threshold).
FEATURES = (
    ("nmove", ("neck", "rhip", "lhip", "rwrist"), 1.8, "hl"),
    ("nmove", ("neck", "lhip", "rhip", "lwrist"), 1.8, "hl"),
    ("nplane", ("chest", "neck", "neck", "rwrist"), 0.2, "hl"),
    ("nplane", ("chest", "neck", "neck", "lwrist"), 0.2, "hl"),
    ("move", ("belly", "chest", "chest", "rwrist"), 1.8, "hl"),
    ("move", ("belly", "chest", "chest", "lwrist"), 1.8, "hl"),
    ("angle", ("relbow", "rshoulder", "relbow", "rwrist"), (0, 110), None),
    ("angle", ("lelbow", "lshoulder", "lelbow", "lwrist"), (0, 110), None),
    ("nplane", ("lshoulder", "rshoulder", "lwrist", "rwrist"), 2.5, "sw"),
    ("move", ("lwrist", "rwrist", "rwrist", "lwrist"), 1.4, "hl"),
    ("move", ("rwrist", "root", "lwrist", "root"), 1.4, "hl"),
    ("move", ("lwrist", "root", "rwrist", "root"), 1.4, "hl"),
    ("fast", ("rwrist",), 2.5, "hl"),
    ("fast", ("lwrist",), 2.5, "hl"),
    ("plane", ("root", "lhip", "ltoes", "rankle"), 0.38, "hl"),
    ("plane", ("root", "rhip", "rtoes", "lankle"), 0.38, "hl"),
    ("nplane", ("zero", "y_unit", "y_min", "rankle"), 1.2, "hl"),
    ("nplane", ("zero", "y_unit", "y_min", "lankle"), 1.2, "hl"),
    ("nplane", ("lhip", "rhip", "lankle", "rankle"), 2.1, "hw"),
    ("angle", ("rknee", "rhip", "rknee", "rankle"), (0, 110), None),
    ("angle", ("lknee", "lhip", "lknee", "lankle"), (0, 110), None),
    ("fast", ("rankle",), 2.5, "hl"),
    ("fast", ("lankle",), 2.5, "hl"),
    ("angle", ("neck", "root", "rshoulder", "relbow"), (25, 180), None),
    ("angle", ("neck", "root", "lshoulder", "lelbow"), (25, 180), None),
    ("angle", ("neck", "root", "rhip", "rknee"), (50, 180), None),
    ("angle", ("neck", "root", "lhip", "lknee"), (50, 180), None),
    ("plane", ("rankle", "neck", "lankle", "root"), 0.5, "hl"),
    ("angle", ("neck", "root", "zero", "y_unit"), (70, 110), None),
    ("nplane", ("zero", "minus_y_unit", "y_min", "rwrist"), -1.2, "hl"),
    ("nplane", ("zero", "minus_y_unit", "y_min", "lwrist"), -1.2, "hl"),
    ("fast", ("root",), 2.3, "hl"),
)
N_FEATURES = len(FEATURES)  # 32


def to_smpl24(positions, skeleton) -> np.ndarray:
    """An SMPL24 view of an SMPL22 or SMPL24 motion: SMPL22's missing hands are copies of its wrists."""
    p = positions_array(positions, n_joints=skeleton.n_joints)
    names = tuple(skeleton.joint_names)
    if names == SMPL24.joint_names:
        return p
    if names == SMPL22.joint_names:
        wrists = [SMPL22.index("left_wrist"), SMPL22.index("right_wrist")]
        return np.concatenate([p, p[:, wrists]], axis=1)
    raise MetricError(f"geometric features are defined on the SMPL body; skeleton {skeleton.name!r} is neither "
                      "SMPL22 nor SMPL24")


def _dot(a, b):
    return np.sum(a * b, axis=-1)


def _norm(a):
    return np.linalg.norm(a, axis=-1)


def geometric_features(positions, skeleton=SMPL24, time_per_frame: float = REFERENCE_TIME_PER_FRAME) -> np.ndarray:
    """``(N, J, 3)`` world positions (m, Y up) of an SMPL22/SMPL24 motion -> ``(32,)`` feature fractions.

    See the module docstring for the definition, the SMPL22 mapping and ``time_per_frame``.
    """
    p = to_smpl24(positions, skeleton)
    if p.shape[0] < 2:
        raise MetricError(f"motion has {p.shape[0]} frames; geometric features need at least 2")
    tpf = positive(time_per_frame, "time per frame")
    cur, prev = p[1:], p[:-1]
    m = cur.shape[0]
    y_min = np.zeros((m, 3))
    y_min[:, 1] = cur[..., 1].min(axis=1)
    special = {
        "zero": np.zeros((m, 3)),
        "y_unit": np.tile([0.0, 1.0, 0.0], (m, 1)),
        "minus_y_unit": np.tile([0.0, -1.0, 0.0], (m, 1)),
        "y_min": y_min,
    }

    def at(name):
        return special[name] if name in special else cur[:, _J[name]]

    def before(name):
        return prev[:, _J[name]]

    out = np.zeros((m, N_FEATURES), dtype=bool)
    # Degenerate geometry (a zero-length direction) gives NaN, which compares False, as in the reference.
    with np.errstate(invalid="ignore", divide="ignore"):
        for f, (kind, joints, value, unit) in enumerate(FEATURES):
            threshold = value * _UNIT[unit] if unit else None
            if kind == "plane":  # distance of p from the plane through a, b, c (normal (c-a) x (b-a))
                a, b, c, q = (at(j) for j in joints)
                normal = np.cross(c - a, b - a)
                out[:, f] = _dot(normal, q - a) / _norm(normal) > threshold
            elif kind == "nplane":  # distance of p from the plane through a with normal n2 - n1
                n1, n2, a, q = (at(j) for j in joints)
                normal = n2 - n1
                out[:, f] = _dot(normal, q - a) / _norm(normal) > threshold
            elif kind == "angle":  # angle between j1->j2 and k1->k2 strictly inside the range (degrees)
                j1, j2, k1, k2 = (at(j) for j in joints)
                u, v = j2 - j1, k2 - k1
                angle = np.degrees(np.arccos(_dot(u, v) / (_norm(u) * _norm(v))))
                out[:, f] = (angle > value[0]) & (angle < value[1])
            elif kind == "move":  # velocity of j3 relative to j1 along j1 -> j2 (j4 unused, as in the reference)
                j1, j2, j3, _ = joints
                vel = (at(j3) - at(j1)) - (before(j3) - before(j1))
                direction = at(j2) - at(j1)
                out[:, f] = _dot(vel, direction) / _norm(direction) / tpf > threshold
            elif kind == "nmove":  # velocity of j4 relative to j1 along the normal (j3-j1) x (j2-j1)
                j1, j2, j3, j4 = joints
                vel = (at(j4) - at(j1)) - (before(j4) - before(j1))
                direction = np.cross(at(j3) - at(j1), at(j2) - at(j1))
                out[:, f] = _dot(vel, direction) / _norm(direction) / tpf > threshold
            else:  # "fast": speed of the joint above the threshold
                (j,) = joints
                out[:, f] = _norm(at(j) - before(j)) / tpf > threshold
    return out.mean(axis=0)
