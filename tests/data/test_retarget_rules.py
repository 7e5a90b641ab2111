"""Retargeting rules: fills along chains, Z-up, units, facing, floor, rig matching."""
import numpy as np
import pytest

from core.data.retarget import (
    COLLAR_WEIGHTS,
    REST,
    RetargetError,
    match_rig,
    normalize_joint_name,
    resolve_units,
    retarget_positions,
)
from core.skeleton import SMPL22

NAMES = list(SMPL22.joint_names)
IDX = {n: i for i, n in enumerate(NAMES)}


def _rest(frames=4):
    p = np.repeat(REST[None], frames, axis=0).copy()
    p[:, :, 1] -= REST[:, 1].min()
    return p


def test_fills_follow_the_chains_and_reproduce_smpl_rest():
    full = _rest()
    kept = [n for n in NAMES if n not in ("spine1", "spine3", "head", "left_collar", "right_collar")]
    p, info = retarget_positions(full[:, [IDX[n] for n in kept]], kept, {n: n for n in kept}, units="m",
                                 face=False, center=False, floor=False)
    assert set(info["filled_joints"]) == {"spine1", "spine3", "head", "left_collar", "right_collar"}
    # spines lie on the pelvis-spine2 and spine2-neck segments; the collar weights sum to one
    for j, (a, b) in (("spine1", ("pelvis", "spine2")), ("spine3", ("spine2", "neck"))):
        d = np.cross(p[0, IDX[j]] - p[0, IDX[a]], p[0, IDX[b]] - p[0, IDX[a]])
        assert np.linalg.norm(d) < 1e-9
    assert sum(COLLAR_WEIGHTS) == pytest.approx(1.0)
    np.testing.assert_allclose(p[0, IDX["left_collar"]], full[0, IDX["left_collar"]], atol=0.03)
    head_dir = p[0, IDX["head"]] - p[0, IDX["neck"]]
    up_dir = p[0, IDX["neck"]] - p[0, IDX["spine3"]]
    assert np.dot(head_dir, up_dir) / np.linalg.norm(head_dir) / np.linalg.norm(up_dir) > 0.999


def test_toes_are_derived_forward_of_the_ankle_at_floor_height():
    full = _rest()
    kept = [n for n in NAMES if n not in ("left_foot", "right_foot")]
    p, _ = retarget_positions(full[:, [IDX[n] for n in kept]], kept, {n: n for n in kept}, units="m")
    for side in ("left", "right"):
        toe = p[0, IDX[f"{side}_foot"]] - p[0, IDX[f"{side}_ankle"]]
        assert toe[2] > 0.1 and toe[1] < -0.04
    assert p[0, [IDX["left_foot"], IDX["right_foot"]], 1].min() == pytest.approx(0.0, abs=1e-9)


def test_zup_units_facing_and_floor():
    full = _rest()
    # turn the body to face +X (left towards -Z), lift it, express it Z-up in centimetres
    c, s = np.cos(np.pi / 2), np.sin(np.pi / 2)
    ry = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    src = full @ ry.T + [3.0, 0.5, -2.0]
    zup = np.stack([src[..., 0], -src[..., 2], src[..., 1]], axis=-1) * 100
    p, info = retarget_positions(zup, NAMES, {n: n for n in NAMES}, up="auto")
    assert info["up_axis"] == "z" and info["unit"] == "cm"
    left = p[0, IDX["left_hip"]] - p[0, IDX["right_hip"]]
    assert left[0] > 0 and abs(left[2]) < 1e-9
    assert p[:, list(SMPL22.foot_joints), 1].min() == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(p[0, 0, [0, 2]], [0, 0], atol=1e-9)
    # bone lengths survive every step (rigid transforms and one uniform scale)
    np.testing.assert_allclose(SMPL22.bone_lengths(p), SMPL22.bone_lengths(full), atol=1e-9)


def test_unit_guess_and_errors():
    full = _rest()
    assert resolve_units(full * 100)[1] == "cm"
    assert resolve_units(full / 0.0254)[1] == "inch"
    assert resolve_units(full * 1000)[1] == "mm"
    with pytest.raises(RetargetError, match="cannot guess the units"):
        resolve_units(full * 7)
    with pytest.raises(RetargetError, match="lacks the joints left_knee"):
        kept = [n for n in NAMES if n != "left_knee"]
        retarget_positions(full[:, [IDX[n] for n in kept]], kept, {n: n for n in kept})


def test_rig_matching_ignores_case_and_prefixes():
    assert normalize_joint_name("mixamorig:LeftUpLeg") == "leftupleg"
    assert normalize_joint_name("Left_Up_Leg") == "leftupleg"
    from core.data.bvh import BVH_RIGS
    names = ["mixamorig:" + n for n in ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Head")]
    for side in ("Left", "Right"):
        names += [f"mixamorig:{side}{n}" for n in ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot",
                                                     "ToeBase")]
    rig, m = match_rig(names, BVH_RIGS)
    assert rig == "mixamo" and m["left_ankle"] == "mixamorig:LeftFoot" and m["left_foot"] == "mixamorig:LeftToeBase"
    cmu = ["Hips", "LHipJoint", "LeftUpLeg", "LeftLeg", "LeftFoot", "LeftToeBase", "RHipJoint", "RightUpLeg",
           "RightLeg", "RightFoot", "RightToeBase", "LowerBack", "Spine", "Spine1", "Neck", "Neck1", "Head",
           "LeftShoulder", "LeftArm", "LeftForeArm", "LeftHand", "RightShoulder", "RightArm", "RightForeArm",
           "RightHand"]
    rig, m = match_rig(cmu, BVH_RIGS)
    assert rig == "cmu_bvh" and m["spine1"] == "LowerBack" and m["neck"] == "Neck1"
    rig, _ = match_rig(NAMES, BVH_RIGS)
    assert rig == "smpl"
