"""Is this a person? One judgement of a motion against its skeleton, for every check that reports a ratio.

A growing skeleton satisfies a tempo ratio, a speed ratio or a latency as well as a dancer does: measured, a
3-minute dance that ended at five times its size passed every check the project had. So each benchmark and test
that reports a ratio on generated motion reports it beside :func:`judge`, and a ratio on a motion that is not a
person's fails.

What is judged, each against what a person can do (the limits are checked on every real motion source in
``../shared/data`` and on the same motions manipulated, ``tests/metrics/test_plausibility.py``):

- **bones**: each bone's length, second by second (median), within :data:`BONE_TOLERANCE` (or :data:`BONE_SLACK_M`)
  of its rest length (given, e.g. the character's; else the motion's own first second): bones do not grow, shrink
  or stretch;
- **height**: the pelvis, second by second, between :data:`PELVIS_MIN_M` and :data:`PELVIS_MAX_M` times the leg's
  length above the floor (lying down to a jump);
- **floor**: the lowest foot point no deeper than :data:`SINK_M` below the floor (y = 0) on more than
  :data:`SINK_SHARE` of frames, and on the floor at least once in every :data:`FLOOR_WINDOW_S` (nobody floats);
- **reach**: no joint farther from the root than its chain of rest bones allows (:data:`REACH_SLACK`,
  :data:`REACH_SLACK_M`);
- **speed**: the root's horizontal speed (99th percentile) at most :data:`ROOT_SPEED_MPS`, the fastest joint's
  (99th percentile of frames) at most :data:`JOINT_SPEED_MPS`.

Everything is numpy on world positions ``(N, J, 3)``, metres, Y up, the floor at y = 0.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

BONE_TOLERANCE = 0.10     # a bone's per-second median within 10 % of its rest length (capture noise: < 3 %) ...
BONE_SLACK_M = 0.02       # ... or within 2 cm of it: a 5 cm spine segment predicted 1.5 cm long is an artefact
PELVIS_MIN_M = 0.05       # x leg length: lying face down, the pelvis joint is still 9 cm above the floor
PELVIS_MAX_M = 1.6        # x leg length: a jump's highest pelvis (legs straight below it, feet 0.5 leg up)
SINK_M = 0.10             # the lowest foot this far below the floor ...
SINK_SHARE = 0.02         # ... on more than this share of frames: the dancer stands in the floor
FLOOR_WINDOW_S = 3.0      # some foot on the floor (within FLOAT_M) at least once in every span this long
FLOAT_M = 0.25
REACH_SLACK = 1.05        # a joint at most this times its chain of rest bones from the root, plus REACH_SLACK_M
REACH_SLACK_M = 0.03
ROOT_SPEED_MPS = 5.0      # 99th percentile of the root's horizontal speed (a dancer travels below 2 m/s)
JOINT_SPEED_MPS = 16.0    # 99th percentile over frames of the fastest joint (real dances up to 11, a backflip 14)
FEET = ("left_ankle", "right_ankle", "left_foot", "right_foot")
LEGS = (("left_hip", "left_knee", "left_ankle"), ("right_hip", "right_knee", "right_ankle"))


class PlausibilityError(ValueError):
    """A motion or skeleton that cannot be judged (shape, non-finite values, missing joints)."""


@dataclass(frozen=True)
class Plausibility:
    """The judgement of one motion: :attr:`plausible` and, where it is not, :attr:`problems` in words."""

    plausible: bool
    problems: tuple[str, ...]
    bone_change: float            # the largest relative change of a bone's per-second median from its rest length
    mean_bone_m: tuple[float, float]      # the mean bone length over the first and the last second
    pelvis_m: tuple[float, float]         # the lowest and highest per-second median pelvis height
    sink_share: float             # share of frames whose lowest foot is more than SINK_M below the floor
    float_m: float                # the highest lowest-foot over any FLOOR_WINDOW_S span
    reach_ratio: float            # the largest joint distance from the root over its chain of rest bones
    root_speed_mps: float         # 99th percentile
    joint_speed_mps: float        # 99th percentile of the fastest joint per frame

    def line(self) -> str:
        """One line for a table or a log: "plausible" or what is wrong, with the key figures."""
        head = "plausible" if self.plausible else "NOT a person's motion: " + "; ".join(self.problems)
        return (f"{head} (bones {100 * self.bone_change:.1f} % from rest, pelvis {self.pelvis_m[0]:.2f}-"
                f"{self.pelvis_m[1]:.2f} m, lowest foot up to {self.float_m:.2f} m, reach {self.reach_ratio:.2f}x, "
                f"root {self.root_speed_mps:.1f} m/s, fastest joint {self.joint_speed_mps:.1f} m/s)")

    def as_dict(self) -> dict:
        d = asdict(self)
        d["problems"] = list(self.problems)
        return d


def _index(skeleton, names) -> list[int]:
    try:
        return [skeleton.index(n) for n in names]
    except KeyError as e:
        raise PlausibilityError(f"plausibility needs the joint {e.args[0]}") from None


def _per_second(x: np.ndarray, fps: float) -> np.ndarray:
    """``(N, ...)`` -> ``(S, ...)``: the median of each whole second (a shorter motion: one median)."""
    n = max(1, int(round(fps)))
    s = max(1, x.shape[0] // n)
    return np.stack([np.median(x[i * n:(i + 1) * n] if i < s - 1 else x[i * n:], axis=0) for i in range(s)])


def judge(positions, skeleton, fps: float = 30.0, rest_lengths=None) -> Plausibility:
    """The judgement of ``positions (N, J, 3)`` on ``skeleton``; ``rest_lengths (J,)`` (0 for the root) are the
    bones it should have (default: its own first second's medians)."""
    p = np.asarray(positions, np.float64)
    if p.ndim != 3 or p.shape[1:] != (skeleton.n_joints, 3) or p.shape[0] < 2:
        raise PlausibilityError(f"positions must be (frames >= 2, {skeleton.n_joints}, 3), got {p.shape}")
    if not np.isfinite(p).all():
        return Plausibility(False, ("the motion has NaN or infinite values",), np.inf, (np.nan, np.nan),
                            (np.nan, np.nan), 1.0, np.inf, np.inf, np.inf, np.inf)
    if not fps > 0:
        raise PlausibilityError(f"fps must be > 0, got {fps!r}")
    parents = np.array([max(int(v), 0) for v in skeleton.parents])
    lengths = np.linalg.norm(p - p[:, parents], axis=-1)[:, 1:]             # (N, J-1)
    per_s = _per_second(lengths, fps)
    rest = per_s[0] if rest_lengths is None else np.asarray(rest_lengths, np.float64)[1:]
    if rest.shape != (skeleton.n_joints - 1,):
        raise PlausibilityError(f"rest_lengths must have {skeleton.n_joints} values, got {np.shape(rest_lengths)}")
    usable = rest > 1e-3                                                     # a zero bone has no relative change
    rel = np.abs(per_s[:, usable] / rest[usable] - 1.0)
    off = np.abs(per_s[:, usable] - rest[usable]) > BONE_SLACK_M               # beyond the slack: it counts
    change = float(rel.max()) if usable.any() else 0.0
    counted = float(rel[off].max()) if off.any() else 0.0

    feet = _index(skeleton, FEET)
    low = p[:, feet, 1].min(axis=1)
    leg = float(np.mean([rest[k - 1] + rest[a - 1] for _, k, a in (_index(skeleton, g) for g in LEGS)]))
    pelvis = _per_second(p[:, 0, 1], fps)
    win = max(1, int(round(FLOOR_WINDOW_S * fps)))
    from scipy.ndimage import minimum_filter1d
    floating = float(minimum_filter1d(low, size=min(win, low.shape[0]), mode="nearest").max())
    sink = float(np.mean(low < -SINK_M))

    chain = np.zeros(skeleton.n_joints)
    full_rest = np.concatenate([[0.0], rest])
    for j in range(1, skeleton.n_joints):
        chain[j] = chain[parents[j]] + full_rest[j]
    dist = np.linalg.norm(p - p[:, :1], axis=-1)[:, 1:]
    reach = float(((dist - REACH_SLACK_M) / np.maximum(chain[1:], 1e-3)).max())

    v = np.linalg.norm(np.diff(p, axis=0), axis=-1) * fps
    root_v = float(np.percentile(np.linalg.norm(np.diff(p[:, 0, [0, 2]], axis=0), axis=-1) * fps, 99))
    joint_v = float(np.percentile(v.max(axis=1), 99))

    problems = []
    if counted > BONE_TOLERANCE:
        problems.append(f"a bone is {100 * counted:.0f} % off its rest length (limit {100 * BONE_TOLERANCE:.0f} % "
                        f"or {100 * BONE_SLACK_M:.0f} cm)")
    lo, hi = float(pelvis.min()), float(pelvis.max())
    if lo < PELVIS_MIN_M * leg:
        problems.append(f"the pelvis sinks to {lo:.2f} m (legs {leg:.2f} m long)")
    if hi > PELVIS_MAX_M * leg:
        problems.append(f"the pelvis rises to {hi:.2f} m (legs {leg:.2f} m long)")
    if sink > SINK_SHARE:
        problems.append(f"the feet are more than {100 * SINK_M:.0f} cm below the floor on {100 * sink:.0f} % of frames")
    if floating > FLOAT_M:
        problems.append(f"no foot touches the floor for {FLOOR_WINDOW_S:g} s (lowest foot {floating:.2f} m up)")
    if reach > REACH_SLACK:
        problems.append(f"a joint is {reach:.2f}x its bones' reach from the root")
    if root_v > ROOT_SPEED_MPS:
        problems.append(f"the root travels at {root_v:.1f} m/s (limit {ROOT_SPEED_MPS:g})")
    if joint_v > JOINT_SPEED_MPS:
        problems.append(f"a joint moves at {joint_v:.1f} m/s (limit {JOINT_SPEED_MPS:g})")
    mean_first, mean_last = float(per_s[0].mean()), float(per_s[-1].mean())
    return Plausibility(not problems, tuple(problems), float(change), (mean_first, mean_last), (lo, hi), sink,
                        floating, reach, root_v, joint_v)


def judge_all(motions, skeleton, fps: float = 30.0, rest_lengths=None) -> dict:
    """Several motions judged: ``{"plausible": all of them, "implausible": count, "worst": the first failing
    judgement's line (or the first's), "judgements": [as_dict, ...]}``, for a check's numbers."""
    js = [judge(m, skeleton, fps, rest_lengths) for m in motions]
    bad = [j for j in js if not j.plausible]
    return {"plausible": not bad, "implausible": len(bad), "of": len(js),
            "worst": (bad[0] if bad else js[0]).line() if js else "no motion",
            "judgements": [j.as_dict() for j in js]}
