"""The forward diffusion process: betas, cumulative alphas and the closed forms built on them.

Everything is kept in float64 (tiny ``1 - abar`` values near t=0 and tiny ``abar`` near t=T lose digits in
float32); the per-sample coefficients are cast to the data's dtype only when they meet a tensor.
"""
from __future__ import annotations

import math

import numpy as np
import torch

BETA_SCHEDULES = ("linear", "cosine", "scaled_linear")


def _cosine_betas(T: int, s: float = 0.008, max_beta: float = 0.999) -> np.ndarray:
    """Nichol & Dhariwal's cosine schedule (diffusers' ``squaredcos_cap_v2``)."""
    def abar(u):
        return math.cos((u + s) / (1 + s) * math.pi / 2) ** 2
    return np.array([min(1 - abar((i + 1) / T) / abar(i / T), max_beta) for i in range(T)], dtype=np.float64)


class NoiseSchedule:
    """``q(M_t | M_0) = N(sqrt(abar_t) M_0, (1 - abar_t) I)`` for ``t = 0 .. T-1``."""

    def __init__(self, T: int = 1000, beta_schedule: str = "linear", beta_start: float = 1e-4,
                 beta_end: float = 0.02):
        if not isinstance(T, (int, np.integer)) or T < 2:
            raise ValueError(f"the number of diffusion steps T must be an integer >= 2, got {T!r}")
        if beta_schedule not in BETA_SCHEDULES:
            raise ValueError(f"unknown beta_schedule {beta_schedule!r}; choose one of {', '.join(BETA_SCHEDULES)}")
        if beta_schedule != "cosine" and not 0 < beta_start < beta_end < 1:
            raise ValueError(f"beta_start and beta_end must satisfy 0 < beta_start < beta_end < 1, "
                             f"got {beta_start} and {beta_end}")
        self.T = int(T)
        self.beta_schedule = beta_schedule
        self.beta_start = float(beta_start)
        self.beta_end = float(beta_end)
        if beta_schedule == "linear":
            betas = np.linspace(beta_start, beta_end, self.T, dtype=np.float64)
        elif beta_schedule == "scaled_linear":
            betas = np.linspace(beta_start ** 0.5, beta_end ** 0.5, self.T, dtype=np.float64) ** 2
        else:
            betas = _cosine_betas(self.T)
        self.betas = torch.from_numpy(betas)                              # (T,) float64
        self.alphas = 1.0 - self.betas
        self.alphas_cumprod = torch.cumprod(self.alphas, dim=0)           # (T,) float64: abar_t

    # --- per-sample coefficients -----------------------------------------------------------
    def _t_index(self, t, batch: int, device) -> torch.Tensor:
        t = torch.as_tensor(t, device="cpu")
        if t.dtype.is_floating_point:
            t = t.round()
        t = t.long()
        if t.ndim == 0:
            t = t.expand(batch)
        if t.ndim != 1 or t.shape[0] != batch:
            raise ValueError(f"timesteps must be a scalar or one per sample ({batch},), got shape {tuple(t.shape)}")
        if (t < 0).any() or (t >= self.T).any():
            raise ValueError(f"timesteps must lie in [0, {self.T - 1}], got {t.min().item()}..{t.max().item()}")
        return t

    def abar(self, t, like: torch.Tensor) -> torch.Tensor:
        """``abar_t`` per sample, shaped ``(B, 1, ..)`` to broadcast against ``like`` and in its dtype."""
        idx = self._t_index(t, like.shape[0], like.device)
        a = self.alphas_cumprod[idx].to(device=like.device, dtype=like.dtype)
        return a.reshape(-1, *([1] * (like.ndim - 1)))

    def q_sample(self, x0: torch.Tensor, t, noise: torch.Tensor) -> torch.Tensor:
        """Closed-form forward diffusion ``sqrt(abar_t) x0 + sqrt(1 - abar_t) eps``."""
        if noise.shape != x0.shape:
            raise ValueError(f"noise {tuple(noise.shape)} must have the shape of x0 {tuple(x0.shape)}")
        idx = self._t_index(t, x0.shape[0], x0.device)
        a = self.alphas_cumprod[idx]
        shape = (-1, *([1] * (x0.ndim - 1)))
        ca = a.sqrt().to(x0.device, x0.dtype).reshape(shape)
        cn = (1 - a).sqrt().to(x0.device, x0.dtype).reshape(shape)
        return ca * x0 + cn * noise

    def predict_x0(self, x_t: torch.Tensor, t, eps: torch.Tensor) -> torch.Tensor:
        """Eq. (5): ``M0_hat = x_t / sqrt(abar_t) - sqrt(1/abar_t - 1) eps``."""
        idx = self._t_index(t, x_t.shape[0], x_t.device)
        a = self.alphas_cumprod[idx]
        shape = (-1, *([1] * (x_t.ndim - 1)))
        c1 = (1 / a.sqrt()).to(x_t.device, x_t.dtype).reshape(shape)
        c2 = (1 / a - 1).sqrt().to(x_t.device, x_t.dtype).reshape(shape)
        return c1 * x_t - c2 * eps

    def eps_from_x0(self, x_t: torch.Tensor, t, x0: torch.Tensor) -> torch.Tensor:
        """The noise that eq. (5) maps to ``x0``: ``(x_t - sqrt(abar_t) x0) / sqrt(1 - abar_t)``."""
        idx = self._t_index(t, x_t.shape[0], x_t.device)
        a = self.alphas_cumprod[idx]
        shape = (-1, *([1] * (x_t.ndim - 1)))
        ca = a.sqrt().to(x_t.device, x_t.dtype).reshape(shape)
        cn = (1 / (1 - a).sqrt()).to(x_t.device, x_t.dtype).reshape(shape)
        return (x_t - ca * x0) * cn

    # --- serialisation ---------------------------------------------------------------------
    def to_dict(self) -> dict:
        return {"T": self.T, "beta_schedule": self.beta_schedule,
                "beta_start": self.beta_start, "beta_end": self.beta_end}

    @classmethod
    def from_dict(cls, d: dict) -> NoiseSchedule:
        unknown = set(d) - {"T", "beta_schedule", "beta_start", "beta_end"}
        if unknown:
            raise ValueError(f"noise schedule description has unknown keys: {', '.join(sorted(unknown))}")
        return cls(**d)

    def __repr__(self) -> str:
        return (f"NoiseSchedule(T={self.T}, beta_schedule={self.beta_schedule!r}, "
                f"beta_start={self.beta_start}, beta_end={self.beta_end})")
