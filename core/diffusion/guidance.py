"""Classifier-free guidance for music and text, in one batched forward pass per step.

A modality whose weight is 1.0 is plain conditioning: it stays on in every pass. Each modality with another
weight is *guided*: the base pass has it off, and it gets a pass of its own with it on, so
``eps = eps_base + sum_k w_k (eps_k - eps_base)``. With music and text both guided that is the paper-style
compositional rule ``eps_u + w_m (eps_music - eps_u) + w_t (eps_text - eps_u)`` (3 passes per candidate);
one guided modality gives ``eps_u + w (eps_c - eps_u)`` (2 passes); nothing guided, one pass. A weight of 0
turns the modality off: its term would be ``0 * (eps_k - eps_base)``, so it gets no pass of its own.

:class:`GuidedDenoiser` batches one run's conditions and pins for the plan once, so a step costs one forward
pass and the weighted sum (the conditions do not change between the steps of a run).
"""
from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass

import torch


@dataclass(frozen=True)
class GuidancePlan:
    """``passes[i] = (music_on, text_on)``; ``weights[i-1]`` multiplies ``eps_i - eps_0`` for ``i >= 1``."""

    passes: tuple[tuple[bool, bool], ...]
    weights: tuple[float, ...]
    capture_pass: int          # whose attention is reported: the first pass that sees the music, else the text

    @property
    def n_passes(self) -> int:
        return len(self.passes)


def plan_guidance(has_music: bool, has_text: bool, w_music: float = 1.0, w_text: float = 1.0) -> GuidancePlan:
    guided_m = has_music and w_music != 1.0
    guided_t = has_text and w_text != 1.0
    base = (has_music and not guided_m, has_text and not guided_t)
    passes, weights = [base], []
    if guided_m and w_music != 0.0:
        passes.append((True, base[1]))
        weights.append(float(w_music))
    if guided_t and w_text != 0.0:
        passes.append((base[0], True))
        weights.append(float(w_text))
    capture = 0
    for want in (0, 1):
        hits = [i for i, p in enumerate(passes) if p[want]]
        if hits:
            capture = hits[0]
            break
    return GuidancePlan(tuple(passes), tuple(weights), capture)


def supports_capture(model) -> bool:
    """Whether ``model`` (or its ``forward``) takes a ``capture_attention`` argument."""
    fn = model.forward if hasattr(model, "forward") else model
    try:
        return "capture_attention" in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def slice_batch(obj, start: int, stop: int):
    """Rows ``start:stop`` of every tensor inside ``obj`` (tensors, dicts, lists, tuples, dataclasses)."""
    if isinstance(obj, torch.Tensor):
        return obj[start:stop] if obj.ndim > 0 else obj
    if isinstance(obj, dict):
        return {k: slice_batch(v, start, stop) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return type(obj)(slice_batch(v, start, stop) for v in obj)
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return dataclasses.replace(obj, **{f.name: slice_batch(getattr(obj, f.name), start, stop)
                                           for f in dataclasses.fields(obj) if f.init})
    return obj


def _repeat(v: torch.Tensor | None, p: int) -> torch.Tensor | None:
    if v is None:
        return None
    return v.repeat(p, *([1] * (v.ndim - 1)))


def supports_cache(model) -> bool:
    """Whether ``model`` can reuse its context across the steps of a run (a ``cache`` argument)."""
    fn = model.forward if hasattr(model, "forward") else model
    try:
        return "cache" in inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False


def supports_deep_reuse(model) -> bool:
    """Whether ``model`` can run a step on its coarse levels' features of an earlier step (``reuse_deep``, with a
    ``cache``: :class:`core.model.unet.MoFusionUNet`)."""
    fn = model.forward if hasattr(model, "forward") else model
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return False
    return "reuse_deep" in params and "cache" in params


def supports_rhythm(model) -> bool:
    """Whether ``model`` reads rhythm channels on the motion's frames (``UNetConfig.rhythm_dim``)."""
    net = getattr(model, "module", model)
    return bool(getattr(getattr(net, "cfg", None), "rhythm_dim", 0))


def supports_pins(model) -> bool:
    """Whether ``model`` was trained to read the pins as input (``UNetConfig.pin_input``)."""
    net = getattr(model, "module", model)          # DistributedDataParallel wraps the network
    return bool(getattr(getattr(net, "cfg", None), "pin_input", False))


class GuidedDenoiser:
    """``model`` with one run's conditions batched for ``plan``: ``denoiser(x, t) -> (eps, capture or None)``.

    The repeated condition rows, drop flags and pin inputs are built once here instead of at every step.
    ``cache``: one dict per sampling run, handed to models that support it (the model projects the conditions
    once). ``pin_values``/``pin_mask`` go to every pass: guidance contrasts conditions, not pins.
    """

    def __init__(self, model, plan: GuidancePlan, batch: int, music: torch.Tensor | None = None,
                 text: torch.Tensor | None = None, text_mask: torch.Tensor | None = None,
                 capture_attention: bool = False, cache: dict | None = None,
                 pin_values: torch.Tensor | None = None, pin_mask: torch.Tensor | None = None,
                 device=None, rhythm: torch.Tensor | None = None):
        self.model, self.plan, self.batch = model, plan, int(batch)
        self.capture_attention = bool(capture_attention)
        p = plan.n_passes
        flags = torch.tensor(plan.passes, dtype=torch.bool, device=device)         # (P, 2): on?
        drop_m = (~flags[:, 0]).repeat_interleave(batch)
        drop_t = (~flags[:, 1]).repeat_interleave(batch)
        kwargs = dict(music=_repeat(music, p), text=_repeat(text, p), text_mask=_repeat(text_mask, p),
                      drop_music=drop_m if music is not None else None,
                      drop_text=drop_t if text is not None else None)
        if cache is not None:
            kwargs["cache"] = cache
        if pin_values is not None:
            kwargs["pin_values"] = _repeat(pin_values.expand(batch, -1, -1), p)
            kwargs["pin_mask"] = _repeat(pin_mask.expand(batch, -1, -1), p)
        if rhythm is not None:              # goes with the music: the model hides it where drop_music is set
            kwargs["rhythm"] = _repeat(rhythm.expand(batch, -1, -1), p)
        self.kwargs = kwargs
        self.can_reuse_deep = cache is not None and supports_deep_reuse(model)   # once, not at every step

    def __call__(self, x: torch.Tensor, t: torch.Tensor, reuse_deep: bool = False):
        """``reuse_deep``: the model runs its finest level only, on its coarse features of the last full pass
        (:func:`supports_deep_reuse`; ignored by other models); such a step captures no attention."""
        b, p, plan = self.batch, self.plan.n_passes, self.plan
        if x.shape[0] != b:
            raise ValueError(f"the guided denoiser was built for {b} candidates, got a batch of {x.shape[0]}")
        xs, ts = (x, t) if p == 1 else (_repeat(x, p), _repeat(t, p))
        capture = None
        if reuse_deep and self.can_reuse_deep:
            eps_all = self.model(xs, ts, reuse_deep=True, **self.kwargs)
        elif self.capture_attention:
            eps_all, capture = self.model(xs, ts, capture_attention=True, **self.kwargs)
            if p > 1:
                i = plan.capture_pass
                capture = slice_batch(capture, i * b, (i + 1) * b)
        else:
            eps_all = self.model(xs, ts, **self.kwargs)
        if eps_all.shape != (p * b, *x.shape[1:]):
            raise ValueError(f"the model returned noise of shape {tuple(eps_all.shape)}, expected "
                             f"{(p * b, *x.shape[1:])}")
        if p == 1:
            return eps_all, capture
        e = eps_all.view(p, b, *x.shape[1:])
        eps = e[0]
        for k, w in enumerate(plan.weights, start=1):
            eps = eps + w * (e[k] - e[0])
        return eps, capture


def guided_eps(model, x: torch.Tensor, t: torch.Tensor, plan: GuidancePlan, music: torch.Tensor | None = None,
               text: torch.Tensor | None = None, text_mask: torch.Tensor | None = None,
               capture_attention: bool = False, cache: dict | None = None,
               pin_values: torch.Tensor | None = None, pin_mask: torch.Tensor | None = None):
    """``(eps (B, C, N), capture or None)`` from one forward pass over ``plan.n_passes * B`` rows (a one-off
    :class:`GuidedDenoiser`; a sampling loop builds one per run)."""
    return GuidedDenoiser(model, plan, x.shape[0], music, text, text_mask, capture_attention, cache,
                          pin_values, pin_mask, device=x.device)(x, t)
