"""The dispatcher, ASF/AMC forward kinematics and DeepMimic parsing on small files."""
import json

import numpy as np
import pytest

from core.data import asf_amc
from core.data.deepmimic import load_deepmimic
from core.data.loaders import MotionFormatError, load_motion
from core.skeleton import SMPL22


def _rest22():
    pos = np.zeros((22, 3))
    for j, p in enumerate(SMPL22.parents):
        if p >= 0:
            pos[j] = pos[p] + SMPL22.rest_offsets[j]
    return pos


def _walk_npy(tmp_path, name="walk_test.npy", units=1.0):
    n = 31
    m = np.repeat(_rest22()[None], n, axis=0)
    m[:, :, 2] += np.linspace(0, 1, n)[:, None]
    path = tmp_path / name
    np.save(path, (m * units).astype(np.float32))
    return path


def test_npy_layouts_units_and_errors(tmp_path):
    clip = load_motion(_walk_npy(tmp_path), source_fps=30)
    assert clip.n_frames == 31 and clip.meta["rig"] == "smpl"
    cm = load_motion(_walk_npy(tmp_path, "walk_cm.npy", units=100.0), source_fps=30)
    assert cm.meta["unit"] == "cm"
    np.testing.assert_allclose(cm.positions, clip.positions, atol=1e-5)
    zup = np.load(tmp_path / "walk_test.npy")
    zup = np.stack([zup[..., 0], -zup[..., 2], zup[..., 1]], axis=-1)  # the same motion, Z-up
    np.save(tmp_path / "walk_zup.npy", zup)
    z = load_motion(tmp_path / "walk_zup.npy", source_fps=30)
    assert z.meta["up_axis"] == "z"
    np.testing.assert_allclose(z.positions, clip.positions, atol=1e-5)
    with pytest.raises(MotionFormatError, match="no frame rate: pass source_fps"):
        load_motion(tmp_path / "walk_test.npy")
    np.save(tmp_path / "odd.npy", np.zeros((3, 7, 3), np.float32))
    with pytest.raises(MotionFormatError, match="7 joints and no joint names"):
        load_motion(tmp_path / "odd.npy", source_fps=30)
    (tmp_path / "x.xyz").write_text("")
    with pytest.raises(MotionFormatError, match="unsupported motion file type"):
        load_motion(tmp_path / "x.xyz")


ASF = """:version 1.10
:name TEST
:units
  mass 1.0
  length 0.45
  angle deg
:root
   order TX TY TZ RX RY RZ
   axis XYZ
   position 0 0 0
   orientation 0 0 0
:bonedata
  begin
     id 1
     name a
     direction 1 0 0
     length 2
     axis 0 0 90 XYZ
    dof rx
  end
  begin
     id 2
     name b
     direction 0 1 0
     length 1
     axis 0 0 0 XYZ
  end
:hierarchy
  begin
    root a
    a b
  end
"""


def test_asf_fk_by_hand(tmp_path):
    (tmp_path / "t.asf").write_text(ASF)
    (tmp_path / "t.amc").write_text(":FULLY-SPECIFIED\n:DEGREES\n1\nroot 1 2 3 0 0 0\na 0\n2\nroot 0 0 0 0 90 0\na 90\n")
    skel = asf_amc.parse_asf(tmp_path / "t.asf")
    frames, values = asf_amc.parse_amc(tmp_path / "t.amc", skel)
    names, pos = asf_amc.forward_kinematics(skel, values)
    assert names == ["root", "a", "b"] and frames.tolist() == [1, 2]
    np.testing.assert_allclose(pos[0], [[1, 2, 3], [3, 2, 3], [3, 3, 3]], atol=1e-9)
    # frame 2: root Ry(90); bone a: C = Rz(90), M = Rx(90) -> C M C^-1 = Ry(90) about the world
    # so a's direction (1,0,0) -> Ry(90) Ry(90) (1,0,0) = (-1, 0, 0); b's (0,1,0) is unchanged
    np.testing.assert_allclose(pos[1], [[0, 0, 0], [-2, 0, 0], [-2, 1, 0]], atol=1e-9)
    (tmp_path / "bad.amc").write_text("1\nroot 1 2 3 0 0\na 0\n")
    with pytest.raises(MotionFormatError, match="bad.amc, line 2: bone 'root' has 5 values"):
        asf_amc.parse_amc(tmp_path / "bad.amc", skel)
    (tmp_path / "bad2.amc").write_text("1\nroot 1 2 3 0 0 0\nzz 0\n")
    with pytest.raises(MotionFormatError, match="line 3: unknown bone 'zz'"):
        asf_amc.parse_amc(tmp_path / "bad2.amc", skel)


def test_deepmimic_format_errors(tmp_path):
    p = tmp_path / "humanoid3d_walk.txt"
    p.write_text('{"Loop": "wrap", "Frames": [[0.1, 1, 2]]}')
    with pytest.raises(MotionFormatError, match="frame 0 has 3 values"):
        load_deepmimic(p)
    p.write_text('{"Loop": "wrap",\n "Frames": [[0.1, 1, 2]\n')
    with pytest.raises(MotionFormatError, match="humanoid3d_walk.txt, line 3: not valid JSON"):
        load_deepmimic(p)
    p.write_text(json.dumps({"Frames": []}))
    with pytest.raises(MotionFormatError, match="no frames"):
        load_motion(p)


def test_deepmimic_rest_pose_by_hand(tmp_path):
    ident = [1.0, 0.0, 0.0, 0.0]
    body = []
    for _ in range(2):  # right side then left side: hip q, knee, ankle q, shoulder q, elbow
        body += ident + [0.0] + ident + ident + [0.0]
    frame = [0.5, 0.0, 0.9, 0.0] + ident * 3 + body
    p = tmp_path / "humanoid3d_stand.txt"
    last = [0.0] + frame[1:]  # the last frame's dt is 0, as in the pybullet clips
    p.write_text(json.dumps({"Loop": "none", "Frames": [frame, last]}))
    clip = load_deepmimic(p, fps=10)
    assert clip.n_frames == 6
    idx = {n: i for i, n in enumerate(SMPL22.joint_names)}
    pos = clip.positions[0]
    np.testing.assert_allclose(pos[idx["left_hip"]] - pos[idx["right_hip"]], [2 * 0.339548 * 0.25, 0, 0], atol=1e-6)
    np.testing.assert_allclose(pos[idx["left_hip"], 1] - pos[idx["left_knee"], 1], 1.686184 * 0.25, atol=1e-6)
    np.testing.assert_allclose(pos[idx["left_foot"]] - pos[idx["left_ankle"]], [0, -0.05, 0.11], atol=1e-6)
    assert pos[:, 1].min() >= -1e-6 and pos[idx["left_foot"], 1] == pytest.approx(0.0, abs=1e-6)
