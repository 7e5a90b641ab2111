"""The most likely in-between of whole-pose keys: the in-betweener's estimate, or an interpolation where the
user's own keys say the in-betweener is the worse guess for this motion.

The in-betweener learnt the dances it was trained on; on motion of another kind (CMU subject 01's climbing and
walking, never trained on) it was farther from the truth than the Hermite curve it starts from
(``bench/inbetween.py --progress``). Which of them to trust for a given request is measured on that request's
keys: each of up to :data:`HELD_OUT_KEYS` inner keys is left out in turn and predicted from the others by the
in-betweener, the Hermite curve and linear interpolation, and the in-betweener joins the keys where its mean joint
error on the keys left out is clearly the least (below :data:`MARGIN` times the better interpolant's), else
that interpolant (cross-validation on the user's own keys). Without an inner key the in-betweener is used.

Positions are solved where the training crops were: the first key's root at x = z = 0, the height kept.
"""
from __future__ import annotations

import numpy as np
import torch

from core.model.unet import hermite_pins, interpolate_pins
from core.motion_repr import features_to_positions, floor_offset, positions_to_features

HELD_OUT_KEYS = 6
MARGIN = 0.9          # the in-betweener must beat the better interpolant on the held-out keys by this factor
CHOICES = ("in-betweener", "hermite", "linear")


def predict(net, norm, feats: np.ndarray, keys: np.ndarray, device) -> dict[str, np.ndarray]:
    """``feats (B, N, C)`` features with ``keys (B, N)`` bool key frames -> world positions ``(B, N, J, 3)``
    by each of :data:`CHOICES` (keys as given)."""
    fmask = np.repeat(keys[:, :, None], feats.shape[-1], axis=2)
    x = torch.as_tensor(norm.normalize(np.where(fmask, feats, norm.mean)).astype(np.float32), device=device)
    x = x.transpose(1, 2)
    mask = torch.as_tensor(np.ascontiguousarray(fmask.transpose(0, 2, 1)), device=device)
    v = torch.where(mask, x, 0.0)
    with torch.no_grad():
        outs = {"in-betweener": net(v, mask), "hermite": hermite_pins(v, mask), "linear": interpolate_pins(v, mask)}
    return {k: features_to_positions(norm.denormalize(o.transpose(1, 2).cpu().numpy().astype(np.float64)))
            for k, o in outs.items()}


def held_out_errors(net, norm, feats: np.ndarray, keys: np.ndarray, device="cpu") -> dict[str, float] | None:
    """Mean joint error (m) of each of :data:`CHOICES` on inner keys left out one at a time (up to
    :data:`HELD_OUT_KEYS`, spread over the span), for ``feats (N, C)`` with key frames ``keys (N,)``; None
    without an inner key."""
    frames = np.flatnonzero(keys)
    inner = frames[1:-1]
    if inner.size == 0:
        return None
    if inner.size > HELD_OUT_KEYS:
        inner = inner[np.linspace(0, inner.size - 1, HELD_OUT_KEYS).round().astype(int)]
    masks = np.repeat(keys[None], inner.size, axis=0)
    masks[np.arange(inner.size), inner] = False
    preds = predict(net, norm, np.repeat(feats[None], inner.size, axis=0), masks, device)
    truth = features_to_positions(feats[inner])                                   # (K, J, 3)
    return {k: float(np.linalg.norm(p[np.arange(inner.size), inner] - truth, axis=-1).mean())
            for k, p in preds.items()}


def _choice(errs: dict[str, float]) -> str:
    """The in-betweener where its held-out error is below :data:`MARGIN` times the better interpolant's, else
    that interpolant: a handful of held-out keys is a noisy measure, and an interpolation is the safer guess when
    the network does not win clearly."""
    simple = min(("hermite", "linear"), key=lambda k: errs[k])
    return "in-betweener" if errs["in-betweener"] < MARGIN * errs[simple] else simple


def most_likely(net, norm, feats: np.ndarray, keys: np.ndarray, device="cpu") -> tuple[np.ndarray, list[str]]:
    """``feats (B, N, C)`` (the first and last frame keys), ``keys (N,)`` -> world positions ``(B, N, J, 3)``
    and, per item, which of :data:`CHOICES` made them."""
    keys_b = np.repeat(keys[None], feats.shape[0], axis=0)
    preds = predict(net, norm, feats, keys_b, device)
    out, chosen = np.empty_like(preds["in-betweener"]), []
    for i in range(feats.shape[0]):
        errs = held_out_errors(net, norm, feats[i], keys, device)
        name = "in-betweener" if errs is None else _choice(errs)
        out[i] = preds[name][i]
        chosen.append(name)
    return out, chosen


def solve(net, norm, values: np.ndarray, keys: np.ndarray, device="cpu",
          choose: bool = True) -> tuple[np.ndarray, list[str]]:
    """World positions ``values (B, N, J, 3)`` (read at the key frames ``keys (N,)``, the first and the last among
    them) -> their in-between ``(B, N, J, 3)``, keys exactly as given, and what made each: :func:`most_likely`'s
    choice, or with ``choose=False`` the in-betweener alone. Each item is solved with its first key's root at
    x = z = 0 (the height kept) and moved back."""
    values = np.where(keys[None, :, None, None], np.asarray(values, np.float64), 0.0)
    offset = floor_offset(values[:, 0, 0, :])
    feats = positions_to_features(values - offset[:, None, None, :])
    if choose:
        pos, chosen = most_likely(net, norm, feats, keys, device)
    else:
        pos = predict(net, norm, feats, np.repeat(keys[None], feats.shape[0], axis=0), device)["in-betweener"]
        chosen = ["in-betweener"] * feats.shape[0]
    pos = pos + offset[:, None, None, :]
    return np.where(keys[None, :, None, None], values, pos), chosen
