"""The Dance-with-Melody loader: the point mapping checked on the real dances, and named refusals of bad files."""
import json
from pathlib import Path

import numpy as np
import pytest

from core.data.dance_melody import (
    JOINT_MAP,
    N_POINTS,
    dance_folders,
    load_dance_melody,
    read_dance_points,
    style_of,
    style_texts,
)
from core.data.loaders import MotionFormatError, load_motion
from core.skeleton import SMPL22

IDX = {n: i for i, n in enumerate(SMPL22.joint_names)}


def _seg(p, a, b):
    return np.linalg.norm(p[:, IDX[b]] - p[:, IDX[a]], axis=-1)


# --- a synthetic dance in the file format, from an SMPL22 motion --------------------------------------------
def _smpl_walk(n=60):
    """A plausible SMPL22 motion in metres: the rest pose stepping forward (+Z) with swinging legs."""
    from core.data.retarget import REST
    p = np.tile(REST, (n, 1, 1)).astype(np.float64)
    p[..., 1] += 0.95
    t = np.arange(n) / 25.0
    p[:, :, 2] += 0.8 * t[:, None]
    for side, sign in (("left", 1), ("right", -1)):
        for j in ("knee", "ankle", "foot"):
            p[:, IDX[f"{side}_{j}"], 2] += sign * 0.15 * np.sin(2 * np.pi * t)
    return p


def _to_points(smpl_m: np.ndarray, turn_deg: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The 23 points (cm) of an SMPL22 motion, laid out as the dataset does, and the body centre."""
    a = np.radians(turn_deg)
    rot = np.array([[np.cos(a), 0, np.sin(a)], [0, 1, 0], [-np.sin(a), 0, np.cos(a)]])
    q = smpl_m @ rot.T * 100.0
    def g(n):
        return q[:, IDX[n]]
    pts = np.zeros((q.shape[0], N_POINTS, 3))
    side = {"left": (12, 13, 15, 16, 17, 18, 19, 20), "right": (3, 4, 6, 7, 8, 9, 10, 11)}
    for s, (sh, el, wr, hip, kn, an, heel, toe) in side.items():
        pts[:, sh], pts[:, el], pts[:, wr] = g(f"{s}_shoulder"), g(f"{s}_elbow"), g(f"{s}_wrist")
        pts[:, hip], pts[:, kn], pts[:, an], pts[:, toe] = g(f"{s}_hip"), g(f"{s}_knee"), g(f"{s}_ankle"), g(f"{s}_foot")
        pts[:, heel] = g(f"{s}_ankle") + np.array([0.0, -5.0, 0.0]) @ rot.T
    pts[:, 5] = 0.5 * (pts[:, 4] + pts[:, 6])
    pts[:, 14] = 0.5 * (pts[:, 13] + pts[:, 15])
    pts[:, 21], pts[:, 22] = pts[:, 14] + 5.0, pts[:, 6] + 5.0
    pts[:, 2] = g("spine1")
    ear = (g("left_shoulder") - g("right_shoulder")) * 0.25
    pts[:, 0], pts[:, 1] = g("head") - ear, g("head") + ear
    center = g("pelvis").copy()
    return pts - center[:, None], center


def _write(folder, pts, center, config=(0, None), length=None):
    folder.mkdir(parents=True, exist_ok=True)
    body = {"length": len(center) if length is None else length, "center": center.tolist(),
            "skeletons": pts.tolist()}
    (folder / "skeletons.json").write_text(json.dumps(body))
    if config is not None:
        start, end = config
        (folder / "config.json").write_text(json.dumps({"start_position": start,
                                                        "end_position": end if end is not None else start + len(center)}))
    return folder


@pytest.fixture
def synthetic(tmp_path):
    pts, center = _to_points(_smpl_walk(), turn_deg=70.0)
    return _write(tmp_path / "DANCE_C_3", pts, center, config=(50, None))


def test_synthetic_round_trip_recovers_the_body_facing_plus_z(synthetic):
    clip = load_motion(synthetic)                          # a folder dispatches to the dance loader
    p = clip.positions
    assert clip.meta["format"] == "dance_with_melody" and clip.meta["style"] == "cha-cha"
    assert clip.texts == style_texts("cha-cha") and clip.texts[0] == "a cha-cha"
    assert clip.meta["music_offset_s"] == pytest.approx(50 / 25)
    assert clip.music is None                              # no audio.mp3 in the folder
    assert clip.n_frames == int(np.floor((60 - 1) / 25 * 30 + 1e-6)) + 1      # 25 -> 30 fps
    left = p[0, IDX["left_hip"]] - p[0, IDX["right_hip"]]
    assert left[0] > 0 and abs(left[2]) < 1e-6
    assert p[-1, 0, 2] - p[0, 0, 2] > 1.5                  # it walked forward (+Z) after the facing rotation
    assert np.median(_seg(p, "left_hip", "left_knee")) == pytest.approx(
        np.median(np.linalg.norm(_smpl_walk()[:, IDX["left_knee"]] - _smpl_walk()[:, IDX["left_hip"]], axis=-1)), abs=0.01)
    assert abs(p[:, list(SMPL22.foot_joints), 1].min(axis=1).min()) < 0.01
    assert SMPL22.bone_lengths(p).std(axis=0).max() < 1e-4   # rigid bones


def test_skeletons_json_path_and_rigid_option(synthetic):
    a = load_motion(synthetic / "skeletons.json", rigid=False)
    b = load_dance_melody(synthetic)
    assert a.n_frames == b.n_frames and a.meta.get("rigid") is None and b.meta["rigid"] is True
    assert b.meta["rig_fit_mean_cm"] < 1.0                 # an exact rig is refitted almost exactly


def test_style_names():
    assert style_of("DANCE_W_12") == "waltz" and style_of("DANCE_T_1") == "tango" and style_of("other") is None
    assert style_texts("waltz")[0] == "a waltz"


# --- bad files ------------------------------------------------------------------------------------------------
def _bad(tmp_path, body=None, raw=None, config="default", name="DANCE_W_1"):
    folder = tmp_path / name
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "skeletons.json").write_text(raw if raw is not None else json.dumps(body))
    if config == "default":
        (folder / "config.json").write_text('{"start_position": 0, "end_position": 10}')
    elif config is not None:
        (folder / "config.json").write_text(config)
    return folder


def _good_body(n=10):
    pts, center = _to_points(_smpl_walk(n))
    return {"length": n, "center": center.tolist(), "skeletons": pts.tolist()}


@pytest.mark.parametrize("mutate, expect", [
    (lambda b: b.pop("center"), 'with "center" and "skeletons"'),
    (lambda b: b.update(skeletons=[row[:22] for row in b["skeletons"]]), "shape (frames, 23, 3)"),
    (lambda b: b.update(center=b["center"][:-1]), '"center" has 9 frames but "skeletons" has 10'),
    (lambda b: b.update(length=12), '"length" says 12 frames but the file holds 10'),
    (lambda b: b["skeletons"][3][4].__setitem__(1, float("nan")), "NaN or infinite positions (first: frame 3)"),
    (lambda b: b.update(skeletons=b["skeletons"][:1], center=b["center"][:1], length=1), "at least 2 are needed"),
    (lambda b: b["skeletons"][2].__setitem__(0, "x"), "list of numeric"),
])
def test_bad_skeleton_files_are_refused_by_name(tmp_path, mutate, expect):
    body = _good_body()
    mutate(body)
    folder = _bad(tmp_path, body=json.loads(json.dumps(body).replace("NaN", "NaN")))
    with pytest.raises(MotionFormatError) as err:
        load_motion(folder)
    assert "skeletons.json" in str(err.value) and expect in str(err.value)


def test_truncated_and_missing_files(tmp_path):
    text = json.dumps(_good_body())
    folder = _bad(tmp_path, raw=text[: len(text) // 2])
    with pytest.raises(MotionFormatError, match=r"skeletons.json.*not valid JSON.*truncated"):
        load_motion(folder)
    folder = _bad(tmp_path / "b", body=_good_body(), config='{"start_position": -3}')
    with pytest.raises(MotionFormatError, match=r"config.json.*start_position.*>= 0, got -3"):
        load_motion(folder)
    folder = _bad(tmp_path / "c", body=_good_body(), config='{"end_position": 3}')
    with pytest.raises(MotionFormatError, match=r"config.json.*numeric \"start_position\""):
        load_motion(folder)
    with pytest.raises(MotionFormatError, match=r"skeletons.json is missing"):
        read_dance_points(tmp_path / "empty_dance" / "skeletons.json")


# --- the real dances --------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def real_dances(request):
    from core.paths import data_root
    root = data_root() / "dance" / "dance_with_melody"
    if not root.is_dir():
        pytest.skip(f"the Dance-with-Melody data is not at {root} (set MOFUSION_DATA)")
    folders = dance_folders(root)
    picks = [f for f in folders if f.name in ("DANCE_W_1", "DANCE_C_2", "DANCE_R_3", "DANCE_T_1")] or folders[:3]
    return {f.name: load_dance_melody(f) for f in picks}


def test_real_dances_mapping_facts(real_dances):
    for name, clip in real_dances.items():
        p = clip.positions
        # facing: at frame 0 the left hip is at +X and the toes point ahead (+Z) of the ankles
        left = p[0, IDX["left_hip"]] - p[0, IDX["right_hip"]]
        assert left[0] > 0 and abs(left[2]) < 1e-3, name
        toes = (p[:, IDX["left_foot"]] + p[:, IDX["right_foot"]] - p[:, IDX["left_ankle"]] - p[:, IDX["right_ankle"]])
        hips = p[:, IDX["left_hip"]] - p[:, IDX["right_hip"]]
        # the toes point where a right-handed "left = +X" body faces: forward = left x up, over nearly all frames
        forward = np.cross(hips, [0.0, 1.0, 0.0])
        agree = np.mean(np.einsum("ni,ni->n", forward[:, [0, 2]], toes[:, [0, 2]]) > 0)
        assert agree > 0.9, (name, agree)
        # the knees bend forwards: the knee lies ahead of the hip-ankle line, on the toes' side
        for side in ("left", "right"):
            mid = 0.5 * (p[:, IDX[f"{side}_hip"]] + p[:, IDX[f"{side}_ankle"]])
            knee_ahead = np.einsum("ni,ni->n", (p[:, IDX[f"{side}_knee"]] - mid)[:, [0, 2]], forward[:, [0, 2]])
            assert np.mean(knee_ahead > -0.01) > 0.8, (name, side)
        # feet on the floor: the lowest foot joint is near y = 0 in most frames
        low = p[:, list(SMPL22.foot_joints), 1].min(axis=1)
        assert abs(np.quantile(low, 0.005)) < 0.01 and np.median(low) < 0.06, name
        # plausible bone lengths (metres) and height, rigid bones
        for side in ("left", "right"):
            assert 0.38 <= np.median(_seg(p, f"{side}_hip", f"{side}_knee")) <= 0.55, name
            assert 0.26 <= np.median(_seg(p, f"{side}_knee", f"{side}_ankle")) <= 0.45, name
            assert 0.22 <= np.median(_seg(p, f"{side}_shoulder", f"{side}_elbow")) <= 0.38, name
            assert 0.18 <= np.median(_seg(p, f"{side}_elbow", f"{side}_wrist")) <= 0.32, name
        assert 1.35 <= np.median(p[:, IDX["head"], 1]) <= 1.95, name
        assert SMPL22.bone_lengths(p).std(axis=0).max() < 1e-4, name
        assert clip.meta["rig_fit_mean_cm"] < 3.0, name


def test_real_dances_left_hand_is_held_high(real_dances):
    """The SMPL-left hand (points 12-15) is the leader's raised hand in a closed hold in most dances."""
    raised = [np.mean(c.positions[:, IDX["left_wrist"], 1] > c.positions[:, IDX["right_wrist"], 1])
              for c in real_dances.values()]
    assert np.mean(raised) > 0.55, raised


def test_real_dance_song_and_offset(real_dances):
    for clip in real_dances.values():
        cfg = json.loads((Path(clip.source).parent / "config.json").read_text())
        assert clip.meta["music_offset_s"] == pytest.approx(cfg["start_position"] / 25.0)
        assert clip.music is not None and clip.music.endswith("audio.mp3")
        assert clip.meta["source_frames"] == json.loads(Path(clip.source).read_text())["length"]


def test_joint_map_covers_the_required_joints():
    from core.data.retarget import REQUIRED
    assert set(REQUIRED) <= set(JOINT_MAP)
