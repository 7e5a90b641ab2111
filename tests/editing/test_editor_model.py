"""The evented editing model, its undo commands and stack, without Qt: what the views are told and when, and
that undo restores exactly what was shown."""
from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest

from core.editing.commands import MotionCommand, PinsCommand
from core.editing.events import Event
from core.editing.history import HISTORY_LIMIT, HistoryEntry
from core.editing.model import CheckpointInfo, EditorModel, MotionState
from core.editing.pins import Pin, Pins
from core.editing.settings import GenerationSettings
from core.editing.undo import UndoCommand, UndoStack
from core.request_settings import RequestSettings
from core.skeleton import SMPL22


def motion(n=40, seed=0) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=(n, SMPL22.n_joints, 3)).astype(np.float32)


def loaded_model() -> EditorModel:
    md = EditorModel()
    md.set_checkpoint(CheckpointInfo(path=None, skeleton=SMPL22, fps=30.0, card=None, window=120,
                                     has_music=True, has_text=False))
    return md


class Heard:
    """Subscribes to every event of a model and records (name, args) in order."""

    def __init__(self, md: EditorModel):
        self.log: list[tuple[str, tuple]] = []
        for name, ev in vars(md).items():
            if isinstance(ev, Event):
                ev.connect(lambda *args, name=name: self.log.append((name, args)))

    def names(self) -> list[str]:
        return [n for n, _ in self.log]


def test_every_subscriber_hears_an_event_even_when_one_of_them_fails():
    ev, heard = Event("e"), []

    def broken(x):
        raise RuntimeError("a broken view")
    ev.connect(broken)
    ev.connect(heard.append)
    with pytest.raises(RuntimeError, match="broken view"):
        ev.emit(3)
    assert heard == [3]
    ev.disconnect(broken)
    ev.emit(4)
    assert heard == [3, 4]
    with pytest.raises(ValueError, match="not subscribed"):
        ev.disconnect(broken)
    with pytest.raises(TypeError):
        ev.connect("not callable")


def test_setters_validate_then_notify_and_hand_out_read_only_arrays():
    md = loaded_model()
    heard = Heard(md)
    m = motion()
    md.restore_motion_state(MotionState(m))
    assert heard.names() == ["motion_changed", "candidates_changed", "playhead_changed"]
    assert not md.motion.flags.writeable and md.motion is not m      # a copy the caller cannot change
    m[0] = 99.0
    assert md.motion[0, 0, 0] != 99.0
    with pytest.raises(ValueError, match="joints"):
        md.restore_motion_state(MotionState(np.zeros((5, 3, 3), np.float32)))
    bad = m.copy()
    bad[3, 2, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        md.restore_motion_state(MotionState(bad))
    with pytest.raises(TypeError):
        md.set_pins([])
    md.current_frame = 500                                          # clamped to the motion
    assert md.current_frame == 39 and heard.log[-1] == ("playhead_changed", (39,))


def test_settings_change_only_through_the_model_and_are_validated():
    md = EditorModel()
    heard = Heard(md)
    s = md.settings
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.sampling = RequestSettings(steps=3)         # a value: changed only by handing a new one to the model
    assert md.settings.sampling.steps == GenerationSettings().sampling.steps and heard.log == []
    md.update_settings(steps=3, length_s=2.0)
    assert md.settings.sampling.steps == 3 and md.duration == 2.0 and heard.names() == ["settings_changed"]
    with pytest.raises(ValueError, match="sampler"):
        md.update_settings(sampler="no-such-sampler")
    with pytest.raises(TypeError):
        md.update_settings(no_such_setting=1)
    broken = md.settings
    object.__setattr__(broken, "length_s", -1.0)      # in place, past the dataclass's checks
    with pytest.raises(ValueError, match="length"):
        md.set_settings(broken)                       # the model checks again
    assert md.settings.length_s == 2.0
    with pytest.raises(TypeError):
        md.set_settings({"steps": 3})


def test_a_pin_edit_and_its_resample_undo_as_one_step():
    md, stack = loaded_model(), UndoStack(limit=10)
    first, resampled = motion(seed=1), motion(seed=2)
    stack.push(MotionCommand(md, md.motion_state(), MotionState(first), "Generate"))
    shown = md.motion
    pins = md.pins.added(Pin.from_motion("keyframe", md.motion, 10, 11))
    stack.push(PinsCommand(md, md.pins, pins, "Pin keyframe 10"))
    stack.push(MotionCommand(md, md.motion_state(), MotionState(resampled), "Resample", resample=True))
    assert stack.count() == 2 and stack.undo_text == "Pin keyframe 10 and resample"
    stack.push(MotionCommand(md, md.motion_state(), MotionState(first), "Resample", resample=True))
    assert stack.count() == 3                         # a second resample is a step of its own
    stack.undo()
    stack.undo()
    assert md.motion is shown and not md.pins          # back to the generation, bit for bit, without the pin
    stack.redo()
    assert md.pins.keyframes == [10] and np.array_equal(md.motion, resampled)


def test_the_saved_state_is_never_merged_away_and_the_limit_drops_the_oldest():
    md, stack = loaded_model(), UndoStack(limit=3)
    heard = []
    stack.changed.connect(lambda: heard.append(stack.index()))
    stack.push(MotionCommand(md, md.motion_state(), MotionState(motion(seed=1)), "Generate"))
    stack.push(PinsCommand(md, md.pins, md.pins.added(Pin.from_motion("seed", md.motion, 0, 5)), "Pin seed"))
    stack.set_clean()
    stack.push(MotionCommand(md, md.motion_state(), MotionState(motion(seed=2)), "Resample", resample=True))
    assert stack.count() == 3 and not stack.is_clean  # not merged into the saved pin edit
    stack.undo()
    assert stack.is_clean and stack.can_redo
    stack.push(MotionCommand(md, md.motion_state(), MotionState(motion(seed=3)), "Generate"))
    stack.push(MotionCommand(md, md.motion_state(), MotionState(motion(seed=4)), "Generate"))
    assert stack.count() == 3 and stack.command(0).text == "Pin seed"    # the first step fell off
    assert stack.index() == 3 and heard[-1] == 3
    stack.clear()
    assert stack.count() == 0 and stack.is_clean and not stack.can_undo
    stack.reset_clean()
    assert not stack.is_clean
    with pytest.raises(ValueError):
        UndoStack(limit=-1)


def test_an_undone_saved_state_overwritten_is_no_longer_clean():
    stack = UndoStack()
    log = []

    class Step(UndoCommand):
        def redo(self):
            log.append(("do", self.text))

        def undo(self):
            log.append(("undo", self.text))
    stack.push(Step("a"))
    stack.push(Step("b"))
    stack.set_clean()
    stack.undo()
    stack.push(Step("c"))                 # b, the saved state, is gone for good
    assert not stack.is_clean and [stack.command(i).text for i in range(stack.count())] == ["a", "c"]
    assert log == [("do", "a"), ("do", "b"), ("undo", "b"), ("do", "c")]


def test_a_new_skeleton_drops_the_motion_and_pins_and_says_so():
    md = loaded_model()
    md.restore_motion_state(MotionState(motion()))
    md.set_pins(Pins().added(Pin.from_motion("keyframe", md.motion, 3, 4)))
    heard = Heard(md)
    from core.skeleton import SMPL24
    md.set_checkpoint(CheckpointInfo(path="other", skeleton=SMPL24, fps=30.0, card="card", window=120,
                                     has_music=True, has_text=True))
    assert md.motion is None and not md.pins and md.checkpoint_path == "other" and md.model_card == "card"
    assert heard.names() == ["motion_changed", "candidates_changed", "pins_changed", "checkpoint_changed"]
    with pytest.raises(ValueError, match="frame rate"):
        md.set_checkpoint(CheckpointInfo(path=None, skeleton=SMPL24, fps=0.0, card=None, window=1,
                                         has_music=False, has_text=False))


def test_regions_frames_and_the_history_limit():
    md = loaded_model()
    md.restore_motion_state(MotionState(motion(n=60)))
    md.set_loop(1.0, 0.5)
    assert md.loop is None                            # an empty region is none
    md.set_window(0.5, 10.0)
    assert md.frames_of(md.window) == (15, 60)
    for i in range(HISTORY_LIMIT + 5):
        md.add_history(HistoryEntry(motion=None, settings={"seed": i}, note=f"v{i}", seed=i))
    assert len(md.history) == HISTORY_LIMIT and md.history[0].seed == 5 and md.history[-1].label == "v54"
    assert HistoryEntry(motion=None, settings={}).label == "variation"


def test_the_editing_model_needs_neither_qt_nor_torch():
    code = ("import sys; from core.editing.model import EditorModel; from core.editing.commands import "
            "MotionCommand; from core.editing.undo import UndoStack; import core.project; "
            "bad = [m for m in ('PySide6', 'torch') if m in sys.modules]; print(bad); assert not bad")
    subprocess.run([sys.executable, "-c", code], check=True, capture_output=True, text=True)
