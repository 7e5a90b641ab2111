"""What travels between the GUI thread and the engine thread: a sampling job and its result (plain data,
numpy copies only)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from core.request_settings import RequestSettings


@dataclass
class SampleJob:
    """A sampling request described with GUI-side values; the engine turns it into a SampleRequest."""

    n_frames: int
    settings: RequestSettings              # how it is sampled: the controls' value, as Pipeline.request takes it
    music: object = None                   # core.pipeline.MusicCondition
    text: str = ""
    constraint: object = None              # core.constraints.Constraint
    base: np.ndarray | None = None         # (N, J, 3) the motion shown: warm-started from, or edited
    warm_start: bool = False               # start from ``base`` partly noised (``settings.warm_strength``)
    capture_attention: bool = False
    purpose: str = "generate"              # "generate" | "resample" | "reroll" (for the undo text)
    label: str = "Generate"
    rig_offsets: np.ndarray | None = None  # the project's rig; None: fit one to the result
    edit: LocalEdit | None = None        # redraw only these windows of a motion


@dataclass
class LocalEdit:
    """Redraw ``windows`` (frame ranges, seams included) of the job's ``base``; see core.diffusion.local_edit."""

    windows: list[tuple[int, int]]


@dataclass
class GenerationResult:
    job_id: int
    job: SampleJob
    positions: np.ndarray                  # (B, N, J, 3) float32
    n_steps: int
    seed: int
    ms_per_step: float
    attention: dict | None = None          # {"windows": [...], "strides": {...}, "n_frames": N}
    rig_offsets: np.ndarray | None = None  # (J, 3) the rig the positions are the forward kinematics of
    regions: list | None = None            # frame ranges a local edit redrew (None: all of them)
    inbetween_by: str = ""                 # keys joined from a most likely in-between made by this (else "")
    # the generated motion's own bone-length std and the rig's fitting error (core.rig.on_rig), in metres
    fit: dict | None = None
