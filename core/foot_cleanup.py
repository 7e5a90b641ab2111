"""Feet that stay planted: a contact-aware cleanup of generated motion on the rig.

A diffusion model's feet drift a few centimetres while they should stand (the bundled model's toes skated on
0.42-0.47 of the low-foot transitions, the real dances' on 0.20). The cleanup finds the contacts and holds the
foot there, the way animators fix it:

1. **Contacts** per foot from the toe's height above the floor and its horizontal speed (both below a
   threshold, speed averaged over 5 frames); gaps and contacts shorter than a few frames are closed or dropped.
2. **Anchor**: during a contact the toe is held at the contact's mean horizontal position and median height. A
   low, slow foot that travels more than :data:`MAX_TRAVEL_M` is a glide (ballroom's heel leads; the real
   dances' toes "skate" on 0.20 of their low transitions) and is left as it is.
3. **Blend**: the hold is faded in and out over :data:`BLEND_FRAMES` frames on each side of the contact.
4. **Two-bone IK**: the ankle follows the toe's correction (the foot moves as one piece) and the knee is solved
   from hip, thigh and shin length (each frame's own lengths, so bone lengths do not change) in the plane the
   knee already bends in. A target the leg cannot reach is pulled back onto its reach.

Pins stay exact: on frames where a leg has a pinned joint the hold of that leg fades to zero, and pinned entries
are copied back at the end. Everything is numpy on world positions ``(N, J, 3)``, Y up.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import binary_closing, binary_opening, uniform_filter1d

from core.skeleton import Skeleton

CONTACT_HEIGHT_M = 0.05       # toe within this height of the floor (the skating metric's threshold)
CONTACT_SPEED_MPS = 0.7       # and slower than this (5-frame mean): a foot gliding faster is stepping
BLEND_FRAMES = 4
MIN_CONTACT_FRAMES = 3
MAX_TRAVEL_M = 0.15           # a "contact" whose toe travels farther is a glide (ballroom's heel leads): kept
LEGS = (("left_hip", "left_knee", "left_ankle", "left_foot"),
        ("right_hip", "right_knee", "right_ankle", "right_foot"))


class FootCleanupError(ValueError):
    """A skeleton or motion the foot cleanup cannot work on."""


@dataclass(frozen=True)
class FootPlanting:
    """A request's foot cleanup: each leg's ``(hip, knee, ankle, toe)`` joint indices and the motion's fps
    (:attr:`core.diffusion.sampler.SampleRequest.plant_feet`; :func:`for_skeleton` makes one)."""

    legs: tuple[tuple[int, int, int, int], ...]
    fps: float = 30.0

    @classmethod
    def for_skeleton(cls, skeleton: Skeleton, fps: float = 30.0) -> FootPlanting:
        return cls(leg_chains(skeleton), float(fps))

    def __call__(self, positions, pinned: np.ndarray | None = None) -> np.ndarray:
        return plant_feet(positions, self.legs, self.fps, pinned)


def leg_chains(skeleton: Skeleton) -> tuple[tuple[int, int, int, int], ...]:
    """``(hip, knee, ankle, toe)`` joint indices of each leg of ``skeleton`` (SMPL names)."""
    try:
        return tuple(tuple(skeleton.index(n) for n in leg) for leg in LEGS)
    except KeyError as e:
        raise FootCleanupError(f"the foot cleanup needs the joint {e.args[0]} (SMPL names)") from None


def contacts(toe: np.ndarray, fps: float, floor: float = 0.0, height: float = CONTACT_HEIGHT_M,
             speed: float = CONTACT_SPEED_MPS) -> np.ndarray:
    """``(N,)`` bool: frames where the toe ``(N, 3)`` stands on the floor (low and slow; gaps of up to two
    frames closed, contacts shorter than :data:`MIN_CONTACT_FRAMES` dropped)."""
    n = toe.shape[0]
    if n < 2:
        return np.zeros(n, dtype=bool)
    v = np.linalg.norm(np.diff(toe[:, [0, 2]], axis=0), axis=-1) * fps
    v = np.concatenate([v[:1], 0.5 * (v[1:] + v[:-1]), v[-1:]])         # per frame: the two transitions around it
    slow = uniform_filter1d(v, size=5, mode="nearest") < speed
    c = (toe[:, 1] - floor < height) & slow
    c = binary_closing(np.pad(c, 2), structure=np.ones(3))[2:-2]
    return binary_opening(np.pad(c, MIN_CONTACT_FRAMES), structure=np.ones(MIN_CONTACT_FRAMES))[
        MIN_CONTACT_FRAMES:-MIN_CONTACT_FRAMES]


def _travel(toe: np.ndarray) -> float:
    """The largest horizontal distance between two frames of a toe track ``(n, 3)`` (its bounding box's diagonal)."""
    xz = toe[:, [0, 2]]
    return float(np.linalg.norm(xz.max(axis=0) - xz.min(axis=0)))


def _segments(mask: np.ndarray) -> list[tuple[int, int]]:
    """``[start, end)`` runs of True."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=True))


def _corrections(toe: np.ndarray, segments, n: int, blend: int) -> np.ndarray:
    """``(n, 3)``: the toe's correction towards the nearest contact's anchor (its mean horizontal position and
    median height), in full during the contact and faded out linearly over ``blend`` frames on each side.
    (Joining two contacts' corrections across the swing between them was measured too: it moves the same
    distance into the swing, which then skates faster; fading left fewer skating transitions.)"""
    t = np.arange(n)
    anchors = np.array([[toe[s:e, 0].mean(), np.median(toe[s:e, 1]), toe[s:e, 2].mean()] for s, e in segments])
    w = np.stack([np.clip(1.0 - np.maximum(np.maximum(s - t, t - (e - 1)), 0) / (blend + 1), 0.0, 1.0)
                  for s, e in segments])
    return w.max(axis=0)[:, None] * (anchors[w.argmax(axis=0)] - toe)


def _pin_guard(pinned_leg: np.ndarray, blend: int) -> np.ndarray:
    """1 far from the leg's pinned frames, 0 on them, linear in between (the hold never moves a pin)."""
    n = pinned_leg.shape[0]
    if not pinned_leg.any():
        return np.ones(n)
    frames = np.nonzero(pinned_leg)[0]
    dist = np.abs(np.arange(n)[:, None] - frames[None]).min(axis=1)
    return np.clip(dist / (blend + 1), 0.0, 1.0)


def two_bone_ik(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, target: np.ndarray,
                lengths: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Knee and ankle ``(N, 3)`` that put the ankle at ``target`` (pulled onto the leg's reach if need be),
    keeping each frame's thigh and shin length (or the given ``lengths``) and the plane the knee bends in."""
    if lengths is None:
        l1 = np.linalg.norm(knee - hip, axis=-1)
        l2 = np.linalg.norm(ankle - knee, axis=-1)
    else:
        l1, l2 = (np.full(hip.shape[:-1], float(v)) for v in lengths)
    d_vec = target - hip
    d = np.linalg.norm(d_vec, axis=-1)
    reach_lo, reach_hi = np.abs(l1 - l2) + 1e-4, l1 + l2 - 1e-4
    d_new = np.clip(d, reach_lo, reach_hi)
    axis = d_vec / np.maximum(d, 1e-9)[:, None]
    target = hip + axis * d_new[:, None]
    # the bend direction: the current knee's offset from the hip-target line (the leg's own pole)
    pole = knee - hip
    pole = pole - (pole * axis).sum(-1, keepdims=True) * axis
    pn = np.linalg.norm(pole, axis=-1)
    fallback = np.cross(axis, np.array([1.0, 0.0, 0.0]))
    pole = np.where(pn[:, None] > 1e-6, pole / np.maximum(pn, 1e-9)[:, None],
                    fallback / np.maximum(np.linalg.norm(fallback, axis=-1, keepdims=True), 1e-9))
    cos_a = np.clip((l1 ** 2 + d_new ** 2 - l2 ** 2) / (2 * l1 * d_new), -1.0, 1.0)
    along = l1 * cos_a
    across = l1 * np.sqrt(np.maximum(1.0 - cos_a ** 2, 0.0))
    new_knee = hip + axis * along[:, None] + pole * across[:, None]
    return new_knee, target


def plant_feet(positions, skeleton, fps: float = 30.0, pinned: np.ndarray | None = None,
               floor: float = 0.0, height: float = CONTACT_HEIGHT_M, speed: float = CONTACT_SPEED_MPS,
               blend: int = BLEND_FRAMES, max_travel: float = MAX_TRAVEL_M) -> np.ndarray:
    """The motion ``(N, J, 3)`` (or ``(B, N, J, 3)``) with each foot held during its contacts (module
    docstring); ``skeleton`` a :class:`Skeleton` or its :func:`leg_chains`; ``pinned`` ``(N, J)`` bool marks
    entries that must not move (copied back exactly)."""
    legs = leg_chains(skeleton) if isinstance(skeleton, Skeleton) else tuple(tuple(int(j) for j in leg)
                                                                             for leg in skeleton)
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim == 4:
        return np.stack([plant_feet(q, legs, fps, pinned, floor, height, speed, blend, max_travel) for q in p])
    if p.ndim != 3 or p.shape[2] != 3 or max(max(leg) for leg in legs) >= p.shape[1]:
        raise FootCleanupError(f"the foot cleanup needs positions (frames, joints, 3) holding the legs' joints "
                               f"{legs}, got {p.shape}")
    if not np.isfinite(p).all():
        raise FootCleanupError("the motion holds NaN or infinite positions")
    n = p.shape[0]
    if pinned is not None:
        pinned = np.asarray(pinned, dtype=bool)
        if pinned.shape != p.shape[:2]:
            raise FootCleanupError(f"the pin mask covers {pinned.shape}, the motion {p.shape[:2]}")
    out = p.copy()
    for hip, knee, ankle, toe in legs:
        c = contacts(p[:, toe], fps, floor, height, speed)
        segs = [(s, e) for s, e in _segments(c) if _travel(p[s:e, toe]) <= max_travel]
        if not segs:
            continue
        delta = _corrections(p[:, toe], segs, n, blend)
        if pinned is not None:
            delta = delta * _pin_guard(pinned[:, [hip, knee, ankle, toe]].any(axis=1), blend)[:, None]
        w = np.abs(delta).sum(axis=1)
        if not w.any():
            continue
        new_knee, new_ankle = two_bone_ik(p[:, hip], p[:, knee], p[:, ankle], p[:, ankle] + delta)
        moved = w > 0
        out[moved, knee] = new_knee[moved]
        out[moved, toe] = new_ankle[moved] + (p[moved, toe] - p[moved, ankle])
        out[moved, ankle] = new_ankle[moved]
    if pinned is not None:
        out[pinned] = p[pinned]
    return out
