"""The editor's Qt-free model: pins, their constraint, the frames an edit changes, settings and styles."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from core.editing.pins import Pin, Pins, changed_frames
from core.editing.settings import SAMPLERS, GenerationSettings
from core.io.checkpoint import CheckpointConfig


def motion(n=40, j=22, seed=0):
    rng = np.random.default_rng(seed)
    m = rng.normal(size=(n, j, 3)).astype(np.float32)
    m[:, :, 0] += np.linspace(0, 4, n)[:, None]            # the dancer travels
    return m


def test_a_keyframe_pins_the_whole_pose_in_the_world():
    m = motion()
    pins = Pins().added(Pin.from_motion("keyframe", m, 10, 11))
    c = pins.constraint(40, 22, m)
    assert c.mask[10].all() and c.mask.sum() == 22
    np.testing.assert_allclose(c.values[10], m[10], atol=1e-6)
    assert pins.keyframes == [10] and len(pins.keyframe_poses(22)) == 1


def test_a_joint_group_is_held_relative_to_the_root_wherever_the_root_goes():
    m = motion()
    arms = (16, 17, 18, 19)
    pin = Pin.from_motion("joints", m, 5, 9, arms, "arms")
    assert pin.relative and pin.root.shape == (4, 3)
    moved = m + np.float32(3.0)                             # the motion moved on since
    c = Pins((pin,)).constraint(40, 22, moved)
    rel = c.values[5:9][:, list(arms)] - c.values[5:9, :1]
    np.testing.assert_allclose(rel, m[5:9][:, list(arms)] - m[5:9, :1], atol=1e-5)
    # saved beside the moved motion, the same pin reads the same relative pose back
    saved = Pins((pin,)).for_motion(moved)
    assert saved.items[0].root is None
    c2 = saved.constraint(40, 22, moved)
    np.testing.assert_allclose(c2.values[5:9][:, list(arms)] - c2.values[5:9, :1], rel, atol=1e-5)


def test_a_root_pin_carries_the_relative_pins_on_the_same_frames():
    m = motion()
    arms = Pin.from_motion("joints", m, 0, 5, (16, 17), "arms")
    root = Pin("joints", 0, 5, (0,), m[:5, [0]] + np.float32(1.0), "root")
    c = Pins((arms, root)).constraint(40, 22, m)
    np.testing.assert_allclose(c.values[:5, 0], m[:5, 0] + 1.0, atol=1e-6)
    np.testing.assert_allclose(c.values[:5, 16] - c.values[:5, 0], m[:5, 16] - m[:5, 0], atol=1e-5)


def test_edits_say_which_frames_they_changed():
    m = motion()
    a = Pins().added(Pin.from_motion("keyframe", m, 3, 4))
    b = a.added(Pin.from_motion("seed", m, 10, 15))
    assert np.flatnonzero(changed_frames(a, b, 40)).tolist() == [10, 11, 12, 13, 14]
    assert np.flatnonzero(changed_frames(b, b.without_frame(3), 40)).tolist() == [3]
    assert not changed_frames(b, b, 40).any()
    assert b.added(Pin.from_motion("keyframe", m, 3, 4)).keyframes == [3]     # one keyframe per frame


def test_bad_pins_are_refused_with_the_problem_named():
    m = motion()
    with pytest.raises(ValueError, match="outside the motion"):
        Pin.from_motion("keyframe", m, 39, 41)
    with pytest.raises(ValueError, match="unknown pin kind"):
        Pins((Pin("wiggle", 0, 1, tuple(range(22)), m[:1]),)).constraint(40, 22)
    with pytest.raises(ValueError, match="needs the motion"):
        Pins((Pin("joints", 0, 1, (5,), m[:1, [5]]),)).constraint(40, 22)
    assert not Pins((Pin.from_motion("keyframe", m, 30, 31),)).fits(20, 22)


def test_settings_join_style_and_text_and_survive_a_round_trip():
    s = GenerationSettings(text="with big arms", style="a tango").replaced(steps=10)
    assert s.sampling.steps == 10 and s.to_dict()["steps"] == 10
    assert s.prompt == "a tango, with big arms"
    assert GenerationSettings.from_dict({**s.to_dict(), "unknown": 1}) == s
    assert "dpmpp" in SAMPLERS
    with pytest.raises(ValueError, match="unknown sampler"):
        GenerationSettings().replaced(sampler="euler")
    def styles_of(config):
        return CheckpointConfig.from_dict(config).styles
    assert styles_of({"conditioning": {"styles": ["a waltz", "", 3, "a rumba"]}}) == ("a waltz", "a rumba")
    assert styles_of({"conditioning": {}}) == () and styles_of({}) == ()


def test_feet_are_planted_and_the_tempo_locked_by_default_and_tempo_lock_needs_a_model_with_tempi():
    s = GenerationSettings()
    assert s.sampling.plant_feet is True and s.sampling.tempo_lock is True
    old_project = {k: v for k, v in s.to_dict().items() if k not in ("plant_feet", "tempo_lock")}
    assert GenerationSettings.from_dict(old_project).sampling.plant_feet is True   # projects saved before these
    def tempo_lock_available(config):
        return CheckpointConfig.from_dict(config).tempo_lock_available
    music = {"music": {"sample_rate": 16000}}
    assert tempo_lock_available({"conditioning": {**music, "style_tempo": {"all": 110.0}}})
    assert not tempo_lock_available({"conditioning": {**music}})
    assert not tempo_lock_available({"conditioning": {"music": None, "style_tempo": {"all": 110.0}}})


def test_the_editing_model_imports_neither_qt_nor_torch():
    code = ("import sys, core.editing.pins, core.editing.settings, core.project; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] in ('PySide6', 'torch', 'pyvista')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
