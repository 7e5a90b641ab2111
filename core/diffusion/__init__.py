"""Diffusion: the noise schedule, the training losses, the solvers and the masked, guided sampler.

Names are imported lazily, so that the package loads without torch: the editor shows its window before the
engine has loaded. The pins' ``Constraint`` lives in :mod:`core.constraints` (the editor builds it without the
engine) and is exported here too.
"""
from __future__ import annotations

from core.constraints import Constraint  # noqa: F401  (torch-free; the sampler's input)
from core.lazy import lazy_exports

_EXPORTS = {
    "guidance": ("GuidancePlan", "guided_eps", "plan_guidance"),
    "long": ("LongProgress", "generate_long", "window_starts"),
    "losses": ("LossConfig", "bone_lengths", "foot_contacts", "loss_breakdown", "loss_denoise", "loss_foot",
               "loss_reconstruction", "loss_skeleton", "loss_symmetry", "to_positions", "training_loss"),
    "sampler": ("SampleRequest", "SampleResult", "SampleStep", "candidate_generators", "sample", "sample_stream",
                "validate_request"),
    "schedule": ("BETA_SCHEDULES", "NoiseSchedule"),
    "schedulers": ("make_scheduler", "scheduler_step"),
}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
__all__ = ["Constraint", *__all__]
