"""The physical-plausibility judgement, anchored on real motion: every real source passes it, and the same motion
put through what a drifting generator does (growing, floating, sinking, racing) fails it, for the right reason."""
from __future__ import annotations

import glob

import numpy as np
import pytest

from core.plausibility import PlausibilityError, judge, judge_all
from core.skeleton import SMPL22


@pytest.fixture(scope="module")
def waltz(shared_data):
    from core.data.dance_melody import load_dance_melody
    return load_dance_melody(shared_data / "dance" / "dance_with_melody" / "DANCE_W_6").positions[:1800].astype(float)


def _grown(p: np.ndarray, per_8s: float) -> np.ndarray:
    """The dance scaled about its root by ``per_8s`` a window of 8 s (what chained windows did), feet on the floor."""
    s = per_8s ** (np.arange(p.shape[0]) / 30.0 / 8.0)
    q = p[:, :1] + (p - p[:, :1]) * s[:, None, None]
    return q - [0.0, q[:, [7, 8, 10, 11], 1].min() - p[:, [7, 8, 10, 11], 1].min(), 0.0]


def test_real_motion_of_every_flat_floor_source_is_plausible(shared_data):
    from core.data.dance_melody import dance_folders
    from core.data.loaders import load_motion
    paths = [str(f) for f in dance_folders(shared_data / "dance" / "dance_with_melody")][::4]
    paths += sorted(glob.glob(str(shared_data / "motion" / "deepmimic" / "humanoid3d_*.txt")))
    paths += sorted(glob.glob(str(shared_data / "motion" / "cmu_salsa" / "*.bvh")))[:2]
    clips = [load_motion(p) for p in paths]
    clips.append(load_motion(shared_data / "motion" / "cmu_01" / "01_playground.amc",
                             asf=shared_data / "motion" / "cmu_01" / "01_playground.asf"))
    for clip in clips:
        j = judge(clip.positions, SMPL22, clip.fps)
        assert j.plausible, f"{clip.name}: {j.line()}"


def test_climbing_onto_boxes_is_outside_the_flat_floor_it_judges(shared_data):
    from core.data.loaders import load_motion
    clip = load_motion(sorted(glob.glob(str(shared_data / "motion" / "holosoma_climb" / "*.npy")))[0])
    j = judge(clip.positions, SMPL22, clip.fps)
    assert not j.plausible and any("floor" in p for p in j.problems)


def test_a_dance_growing_as_chained_windows_did_fails_on_its_bones(waltz):
    assert judge(waltz, SMPL22).plausible
    j = judge(_grown(waltz, 1.05), SMPL22)          # 5 % a window: the bundled model's measured drift
    assert not j.plausible and any("bone" in p for p in j.problems)
    assert j.mean_bone_m[1] > 1.3 * j.mean_bone_m[0]


def test_floating_and_sinking_fail_on_the_floor(waltz):
    lifted = judge(waltz + [0.0, 0.5, 0.0], SMPL22)
    assert not lifted.plausible and any("touches the floor" in p for p in lifted.problems)
    sunk = judge(waltz - [0.0, 0.2, 0.0], SMPL22)
    assert not sunk.plausible and any("below the floor" in p for p in sunk.problems)
    rising = waltz.copy()
    rising[..., 1] += np.linspace(0.0, 1.0, rising.shape[0])[:, None]
    assert not judge(rising, SMPL22).plausible


def test_racing_fails_on_speed_but_twice_a_waltz_is_a_person(waltz):
    assert judge(waltz[::2], SMPL22).plausible
    j = judge(waltz[::4], SMPL22)
    assert not j.plausible and any("m/s" in p for p in j.problems)


def test_rest_lengths_given_catch_a_limb_of_the_wrong_size(waltz):
    from core.character import bone_lengths
    rest = np.median(bone_lengths(waltz, SMPL22.parents), axis=0)
    long_arm = waltz.copy()
    long_arm[:, 20] = long_arm[:, 18] + (long_arm[:, 20] - long_arm[:, 18]) * 1.3      # the left forearm
    assert judge(long_arm, SMPL22).plausible                       # consistent with itself ...
    j = judge(long_arm, SMPL22, rest_lengths=rest)                 # ... but not with the character's bones
    assert not j.plausible and any("bone" in p for p in j.problems)


def test_judge_all_and_bad_input():
    from core.testing import rest_pose
    good = np.repeat(rest_pose()[None], 60, axis=0).astype(float)
    good[..., 1] -= good[:, [7, 8, 10, 11], 1].min()                # standing on the floor
    bad = good.copy()
    bad[30:] = np.nan
    summary = judge_all([good, bad], SMPL22)
    assert not summary["plausible"] and summary["implausible"] == 1 and "NaN" in summary["worst"]
    with pytest.raises(PlausibilityError, match="positions must be"):
        judge(good[:, :5], SMPL22)
