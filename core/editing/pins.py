"""Pins: frames of a motion the user holds fixed while the rest is (re)generated. One type for the editor,
the undo stack and project files.

A :class:`Pin` holds ``values`` ``(end - start, len(joints), 3)``: world positions of ``joints`` over frames
``start:end``. A pin whose joints include the root (joint 0) fixes them in the world. One without the root
(a joint group such as the arms) fixes them *relative to the root*, wherever the root goes: ``root`` then
holds the root positions the values were taken with; a pin read from a project file has no ``root``, and
its values are relative to the root of the project's motion (how the file stores them).

:class:`Pins` is an immutable set (undo commands hold before/after states by reference); it builds the
engine's :class:`core.constraints.Constraint` and says which frames an edit changed. Nothing here
imports torch or Qt.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

PIN_KINDS = ("keyframe", "seed", "joints")
JOINT_GROUPS = ("legs", "arms", "torso", "root")


def _frozen(a) -> np.ndarray | object:
    """A read-only float32 copy of numeric ``a``; anything else is kept as given, for the project file's
    validation to refuse with its own message."""
    try:
        v = np.array(a, dtype=np.float32, copy=True)
    except (TypeError, ValueError):
        return a
    if np.asarray(a).dtype.kind not in "biuf":
        return a
    v.setflags(write=False)
    return v


@dataclass(frozen=True, eq=False)
class Pin:
    """Frames ``start <= f < end`` of ``joints`` held at ``values`` ``(end - start, len(joints), 3)``.

    ``kind``: "keyframe" (one whole pose), "seed" (a range of whole poses; the rest is forecast) or "joints"
    (a joint group over a range). ``group`` names the joint group for the interface.
    """

    kind: str
    start: int
    end: int
    joints: tuple[int, ...]
    values: np.ndarray
    group: str = ""
    root: np.ndarray | None = field(default=None, repr=False)

    def __post_init__(self):
        try:
            object.__setattr__(self, "joints", tuple(int(j) for j in self.joints))
        except (TypeError, ValueError):
            pass                      # left as given: the project file's checks name the problem
        object.__setattr__(self, "values", _frozen(self.values))
        if self.root is not None:
            object.__setattr__(self, "root", _frozen(self.root))

    @classmethod
    def from_motion(cls, kind: str, motion: np.ndarray, start: int, end: int, joints=None,
                    group: str = "") -> Pin:
        """A pin holding ``motion``'s frames ``start:end`` (of ``joints``; every joint when None)."""
        m = np.asarray(motion)
        j = tuple(range(m.shape[1])) if joints is None else tuple(int(q) for q in joints)
        pin = cls(kind, int(start), int(end), j, m[start:end][:, list(j)], group,
                  None if 0 in j else m[start:end, 0])
        pin.validate(m.shape[0], m.shape[1])
        return pin

    @property
    def relative(self) -> bool:
        """Held relative to the root (the root is not among the joints)."""
        return 0 not in self.joints

    @property
    def n_frames(self) -> int:
        return self.end - self.start

    def covers(self, frame: int) -> bool:
        return self.start <= frame < self.end

    def validate(self, n_frames: int, n_joints: int) -> None:
        """``ValueError`` naming what does not fit a motion of ``n_frames`` x ``n_joints``."""
        if self.kind not in PIN_KINDS:
            raise ValueError(f"unknown pin kind {self.kind!r}; choose one of {', '.join(PIN_KINDS)}")
        if not 0 <= self.start < self.end <= n_frames:
            raise ValueError(f"a {self.kind} pin covers frames {self.start}-{self.end}, outside the motion's "
                             f"{n_frames} frames")
        if not self.joints or any(not 0 <= j < n_joints for j in self.joints):
            raise ValueError(f"a pin names joints {list(self.joints)}; the skeleton has joints 0-{n_joints - 1}")
        want = (self.end - self.start, len(self.joints), 3)
        if not isinstance(self.values, np.ndarray) or self.values.shape != want:
            raise ValueError(f"pin values must be {want}, got {getattr(self.values, 'shape', None)}")
        if not np.isfinite(self.values).all():
            raise ValueError("pin values contain NaN or infinite numbers")

    def pose(self, n_joints: int) -> np.ndarray | None:
        """The first pinned frame as a whole pose ``(J, 3)``, or None when the pin holds only some joints."""
        if len(self.joints) != n_joints or self.joints != tuple(range(n_joints)):
            return None
        return self.values[0]

    def rebased(self, motion: np.ndarray) -> Pin:
        """The same pin with relative values re-expressed on ``motion``'s root (how project files keep them)."""
        if not self.relative or self.root is None:
            return self
        base = np.asarray(motion, np.float64)[self.start:self.end, 0]
        values = np.asarray(self.values, np.float64) - np.asarray(self.root, np.float64)[:, None] + base[:, None]
        return Pin(self.kind, self.start, self.end, self.joints, values, self.group, None)


@dataclass(frozen=True)
class Pins:
    """An immutable set of pins; later pins win where they overlap."""

    items: tuple[Pin, ...] = ()

    def __bool__(self) -> bool:
        return bool(self.items)

    def __len__(self) -> int:
        return len(self.items)

    def __iter__(self):
        return iter(self.items)

    @property
    def keyframes(self) -> list[int]:
        return sorted({p.start for p in self.items if p.kind == "keyframe"})

    @property
    def seed_range(self) -> tuple[int, int] | None:
        seeds = [p for p in self.items if p.kind == "seed"]
        return (seeds[-1].start, seeds[-1].end) if seeds else None

    @property
    def joint_pins(self) -> list[Pin]:
        return [p for p in self.items if p.kind == "joints"]

    def keyframe_poses(self, n_joints: int) -> list[np.ndarray]:
        poses = (p.pose(n_joints) for p in sorted(self.items, key=lambda p: p.start) if p.kind == "keyframe")
        return [q for q in poses if q is not None]

    def added(self, pin: Pin) -> Pins:
        keep = self.items
        if pin.kind == "keyframe":
            keep = tuple(p for p in keep if not (p.kind == "keyframe" and p.start == pin.start))
        elif pin.kind == "seed":
            keep = tuple(p for p in keep if p.kind != "seed")
        return Pins(keep + (pin,))

    def without_frame(self, frame: int) -> Pins:
        return Pins(tuple(p for p in self.items if not p.covers(frame)))

    def fits(self, n_frames: int, n_joints: int) -> bool:
        try:
            for p in self.items:
                p.validate(n_frames, n_joints)
        except ValueError:
            return False
        return True

    def for_motion(self, motion: np.ndarray) -> Pins:
        """Every relative pin re-expressed on ``motion``'s root (for saving beside that motion)."""
        return Pins(tuple(p.rebased(motion) for p in self.items))

    def constraint(self, n_frames: int, n_joints: int, motion: np.ndarray | None = None):
        """The engine's frame-by-joint :class:`Constraint`, or None without pins.

        ``motion`` gives the root for relative pins that carry none (read from a project file)."""
        if not self.items:
            return None
        for p in self.items:
            p.validate(n_frames, n_joints)
        from core.constraints import Constraint

        world = np.zeros((n_frames, n_joints, 3))
        wmask = np.zeros((n_frames, n_joints), dtype=bool)
        rel = np.zeros((n_frames, n_joints, 3))
        rmask = np.zeros((n_frames, n_joints), dtype=bool)
        ref_root = np.zeros((n_frames, 3))
        for p in self.items:
            a, b, idx = p.start, p.end, list(p.joints)
            v = np.asarray(p.values, np.float64)
            if not p.relative:
                world[a:b, idx] = v
                wmask[a:b, idx], rmask[a:b, idx] = True, False
                continue
            if p.root is not None:
                base = np.asarray(p.root, np.float64)
            elif motion is not None:
                base = np.asarray(motion, np.float64)[a:b, 0]
            else:
                raise ValueError("a joint pin read from a project needs the motion it was saved with")
            rel[a:b, idx] = v - base[:, None]
            rmask[a:b, idx], wmask[a:b, idx] = True, False
            ref_root[a:b] = base
        # relative pins ride on the pinned root where there is one, else on the root they were taken with
        root = np.where(wmask[:, :1], world[:, 0], ref_root)
        values = world
        values[:, 0] = root
        values[rmask] = (rel + root[:, None])[rmask]
        return Constraint(wmask | rmask, values)


def changed_frames(before: Pins, after: Pins, n_frames: int) -> np.ndarray:
    """``(n_frames,)`` bool: the frames whose pins an edit from ``before`` to ``after`` added or removed."""
    out = np.zeros(n_frames, dtype=bool)
    old, new = {id(p) for p in before.items}, {id(p) for p in after.items}
    for p in before.items:
        if id(p) not in new:
            out[max(0, p.start):min(n_frames, p.end)] = True
    for p in after.items:
        if id(p) not in old:
            out[max(0, p.start):min(n_frames, p.end)] = True
    return out
