"""The character who dances: one length per bone and a floor to stand on, kept by every window of a dance.

Why: with joint positions as the representation nothing in the network fixes a bone's length or the body's
height. The growth of long dances had its own cause, fixed where it arose (the seam of a chained window is
imposed by masked reverse diffusion and not read by the pin channel: ``SampleRequest.seam``; measured in
``bench/reports/stability.md``); the character is the guarantee on top of it: every window's result is put on
one skeleton and one floor before it is shown, exported or fed back as the next window's seed, so no window can
change the body's size or lift it off the floor, and the three are one motion.

:meth:`Character.put_on` does two things to a window's world positions:

1. **Bones**: the motion is rebuilt along the tree with the character's lengths, each bone keeping the direction
   the model gave it (what ``rigid`` does inside the sampler, here on the result). The lengths come from the
   request's whole-pose pins where it has some (a user's keys: their own skeleton; else the seam's: the dance's
   as its first window made it), else from the motion itself (a first window: the dancer the model drew). One
   body for every dance, the training dances' median, was tried and dropped: the style classifier of the dance
   checks then took 1-2 of 6 rumba and waltz prompts for another style (the rumba dancers of the training data
   are larger than the waltz dancer, and the model draws them so).
   Each leg is then solved again by two-bone IK to put the toe where the model put it, so a planted foot stays
   planted (rebuilt from the pelvis down, every frame's length error would move the foot: measured, foot skating
   rose from 0.13 to 0.22 of low-foot transitions on the test dances; the same for the arms' wrists made the
   in-betweens worse, 0.79x linear against 0.76x, and is not done).
2. **Floor**: the floor under each frame is the lowest foot point within :data:`FLOOR_WINDOW_S` around it,
   smoothed over :data:`FLOOR_SMOOTH_S` (ballroom dancers put a foot down at least every beat or two): exactly
   how the training dances' floor was made (:func:`floor_curve`, used by ``core.data.dance_melody``). A window
   that continues another (its ``seam``) or joins a user's keys is moved up or down so that its floor lies where
   theirs lies, the correction fading to nothing on pinned frames: no window lifts or sinks the dancer. A first
   window stands where the model put it.

Pinned entries stay exact. Everything is numpy on world positions ``(..., N, J, 3)``, Y up.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FLOOR_WINDOW_S = 3.0      # the lowest foot within this span around a frame is on the floor
FLOOR_SMOOTH_S = 1.0      # the floor curve is smoothed over this much, so a step's rise and fall stays
FLOOR_ROUNDS = 8          # at most this many corrections (see put_on)
FLOOR_TOLERANCE_M = 0.002
PIN_FADE_S = 0.5          # the floor correction fades in over this much time beside a pinned frame
FOOT_NAMES = ("left_ankle", "right_ankle", "left_foot", "right_foot")


class CharacterError(ValueError):
    """A character that cannot be made or applied (wrong skeleton, lengths or motion shape)."""


def bone_lengths(positions: np.ndarray, parents) -> np.ndarray:
    """``(..., J, 3)`` -> ``(..., J)``: the length of the bone ending at each joint (0 for the root)."""
    p = np.asarray(positions, np.float64)
    par = np.array([max(int(v), 0) for v in parents])
    return np.linalg.norm(p - p[..., par, :], axis=-1)


def rebuild(positions: np.ndarray, parents, lengths: np.ndarray) -> np.ndarray:
    """Positions ``(..., J, 3)`` rebuilt parent before child with ``lengths (J,)``: each bone keeps its direction
    (a bone of zero length keeps its zero offset)."""
    p = np.asarray(positions, np.float64)
    out = p.copy()
    for j in range(1, p.shape[-2]):
        k = int(parents[j])
        d = p[..., j, :] - p[..., k, :]
        n = np.linalg.norm(d, axis=-1, keepdims=True)
        unit = np.where(n > 1e-9, d / np.maximum(n, 1e-9), 0.0)
        out[..., j, :] = out[..., k, :] + unit * float(lengths[j])
    return out


def floor_curve(positions: np.ndarray, fps: float, feet, window_s: float = FLOOR_WINDOW_S,
                smooth_s: float = FLOOR_SMOOTH_S) -> np.ndarray:
    """``(N, J, 3)`` -> ``(N,)``: the floor's height under each frame (see the module docstring)."""
    from scipy.ndimage import gaussian_filter1d, minimum_filter1d
    low = np.asarray(positions, np.float64)[:, list(feet), 1].min(axis=1)
    size = max(1, int(round(window_s * fps)) | 1)
    floor = minimum_filter1d(low, size=size, mode="nearest")
    return gaussian_filter1d(floor, sigma=max(smooth_s * fps, 1e-3), mode="nearest")


def _pin_fade(pinned_frames: np.ndarray, fps: float) -> np.ndarray:
    """``(N,)`` weight: 0 on pinned frames, rising linearly to 1 over :data:`PIN_FADE_S` away from them."""
    n = pinned_frames.shape[0]
    if not pinned_frames.any():
        return np.ones(n)
    idx = np.flatnonzero(pinned_frames)
    frames = np.arange(n)
    pos = np.searchsorted(idx, frames)
    before = np.abs(frames - idx[np.clip(pos - 1, 0, idx.size - 1)])
    after = np.abs(idx[np.clip(pos, 0, idx.size - 1)] - frames)
    dist = np.minimum(before, after)
    return np.clip(dist / max(PIN_FADE_S * fps, 1.0), 0.0, 1.0)


@dataclass(frozen=True)
class Character:
    """A skeleton's tree with (optionally) its bone lengths, and which joints stand on the floor."""

    parents: tuple[int, ...]
    feet: tuple[int, ...]
    fps: float = 30.0
    lengths: tuple[float, ...] | None = None     # (J,) metres, 0 for the root; None: from the pins or the motion
    legs: tuple[tuple[int, int, int, int], ...] = ()     # (hip, knee, ankle, toe): feet kept where they stand

    def __post_init__(self):
        j = len(self.parents)
        if j < 2 or self.parents[0] != -1 or any(not 0 <= int(p) < i for i, p in enumerate(self.parents) if i):
            raise CharacterError("a character's parents must start with the root (-1), parents before children")
        if not self.feet or any(not 0 <= f < j for f in self.feet):
            raise CharacterError(f"a character needs foot joints among its {j} joints, got {self.feet!r}")
        if self.lengths is not None:
            lengths = np.asarray(self.lengths, np.float64)
            if lengths.shape != (j,) or not np.isfinite(lengths).all() or (lengths[1:] < 0).any():
                raise CharacterError(f"a character's bone lengths must be {j} finite values >= 0, "
                                     f"got shape {lengths.shape}")
        if not self.fps > 0:
            raise CharacterError(f"a character's fps must be > 0, got {self.fps!r}")

    @classmethod
    def for_skeleton(cls, skeleton, fps: float = 30.0, lengths=None) -> Character:
        """The character of ``skeleton`` (its ankles and toes on the floor), with ``lengths`` if given."""
        from core.foot_cleanup import FootCleanupError, leg_chains
        feet = tuple(skeleton.index(n) for n in FOOT_NAMES if n in skeleton.joint_names)
        try:
            legs = leg_chains(skeleton)
        except FootCleanupError:
            legs = ()                 # a skeleton without SMPL legs: its feet follow the rebuilt bones
        return cls(tuple(int(p) for p in skeleton.parents), feet, float(fps),
                   None if lengths is None else tuple(float(v) for v in lengths), legs)

    # --- putting a motion on the character ---------------------------------------------------------
    def lengths_for(self, positions: np.ndarray, whole: np.ndarray | None, seam: int = 0) -> np.ndarray:
        """The lengths ``positions (N, J, 3)`` is put on: the median over its whole-pose pinned frames (``whole
        (N,)``: a user's keys first, their own skeleton; else the seam's, the dance's character as its earlier
        windows have it), else the character's own, else the motion's own median (a first window: the dancer the
        model drew)."""
        if whole is not None:
            keys = whole.copy()
            keys[:seam] = False
            for frames in (keys, whole):
                if frames.any():
                    return np.median(bone_lengths(positions[frames], self.parents), axis=0)
        if self.lengths is not None:
            return np.asarray(self.lengths, np.float64)
        return np.median(bone_lengths(positions, self.parents), axis=0)

    def put_on(self, positions, pinned: np.ndarray | None = None, seam: int = 0) -> np.ndarray:
        """``(N, J, 3)`` or ``(B, N, J, 3)`` world positions on the character; ``pinned (N, J)`` entries (whose
        values ``positions`` holds) stay exact. The first ``seam`` frames continue an earlier window: pinned, but
        not a user's keys, so the character's own lengths and floor hold there (taken from them, a window made
        from interpolated frames would pass its rounding on to the next). Returns float64."""
        p = np.asarray(positions, np.float64)
        if p.ndim == 4:
            return np.stack([self.put_on(q, pinned, seam) for q in p])
        if p.ndim != 3 or p.shape[1:] != (len(self.parents), 3):
            raise CharacterError(f"positions must be (frames, {len(self.parents)}, 3), got {p.shape}")
        if not np.isfinite(p).all():
            raise CharacterError("positions contain NaN or infinite values")
        mask = None if pinned is None or not np.asarray(pinned).any() else np.asarray(pinned, bool)
        if mask is not None and mask.shape != p.shape[:2]:
            raise CharacterError(f"the pin mask is {mask.shape}, the motion {p.shape[:2]}")
        whole = None if mask is None else mask.all(axis=1)
        lengths = self.lengths_for(p, whole, seam)
        out = self._feet_kept(p, rebuild(p, self.parents, lengths), lengths)
        held = None                     # the frames whose floor the window keeps: a user's keys', else the seam's
        if whole is not None:
            keys = whole.copy()
            keys[:seam] = False
            held = keys if keys.any() else (whole if whole.any() else None)
        if held is not None:
            fade = _pin_fade(mask.any(axis=1), self.fps)
            target = float(np.median(floor_curve(out, self.fps, self.feet)[held]))
            for _ in range(FLOOR_ROUNDS):
                # the running minimum lags behind a rising or sinking floor, so one subtraction leaves part of
                # the drift: a few rounds reach the fixed point where the floor under every free frame is the target
                shift = (target - floor_curve(out, self.fps, self.feet)) * fade
                out[..., 1] += shift[:, None]
                if np.abs(shift).max() < FLOOR_TOLERANCE_M:
                    break
        if mask is not None:
            out[mask] = p[mask]
        return out

    def _feet_kept(self, raw: np.ndarray, rebuilt: np.ndarray, lengths: np.ndarray) -> np.ndarray:
        """Each leg of ``rebuilt`` solved again (two-bone IK on the character's thigh and shin) so that its toe
        lands where the model put it, the foot along the model's: rebuilt from the pelvis down, a leg would carry
        every frame's length error into the foot and make a planted foot slide."""
        from core.foot_cleanup import two_bone_ik
        out = rebuilt
        for hip, knee, ankle, toe in self.legs:
            d = raw[:, toe] - raw[:, ankle]
            unit = np.where((n := np.linalg.norm(d, axis=-1, keepdims=True)) > 1e-9, d / np.maximum(n, 1e-9), 0.0)
            # the ankle that puts the toe, along the model's foot at the character's foot length, where the toe was
            k, a = two_bone_ik(out[:, hip], out[:, knee], out[:, ankle], raw[:, toe] - unit * lengths[toe],
                               (lengths[knee], lengths[ankle]))
            out[:, knee], out[:, ankle], out[:, toe] = k, a, a + unit * lengths[toe]
        return out
