"""Retargeting joint positions of any rig to the canonical SMPL22 skeleton.

A rig maps to SMPL22 through a named joint map ``{smpl_joint: source_joint_name}`` (each loader keeps its
rigs' tables). :func:`retarget_positions` then, in this order:

1. picks the mapped joints, bridging short NaN gaps in time;
2. turns a Z-up source to Y-up with the proper rotation ``(x, y, z) -> (x, z, -y)`` (right-handedness kept);
3. resolves units: an explicit unit, or the candidate (m, cm, mm, inch) that gives a body of plausible height,
   judged from median bone lengths against SMPL's proportions;
4. fills the joints the rig lacks along their chain (spine1-3 between pelvis and neck by SMPL's rest
   arc-length fractions; collars from spine3, neck and shoulder with weights fitted to SMPL's rest pose; the
   head from the neck along the spine3->neck direction; toes ahead of and below the ankle along the body's
   forward direction, so a flat foot puts them at floor height);
5. rotates about Y so that at frame 0 the hips' right->left vector points to +X (the body faces +Z), and
   moves the root to x = z = 0 at frame 0;
6. translates vertically so that the lowest foot joint over the clip (a low quantile, by default the minimum
   of the per-frame lowest foot joint) is at y = 0.
"""
from __future__ import annotations

import re
from itertools import pairwise

import numpy as np

from core.skeleton import SMPL22

J = SMPL22.n_joints
NAMES = SMPL22.joint_names
IDX = {n: i for i, n in enumerate(NAMES)}

# Joints a rig may lack: they are derived from the others.
FILLABLE = ("spine1", "spine2", "spine3", "head", "left_collar", "right_collar", "left_foot", "right_foot")
REQUIRED = tuple(n for n in NAMES if n not in FILLABLE)
FOOT_JOINTS = (IDX["left_ankle"], IDX["right_ankle"], IDX["left_foot"], IDX["right_foot"])

UNIT_SCALES = {"m": 1.0, "cm": 0.01, "mm": 0.001, "inch": 0.0254}


class RetargetError(ValueError):
    """A motion cannot be mapped onto SMPL22 (missing joints, implausible size, unknown axis)."""


# --- SMPL rest-pose geometry used for the fills -------------------------------------------------------
def _rest_positions() -> np.ndarray:
    off = SMPL22.rest_offsets
    pos = np.zeros((J, 3))
    for j, p in enumerate(SMPL22.parents):
        if p >= 0:
            pos[j] = pos[p] + off[j]
    return pos


REST = _rest_positions()
_SPINE_CHAIN = ("pelvis", "spine1", "spine2", "spine3", "neck")
_SPINE_ARC = np.concatenate([[0.0], np.cumsum(
    [np.linalg.norm(REST[IDX[b]] - REST[IDX[a]]) for a, b in pairwise(_SPINE_CHAIN)])])
_HEAD_RATIO = float(np.linalg.norm(REST[IDX["head"]] - REST[IDX["neck"]])
                    / np.linalg.norm(REST[IDX["neck"]] - REST[IDX["spine3"]]))


def _collar_weights() -> tuple[float, float, float]:
    """Weights (spine3, neck, shoulder) that best rebuild SMPL's rest collars; they sum to one."""
    rows, rhs = [], []
    for side in ("left", "right"):
        s3, nk = REST[IDX["spine3"]], REST[IDX["neck"]]
        sh, co = REST[IDX[f"{side}_shoulder"]], REST[IDX[f"{side}_collar"]]
        rows.append(np.stack([nk - s3, sh - s3], axis=1))
        rhs.append(co - s3)
    (b, c), *_ = np.linalg.lstsq(np.concatenate(rows), np.concatenate(rhs), rcond=None)
    return float(1 - b - c), float(b), float(c)


COLLAR_WEIGHTS = _collar_weights()
_SHIN = float(np.linalg.norm(REST[IDX["left_ankle"]] - REST[IDX["left_knee"]]))
_TOE_FORWARD = float(REST[IDX["left_foot"], 2] - REST[IDX["left_ankle"], 2]) / _SHIN  # ~0.3 shin
_TOE_DROP = float(REST[IDX["left_ankle"], 1] - REST[IDX["left_foot"], 1]) / _SHIN  # ~0.14 shin


# --- joint names ---------------------------------------------------------------------------------------
def normalize_joint_name(name: str) -> str:
    """Case-, prefix- and separator-insensitive key: "mixamorig:LeftUpLeg" -> "leftupleg"."""
    n = name.strip()
    if ":" in n:
        n = n.rsplit(":", 1)[1]  # namespaces: "mixamorig:Hips", "Character1:Hips"
    n = n.lower()
    n = re.sub(r"^(mixamorig|bip0?1|character\d*|armature|rig|def)[_\-. ]+", "", n)
    return re.sub(r"[^a-z0-9]", "", n)


def match_rig(source_names, rigs: dict[str, dict[str, str]]) -> tuple[str, dict[str, str]]:
    """The rig whose map fits ``source_names`` best, as (rig name, map onto the *actual* source names).

    Matching ignores case, namespaces ("mixamorig:"), and separators. A rig qualifies only if every
    required SMPL joint (all but the fillable spine/collar/head/toe joints) is found; among those the one
    matching most joints (plus its "_signature" names) wins.
    """
    lookup = {}
    for n in source_names:
        lookup.setdefault(normalize_joint_name(n), n)
    best = None
    for rig, table in rigs.items():
        mapped = {}
        # "_signature": names only this rig uses (e.g. CMU's "LowerBack"); each one found breaks ties
        bonus = sum(2 for n in table.get("_signature", ()) if normalize_joint_name(n) in lookup)
        for smpl, src in table.items():
            if smpl == "_signature":
                continue
            cands = src if isinstance(src, (list, tuple)) else (src,)
            for c in cands:
                hit = lookup.get(normalize_joint_name(c))
                if hit is not None:
                    mapped[smpl] = hit
                    break
        missing = [n for n in REQUIRED if n not in mapped]
        score = (len(missing) == 0, len(mapped) + bonus)
        if best is None or score > best[0]:
            best = (score, rig, mapped, missing)
    if best is None or best[3]:
        missing = best[3] if best else list(REQUIRED)
        raise RetargetError(
            f"no known rig fits these joints (closest: {best[1] if best else 'none'}; it lacks "
            f"{', '.join(missing)}); pass joint_map={{smpl_joint: source_joint}} for this rig")
    return best[1], best[2]


# --- the steps -------------------------------------------------------------------------------------------
def _bridge_nans(x: np.ndarray) -> np.ndarray:
    """Linear interpolation over time through NaN frames of each joint coordinate (mocap drop-outs)."""
    if np.isfinite(x).all():
        return x
    x = x.copy()
    t = np.arange(x.shape[0])
    flat = x.reshape(x.shape[0], -1)
    for k in range(flat.shape[1]):
        col = flat[:, k]
        ok = np.isfinite(col)
        if not ok.any():
            continue  # a joint missing throughout: left NaN, filled or reported later
        if not ok.all():
            col[~ok] = np.interp(t[~ok], t[ok], col[ok])
    return flat.reshape(x.shape)


def to_y_up(positions: np.ndarray, up: str) -> np.ndarray:
    """Z-up -> Y-up by the proper rotation (-90 degrees about X): (x, y, z) -> (x, z, -y)."""
    up = up.lower()
    if up == "y":
        return positions
    if up == "z":
        return np.stack([positions[..., 0], positions[..., 2], -positions[..., 1]], axis=-1)
    raise RetargetError(f"unknown up axis {up!r}; use 'y' or 'z'")


def guess_up_axis(p: np.ndarray) -> str:
    """'y' or 'z': the axis along which the pelvis->neck vector mostly points over the clip."""
    trunk = np.nanmedian(p[:, IDX["neck"]] - p[:, IDX["pelvis"]], axis=0)
    return "y" if abs(trunk[1]) >= abs(trunk[2]) else "z"


def _median_len(p: np.ndarray, a: str, b: str) -> float | None:
    d = np.linalg.norm(p[:, IDX[b]] - p[:, IDX[a]], axis=-1)
    d = d[np.isfinite(d)]
    return float(np.median(d)) if d.size else None


def estimate_height(p: np.ndarray) -> float:
    """Body height in source units, from median leg and trunk lengths scaled by SMPL's proportions."""
    segs = [("left_hip", "left_knee"), ("left_knee", "left_ankle"), ("right_hip", "right_knee"),
            ("right_knee", "right_ankle"), ("pelvis", "neck"), ("left_shoulder", "left_elbow"),
            ("right_shoulder", "right_elbow")]
    src, ref = 0.0, 0.0
    for a, b in segs:
        m = _median_len(p, a, b)
        if m is not None and m > 0:
            src += m
            ref += float(np.linalg.norm(REST[IDX[b]] - REST[IDX[a]]))
    if ref == 0:
        raise RetargetError("cannot measure the body: no leg, trunk or arm bones are present")
    return 1.7 * src / ref  # SMPL's neutral body is about 1.7 m tall


def resolve_units(p: np.ndarray, units: str | float = "auto") -> tuple[float, str]:
    """(metres per source unit, unit name). ``units`` is 'auto', a name in UNIT_SCALES, or a number."""
    if isinstance(units, (int, float)) and not isinstance(units, bool):
        if units <= 0:
            raise RetargetError(f"unit scale must be positive, got {units}")
        return float(units), f"x{units:g} m"
    if units != "auto":
        try:
            return UNIT_SCALES[units], units
        except KeyError:
            raise RetargetError(f"unknown unit {units!r}; use auto, {', '.join(UNIT_SCALES)} or metres per unit") \
                from None
    h = estimate_height(p)
    name = min(UNIT_SCALES, key=lambda u: abs(np.log(h * UNIT_SCALES[u] / 1.7)))
    height_m = h * UNIT_SCALES[name]
    if not 0.9 <= height_m <= 2.6:
        raise RetargetError(f"cannot guess the units: the body measures {h:.3g} source units, which is "
                            f"{height_m:.2f} m at best ({name}); pass units= explicitly")
    return UNIT_SCALES[name], name


def _forward(p: np.ndarray) -> np.ndarray:
    """Per-frame horizontal forward direction (T, 3): (right->left hip vector) x (+Y), as +X x +Y = +Z."""
    left = p[:, IDX["left_hip"]] - p[:, IDX["right_hip"]]
    fwd = np.cross(left, np.array([0.0, 1.0, 0.0]))
    fwd[:, 1] = 0
    n = np.linalg.norm(fwd, axis=-1, keepdims=True)
    return fwd / np.maximum(n, 1e-9)


def fill_missing_joints(p: np.ndarray) -> np.ndarray:
    """Fill NaN joints of a (T, 22, 3) Y-up metric motion along their chains (see the module docstring)."""
    p = p.copy()
    have = {n: bool(np.isfinite(p[:, IDX[n]]).all()) for n in NAMES}
    missing_req = [n for n in REQUIRED if not have[n]]
    if missing_req:
        raise RetargetError(f"the motion lacks the joints {', '.join(missing_req)}, which cannot be derived")
    # spine chain by rest arc length between the nearest present joints
    present = [k for k, n in enumerate(_SPINE_CHAIN) if have[n]]
    for k, n in enumerate(_SPINE_CHAIN):
        if have[n]:
            continue
        lo = max(i for i in present if i < k)
        hi = min(i for i in present if i > k)
        t = (_SPINE_ARC[k] - _SPINE_ARC[lo]) / (_SPINE_ARC[hi] - _SPINE_ARC[lo])
        a, b = p[:, IDX[_SPINE_CHAIN[lo]]], p[:, IDX[_SPINE_CHAIN[hi]]]
        p[:, IDX[n]] = a + t * (b - a)
    s3, nk = p[:, IDX["spine3"]], p[:, IDX["neck"]]
    if not have["head"]:
        p[:, IDX["head"]] = nk + _HEAD_RATIO * (nk - s3)
    ws, wn, wsh = COLLAR_WEIGHTS
    for side in ("left", "right"):
        if not have[f"{side}_collar"]:
            p[:, IDX[f"{side}_collar"]] = ws * s3 + wn * nk + wsh * p[:, IDX[f"{side}_shoulder"]]
    if not (have["left_foot"] and have["right_foot"]):
        fwd = _forward(p)
        for side in ("left", "right"):
            if have[f"{side}_foot"]:
                continue
            shin = _median_len(p, f"{side}_knee", f"{side}_ankle")
            ankle = p[:, IDX[f"{side}_ankle"]]
            toe = ankle + _TOE_FORWARD * shin * fwd
            toe[:, 1] -= _TOE_DROP * shin
            p[:, IDX[f"{side}_foot"]] = toe
    return p


def facing_angle(p: np.ndarray, frame: int = 0) -> float:
    """Rotation about +Y (radians) that turns frame ``frame``'s right->left hip vector to +X.

    Falls back to the shoulders when the hips are nearly vertical (e.g. lying on one side)."""
    for a, b in (("left_hip", "right_hip"), ("left_shoulder", "right_shoulder")):
        v = p[frame, IDX[a]] - p[frame, IDX[b]]
        horiz = np.hypot(v[0], v[2])
        if horiz > 0.3 * np.linalg.norm(v):
            return float(np.arctan2(v[2], v[0]))
    v = p[frame, IDX["left_hip"]] - p[frame, IDX["right_hip"]]
    return float(np.arctan2(v[2], v[0]))


def rotate_y(p: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    r = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    return p @ r.T


def floor_offset(p: np.ndarray, quantile: float = 0.0) -> float:
    """Height of the floor: a low quantile (0 = minimum) over frames of the lowest foot joint."""
    lowest = np.min(p[:, list(FOOT_JOINTS), 1], axis=1)
    return float(np.quantile(lowest, quantile))


def retarget_positions(positions: np.ndarray, joint_names, joint_map: dict[str, str], *, up: str = "y",
                       units: str | float = "auto", face: bool = True, center: bool = True,
                       floor: bool = True, floor_quantile: float = 0.0) -> tuple[np.ndarray, dict]:
    """Source positions ``(T, K, 3)`` with names ``joint_names`` -> SMPL22 ``(T, 22, 3)`` float64 and info.

    ``joint_map`` maps SMPL22 joint names to source names (missing fillable joints are derived).
    ``up`` is 'y', 'z' or 'auto'. The info dict (JSON-safe) records up axis, unit, scale, the facing
    rotation, the floor shift and which joints were filled.
    """
    src = np.asarray(positions, dtype=np.float64)
    if src.ndim != 3 or src.shape[2] != 3:
        raise RetargetError(f"positions must be (frames, joints, 3), got {src.shape}")
    if src.shape[0] == 0:
        raise RetargetError("the motion has no frames")
    names = list(joint_names)
    if len(names) != src.shape[1]:
        raise RetargetError(f"{len(names)} joint names for {src.shape[1]} joints")
    where = {n: i for i, n in enumerate(names)}
    unknown = [f"{k}->{v}" for k, v in joint_map.items() if k not in IDX or v not in where]
    if unknown:
        raise RetargetError(f"joint map entries name unknown joints: {', '.join(unknown)}")
    p = np.full((src.shape[0], J, 3), np.nan)
    for smpl, s in joint_map.items():
        p[:, IDX[smpl]] = src[:, where[s]]
    p = _bridge_nans(p)
    unmapped = [n for n in REQUIRED if n not in joint_map]
    if unmapped:
        raise RetargetError(f"the motion lacks the joints {', '.join(unmapped)}, which cannot be derived; "
                            "add them to the joint map")
    for n in REQUIRED:
        if not np.isfinite(p[:, IDX[n]]).all():
            raise RetargetError(f"the source joint {joint_map[n]!r} (mapped to {n!r}) has no finite positions")
    up_used = guess_up_axis(p) if up == "auto" else up.lower()
    p = to_y_up(p, up_used)
    scale, unit = resolve_units(p, units)
    p = p * scale
    filled = [n for n in NAMES if not np.isfinite(p[:, IDX[n]]).all()]
    p = fill_missing_joints(p)
    angle = facing_angle(p) if face else 0.0
    p = rotate_y(p, angle) if face else p
    shift = np.zeros(3)
    if center:
        shift[[0, 2]] = -p[0, IDX["pelvis"], [0, 2]]
    if floor:
        shift[1] = -floor_offset(p, floor_quantile)
    p = p + shift
    info = {"up_axis": up_used, "unit": unit, "unit_scale_m": scale, "facing_rotation_deg": float(np.degrees(angle)),
            "translation_m": shift.tolist(), "filled_joints": filled}
    return p, info


def output_times(duration: float, fps: float) -> np.ndarray:
    """Sample times ``k / fps`` covering ``[0, duration]``: ``floor(duration * fps) + 1`` frames."""
    if fps <= 0:
        raise ValueError(f"fps must be positive, got {fps}")
    n = int(np.floor(duration * fps + 1e-6)) + 1
    return np.arange(n) / float(fps)
