"""The deterministic in-betweener: the most likely motion between the user's keys, by direct regression.

The Delta-interpolator's recipe (Oreshkin et al., "Motion Inbetweening via Deep Delta-Interpolator", 2022): a
network predicts a residual over an interpolation of the keys and is trained with L2 on joint positions, not a
diffusion objective. It answers the question the diffusion model answered badly (issue 23: its root between
keys was 3-12x farther from the truth than the Hermite curve it started from, at every noise level): what is
the mean in-between? The diffusion model then adds the dance's texture on top of it (the pipeline starts its
reverse diffusion from this estimate, partly noised; ``core.pipeline``).

Input per frame, in the diffusion model's normalised feature space: the pinned values (zero where free), the
mask, the pins' Hermite curve, and per joint slot where the frame lies in its gap (phase 0..1 from the previous
to the next pin, and the gap's length). A stack of dilated residual convolutions (receptive field about
``2 * kernel * sum(dilations)`` frames, 250 at the defaults) gives a residual, zero at initialisation, added to
the Hermite curve; pinned entries are returned exactly as given.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import torch
from torch import nn

from .blocks import group_norm
from .config import ModelConfigError, ModelInputError
from .unet import hermite_pins

GAP_SCALE = 60.0     # frames: a gap's length enters as length / this (a 2 s gap at 30 fps is 1)


@dataclass
class InbetweenerConfig:
    n_features: int                          # 3J, e.g. 66 for SMPL22
    width: int = 256
    kernel_size: int = 3
    dilations: tuple[int, ...] = (1, 2, 4, 8, 16, 32, 1, 2, 4, 8, 16, 32)
    dropout: float = 0.0

    def __post_init__(self):
        self.dilations = tuple(int(d) for d in self.dilations)
        if self.n_features < 3 or self.n_features % 3:
            raise ModelConfigError(f"n_features must be 3 per joint, got {self.n_features}")
        if self.width < 8 or self.width % 8:
            raise ModelConfigError(f"width must be a positive multiple of 8, got {self.width}")
        if self.kernel_size < 1 or self.kernel_size % 2 == 0:
            raise ModelConfigError(f"kernel_size must be odd and positive, got {self.kernel_size}")
        if not self.dilations or min(self.dilations) < 1:
            raise ModelConfigError(f"dilations must be positive integers, got {self.dilations}")
        if not 0.0 <= self.dropout < 1.0:
            raise ModelConfigError(f"dropout must be within [0, 1), got {self.dropout}")

    @property
    def n_slots(self) -> int:
        return self.n_features // 3

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["dilations"] = list(self.dilations)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> InbetweenerConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise ModelConfigError(f"unknown in-betweener option(s): {', '.join(bad)}; known: {', '.join(sorted(known))}")
        return cls(**d)


def gap_phase(slot_mask: torch.Tensor) -> torch.Tensor:
    """``(B, S, N)`` bool pins per joint slot -> ``(B, 2S, N)``: the phase within the gap (0 at the previous pin,
    1 at the next; 0 before the first pin and 1 after the last) and the gap's length / :data:`GAP_SCALE`
    (frames to the single pin where the gap is open on one side; 0 on pinned frames and on slots without pins)."""
    n = slot_mask.shape[-1]
    idx = torch.arange(n, device=slot_mask.device).expand_as(slot_mask)
    prev = torch.where(slot_mask, idx, -1).cummax(dim=-1).values
    nxt = torch.where(slot_mask, idx, n).flip(-1).cummin(dim=-1).values.flip(-1)
    has_prev, has_next = prev >= 0, nxt < n
    both = has_prev & has_next
    span = (nxt - prev).clamp(min=1).float()
    phase = torch.where(both, (idx - prev).float() / span, torch.where(has_prev, 1.0, 0.0))
    open_len = torch.where(has_prev, (idx - prev).float(), (nxt - idx).float())
    length = torch.where(both, span, open_len)
    length = torch.where(slot_mask | ~(has_prev | has_next), 0.0, length) / GAP_SCALE
    phase = torch.where(slot_mask.any(dim=-1, keepdim=True), phase, 0.0)
    return torch.cat([phase, length], dim=1)


class _Block(nn.Module):
    def __init__(self, width: int, kernel: int, dilation: int, dropout: float):
        super().__init__()
        self.norm1 = group_norm(width)
        self.conv1 = nn.Conv1d(width, width, kernel, padding=dilation * (kernel // 2), dilation=dilation)
        self.norm2 = group_norm(width)
        self.dropout = nn.Dropout(dropout)
        self.conv2 = nn.Conv1d(width, width, 1)

    def forward(self, h: torch.Tensor) -> torch.Tensor:
        y = self.conv1(nn.functional.silu(self.norm1(h)))
        y = self.conv2(self.dropout(nn.functional.silu(self.norm2(y))))
        return h + y


class Inbetweener(nn.Module):
    """``forward(pin_values (B, C, N), pin_mask (B or 1, C, N) bool) -> (B, C, N)``, normalised features: the
    pins' Hermite curve plus a learned residual, the pinned entries exactly ``pin_values``."""

    def __init__(self, cfg: InbetweenerConfig):
        super().__init__()
        if not isinstance(cfg, InbetweenerConfig):
            raise TypeError(f"Inbetweener needs an InbetweenerConfig, got {type(cfg).__name__}")
        self.cfg = cfg
        c, w = cfg.n_features, cfg.width
        self.inp = nn.Conv1d(3 * c + 2 * cfg.n_slots, w, 1)
        self.blocks = nn.ModuleList(_Block(w, cfg.kernel_size, d, cfg.dropout) for d in cfg.dilations)
        self.out = nn.Sequential(group_norm(w), nn.SiLU(), nn.Conv1d(w, c, 1))
        # zero at initialisation: an untrained in-betweener is exactly the Hermite curve
        nn.init.zeros_(self.out[-1].weight)
        nn.init.zeros_(self.out[-1].bias)

    def forward(self, pin_values: torch.Tensor, pin_mask: torch.Tensor) -> torch.Tensor:
        c = self.cfg.n_features
        if pin_values.ndim != 3 or pin_values.shape[1] != c:
            raise ModelInputError(f"pin_values must be (B, {c}, N), got {tuple(pin_values.shape)}")
        if pin_mask.ndim != 3 or pin_mask.shape[1:] != pin_values.shape[1:]:
            raise ModelInputError(f"pin_mask {tuple(pin_mask.shape)} must be (B or 1, {c}, N) like pin_values")
        mask = pin_mask.expand_as(pin_values) > 0
        v = torch.where(mask, pin_values.float(), 0.0)
        base = hermite_pins(v, mask)
        slots = mask[:, ::3]                      # a slot is pinned as a whole (x, y, z together)
        h = self.inp(torch.cat([v, mask.float(), base, gap_phase(slots)], dim=1))
        for block in self.blocks:
            h = block(h)
        return torch.where(mask, v, base + self.out(h))
