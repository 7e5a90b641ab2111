"""Reverse-process solvers built on our exact training betas.

The default, DPM-Solver++ (``dpmpp``), is written out here (:class:`DPMSolverPP`): it performs, operation for
operation in float32, what diffusers' ``DPMSolverMultistepScheduler`` does with our settings
(``tests/diffusion/test_schedulers.py`` checks the two agree), without importing diffusers, which costs about
3 s of start-up (it pulls in ``torch._dynamo`` and ``scipy.stats``) for a handful of tensor operations.
DDPM, DDIM and UniPC are diffusers' schedulers, imported only when one of them is asked for.

Every scheduler gets the betas of the :class:`NoiseSchedule` the model was trained with, so its ``abar_t``
equal ours (to float32, the precision diffusers keeps them in). DDPM and DDIM use "trailing" timestep spacing
so the first step sits at ``t = T-1``, where pure Gaussian noise is the right start; UniPC keeps diffusers'
default "linspace" spacing, which also starts at ``T-1``; DPM-Solver++ spaces its steps uniformly in log-SNR
from ``T-1`` down (``DPM_SPACINGS`` says why).
"""
from __future__ import annotations

import warnings

import numpy as np
import torch

from core.names import DPMPP, SCHEDULERS

from .schedule import NoiseSchedule

# diffusers' multistep schedulers call ``np.array`` on torch tensors, which NumPy 2 flags with a
# DeprecationWarning about torch's ``__array__``: harmless, and not ours to fix. The filter is installed once,
# process-wide: ``warnings.catch_warnings`` swaps global state and is not thread-safe, and these schedulers run
# in the GUI's worker thread while other threads may be inside their own ``catch_warnings`` (a flaky CI failure).
_ARRAY_COPY_MESSAGE = r"__array__ implementation doesn't accept a copy keyword"
warnings.filterwarnings("ignore", message=_ARRAY_COPY_MESSAGE, category=DeprecationWarning)


def _alpha_sigma(sigma: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    alpha = 1 / ((sigma ** 2 + 1) ** 0.5)
    return alpha, sigma * alpha


# "logsnr": steps uniform in log-SNR (lambda), the spacing of Lu et al.'s DPM-Solver (diffusers' use_lu_lambdas);
# "linspace": uniform in t, diffusers' default. At 20 steps linspace's last network call is at t = 50 of 1000 and
# the jump from there to 0 is left to one first-order step; log-SNR spacing spends the steps where the motion's
# fine detail is decided (down to t = 2), and its 14 steps beat linspace's 20 on foot skating (0.13 against
# 0.20), root jitter and bone lengths with the same weights (bench/reports/ab/spacing_quick.md).
DPM_SPACINGS = ("logsnr", "linspace")
# Above log-sigma 5.1 (sigma 160: the data's share of x_t under 0.7 %, the top of our linear betas) steps change
# nothing; a cosine schedule reaches 9.9 there, so log-SNR spacing starts its range here, its first step alone at T-1.
LOG_SIGMA_CAP = 5.1


class DPMSolverPP:
    """Multistep DPM-Solver++ of order 2 (midpoint), data prediction from an eps model.

    The settings of diffusers' scheduler this reproduces: ``algorithm_type="dpmsolver++"``, ``solver_order=2``,
    ``solver_type="midpoint"``, ``lower_order_final=True``, ``final_sigmas_type="zero"``, no thresholding, with
    ``spacing="linspace"`` diffusers' default timesteps (the default here is log-SNR spacing, above). The first
    step (and the first after :meth:`set_begin_index`) is first order, since there is no earlier output to
    extrapolate from; the last step, to sigma 0, is first order and returns the data
    prediction itself. Each step's scalar coefficients are computed once, in :meth:`set_timesteps`, with the
    float32 operations diffusers performs per step, so the per-step work is four tensor operations.
    """

    order = 2

    def __init__(self, schedule: NoiseSchedule, spacing: str = "logsnr"):
        if spacing not in DPM_SPACINGS:
            raise ValueError(f"unknown timestep spacing {spacing!r}; choose one of {', '.join(DPM_SPACINGS)}")
        self.spacing = spacing
        self.num_train_timesteps = schedule.T
        betas = torch.tensor(schedule.betas.numpy(), dtype=torch.float32)
        self.alphas_cumprod = torch.cumprod(1.0 - betas, dim=0)
        self._sigma_table = np.array(((1 - self.alphas_cumprod) / self.alphas_cumprod) ** 0.5)
        self.timesteps = torch.zeros(0, dtype=torch.int64)
        self.sigmas = torch.zeros(1)
        self.num_inference_steps = None
        self._begin_index = 0
        self._step_index = None
        self._previous = None          # the data prediction of the step before, for the second-order update
        self.lower_order_nums = 0

    def set_timesteps(self, steps: int) -> None:
        T = self.num_train_timesteps
        if self.spacing == "linspace":
            ts = np.linspace(0, T - 1, steps + 1).round()[::-1][:-1].copy().astype(np.int64)
        else:
            # uniform in log-SNR from t = T-1 (range capped at LOG_SIGMA_CAP) down to t = 0 (the last point,
            # sigma 0, is the final output), each point at the training step nearest in log-sigma
            log_sig = np.log(self._sigma_table)
            target = np.linspace(min(log_sig[-1], LOG_SIGMA_CAP), log_sig[0], steps + 1)[:-1]
            target[0] = log_sig[-1]
            ts = np.abs(log_sig[None, :] - target[:, None]).argmin(axis=1).astype(np.int64)
            # many steps crowd the clean end onto the same training steps: push each above the ones after it
            # (ts[i] >= ts[j] + j - i for every later j), then below T-1, so they stay distinct, as many as asked
            idx = np.arange(len(ts))
            ts = np.maximum.accumulate((ts + idx)[::-1])[::-1] - idx
            ts = np.minimum(ts, T - 1 - idx)
        sig = np.interp(ts, np.arange(0, len(self._sigma_table)), self._sigma_table)
        self.sigmas = torch.from_numpy(np.concatenate([sig, [0]]).astype(np.float32))
        self.timesteps = torch.from_numpy(ts)
        self.num_inference_steps = len(ts)
        # per step i (sigma_i -> sigma_{i+1}): x0 = (x - c_in * eps) / a_in, then
        #   first order:  x' = c_x * x - c_0 * x0
        #   second order: x' = c_x * x - c_0 * x0 - c_1 * ((1 / r) * (x0 - x0_prev))
        # 0-d tensors, one step at a time, as diffusers computes them (a vectorised pow/log may round differently)
        a_s = [_alpha_sigma(self.sigmas[i]) for i in range(len(ts) + 1)]
        lam = [torch.log(a) - torch.log(s) for a, s in a_s]
        coef = []
        for i in range(len(ts)):
            (a_s0, s_s0), (a_t, s_t) = a_s[i], a_s[i + 1]
            h = lam[i + 1] - lam[i]
            c_0 = a_t * (torch.exp(-h) - 1.0)
            second = None
            if 0 < i < len(ts) - 1:          # the last step, to sigma 0, is always first order
                r0 = (lam[i] - lam[i - 1]) / h
                second = (1.0 / r0, 0.5 * c_0)
            coef.append((s_s0, a_s0, s_t / s_s0, c_0, second))
        self._coef = coef
        self._step_index = None
        self._previous = None
        self.lower_order_nums = 0

    def set_begin_index(self, begin_index: int = 0) -> None:
        self._begin_index = int(begin_index)

    @property
    def step_index(self):
        return self._step_index

    def convert_model_output(self, model_output: torch.Tensor, sample: torch.Tensor) -> torch.Tensor:
        """The data prediction ``x0`` of eq. (5) at the current step, in the form the solver integrates."""
        s_in, a_in = self._coef[self._step_index][:2]
        return (sample - s_in * model_output) / a_in

    def step(self, model_output: torch.Tensor, timestep, sample: torch.Tensor) -> torch.Tensor:
        """``x_t -> x_{t_prev}`` from the eps prediction; returns the new sample in ``model_output``'s dtype."""
        if self.num_inference_steps is None:
            raise ValueError("call set_timesteps(steps) before step()")
        if self._step_index is None:
            self._step_index = self._begin_index
        i = self._step_index
        x0 = self.convert_model_output(model_output, sample)
        x = sample.to(torch.float32)
        _, _, c_x, c_0, second = self._coef[i]
        if self.lower_order_nums < 1 or second is None:
            prev = c_x * x - c_0 * x0
        else:
            inv_r0, c_1 = second
            prev = c_x * x - c_0 * x0 - c_1 * (inv_r0 * (x0 - self._previous))
        self._previous = x0
        if self.lower_order_nums < self.order:
            self.lower_order_nums += 1
        self._step_index = i + 1
        return prev.to(model_output.dtype)


def make_scheduler(name: str, schedule: NoiseSchedule, steps: int | None = None, eta: float = 0.0):
    """A scheduler with ``set_timesteps(steps)`` already called.

    ``steps=None`` means all ``T`` training steps. ``eta`` (DDIM only) interpolates from the deterministic
    ODE sampler (0) to DDPM-like ancestral noise (1); pass it again to :func:`scheduler_step`.
    """
    if name not in SCHEDULERS:
        raise ValueError(f"unknown sampler {name!r}; choose one of {', '.join(SCHEDULERS)}")
    steps = schedule.T if steps is None else steps
    if not isinstance(steps, int) or isinstance(steps, bool) or not 1 <= steps <= schedule.T:
        raise ValueError(f"steps must be an integer in [1, {schedule.T}], got {steps!r}")
    if eta < 0 or eta > 1:
        raise ValueError(f"eta must lie in [0, 1], got {eta}")
    if name == DPMPP:
        sched = DPMSolverPP(schedule)
        sched.set_timesteps(steps)
        return sched
    from diffusers import DDIMScheduler, DDPMScheduler, UniPCMultistepScheduler

    common = dict(num_train_timesteps=schedule.T, trained_betas=schedule.betas.numpy().copy(),
                  prediction_type="epsilon")
    if name == "ddpm":
        sched = DDPMScheduler(**common, clip_sample=False, variance_type="fixed_small",
                              timestep_spacing="trailing")
    elif name == "ddim":
        sched = DDIMScheduler(**common, clip_sample=False, set_alpha_to_one=True, timestep_spacing="trailing")
    else:
        sched = UniPCMultistepScheduler(**common, thresholding=False)
    sched.set_timesteps(steps)
    return sched


def scheduler_step(scheduler, eps: torch.Tensor, t, x: torch.Tensor, eta: float = 0.0,
                   generator: torch.Generator | list[torch.Generator] | None = None) -> torch.Tensor:
    """One reverse step ``x_t -> x_{t_prev}`` for any scheduler of :func:`make_scheduler`.

    ``generator`` may be a list with one generator per batch item (independent noise per candidate).
    """
    if isinstance(scheduler, DPMSolverPP):
        return scheduler.step(eps, t, x)
    # a diffusers scheduler: diffusers is already imported, since make_scheduler built it
    from diffusers import DDIMScheduler, DDPMScheduler, DPMSolverMultistepScheduler, UniPCMultistepScheduler

    if isinstance(scheduler, DDIMScheduler):
        out = scheduler.step(eps, t, x, eta=eta, generator=generator)
    elif isinstance(scheduler, (DDPMScheduler, DPMSolverMultistepScheduler)):
        out = scheduler.step(eps, t, x, generator=generator)
    elif isinstance(scheduler, UniPCMultistepScheduler):
        out = scheduler.step(eps, t, x)
    else:
        raise TypeError(f"scheduler_step does not know scheduler type {type(scheduler).__name__}")
    return out.prev_sample


def start_from(scheduler, start_index: int) -> None:
    """Begin the loop at ``scheduler.timesteps[start_index]`` (warm start); multistep solvers must be told."""
    if hasattr(scheduler, "set_begin_index"):
        scheduler.set_begin_index(start_index)
