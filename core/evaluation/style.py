"""A small dance-style classifier on kinetic features: the judge of the style checks (does the music, or the
prompt, give a waltz, a cha-cha, a rumba or a tango?).

Features of a window of motion: the AIST++ kinetic features (:func:`core.metrics.kinetic.kinetic_features`,
per joint mean horizontal and vertical kinetic energy and acceleration) and eight summaries of a dance's
character: speed minima per second (the step rate), mean joint speed, the root's horizontal speed, its turning
rate, the pelvis's rise and fall (height std), the hands' mean height above the pelvis and their difference
(the hold), and the feet's mean spread. Log-scaled where they span orders of magnitude, standardised by the
training windows, then a multinomial logistic regression with L2 and class weights inverse to the class
frequency (the corpus is mostly waltz), fitted by full-batch gradient descent: deterministic and small.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d
from scipy.signal import argrelextrema

from core.metrics.kinetic import kinetic_features
from core.skeleton import SMPL22

IDX = {n: i for i, n in enumerate(SMPL22.joint_names)}


class StyleError(ValueError):
    """A classifier that cannot be fitted or applied as asked."""


def step_rate(positions: np.ndarray, fps: float = 30.0, sigma: float = 2.0) -> float:
    """Speed minima per second: local minima of the Gaussian-smoothed mean joint speed (sigma in frames)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.shape[0] < 5:
        raise StyleError(f"a step rate needs at least 5 frames, got {p.shape[0]}")
    speed = np.linalg.norm(np.diff(p, axis=0), axis=-1).mean(axis=1) * fps
    smooth = gaussian_filter1d(speed, sigma)
    minima = argrelextrema(smooth, np.less, order=1)[0]
    return float(len(minima) / ((p.shape[0] - 1) / fps))


def _summaries(p: np.ndarray, fps: float) -> np.ndarray:
    vel = np.diff(p, axis=0) * fps
    root = p[:, IDX["pelvis"]]
    hips = p[:, IDX["left_hip"]] - p[:, IDX["right_hip"]]
    heading = np.unwrap(np.arctan2(hips[:, 2], hips[:, 0]))
    hands = p[:, [IDX["left_wrist"], IDX["right_wrist"]], 1] - root[:, None, 1]
    feet = np.linalg.norm((p[:, IDX["left_ankle"]] - p[:, IDX["right_ankle"]])[:, [0, 2]], axis=-1)
    return np.array([
        step_rate(p, fps),
        np.log(np.linalg.norm(vel, axis=-1).mean() + 1e-6),
        np.log(np.linalg.norm(vel[:, IDX["pelvis"], [0, 2]], axis=-1).mean() + 1e-6),
        np.abs(np.diff(heading)).mean() * fps,
        np.log(root[:, 1].std() + 1e-6),
        hands.mean(),
        (hands[:, 0] - hands[:, 1]).mean(),
        feet.mean(),
    ])


def style_features(positions, fps: float = 30.0) -> np.ndarray:
    """``(N, 22, 3)`` -> the feature vector of one window (see the module docstring)."""
    p = np.asarray(positions, dtype=np.float64)
    if p.ndim != 3 or p.shape[1:] != (22, 3):
        raise StyleError(f"style features need SMPL-22 positions (frames, 22, 3), got {p.shape}")
    kin = kinetic_features(p, fps)
    return np.concatenate([np.log(kin + 1e-6), _summaries(p, fps)])


def windows(positions: np.ndarray, n_frames: int, stride: int) -> list[np.ndarray]:
    """Consecutive windows of ``n_frames`` every ``stride`` frames (the last one ends at the clip's end)."""
    n = positions.shape[0]
    if n < n_frames:
        return []
    starts = list(range(0, n - n_frames + 1, stride))
    if starts[-1] != n - n_frames:
        starts.append(n - n_frames)
    return [positions[s:s + n_frames] for s in starts]


@dataclass
class StyleClassifier:
    classes: tuple[str, ...]
    mean: np.ndarray
    std: np.ndarray
    weights: np.ndarray          # (F + 1, K)

    @classmethod
    def fit(cls, motions: list[np.ndarray], labels: list[str], fps: float = 30.0, l2: float = 1e-2,
            iterations: int = 2000, lr: float = 0.5) -> StyleClassifier:
        if len(motions) != len(labels) or not motions:
            raise StyleError(f"need one label per motion, got {len(motions)} motions and {len(labels)} labels")
        classes = tuple(sorted(set(labels)))
        if len(classes) < 2:
            raise StyleError(f"a classifier needs at least two styles, got {classes}")
        x = np.stack([style_features(m, fps) for m in motions])
        mean, std = x.mean(axis=0), x.std(axis=0) + 1e-6
        z = np.concatenate([(x - mean) / std, np.ones((len(x), 1))], axis=1)
        y = np.array([classes.index(label) for label in labels])
        onehot = np.eye(len(classes))[y]
        counts = onehot.sum(axis=0)
        sample_w = (len(y) / (len(classes) * counts))[y]
        w = np.zeros((z.shape[1], len(classes)))
        for _ in range(iterations):
            logits = z @ w
            logits -= logits.max(axis=1, keepdims=True)
            prob = np.exp(logits)
            prob /= prob.sum(axis=1, keepdims=True)
            grad = z.T @ ((prob - onehot) * sample_w[:, None]) / sample_w.sum() + l2 * np.vstack([w[:-1], 0 * w[-1:]])
            w -= lr * grad
        return cls(classes, mean, std, w)

    def probabilities(self, motions: list[np.ndarray], fps: float = 30.0) -> np.ndarray:
        x = np.stack([style_features(m, fps) for m in motions])
        z = np.concatenate([(x - self.mean) / self.std, np.ones((len(x), 1))], axis=1)
        logits = z @ self.weights
        logits -= logits.max(axis=1, keepdims=True)
        prob = np.exp(logits)
        return prob / prob.sum(axis=1, keepdims=True)

    def predict(self, motions: list[np.ndarray], fps: float = 30.0) -> list[str]:
        return [self.classes[i] for i in self.probabilities(motions, fps).argmax(axis=1)]
