"""Training configuration: one JSON file names the data, the model, the schedule, the losses and the run."""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path


class ConfigError(ValueError):
    pass


OBJECTIVES = ("diffusion", "inbetween")


@dataclass
class DataConfig:
    kind: str = "demo"              # dance | demo | motion | aistpp | humanml3d
    root: str | None = None         # dataset root; demo: the shared data folder (default: $MOFUSION_DATA)
    fps: float = 30.0
    window: int = 240               # training crop length in frames
    mirror_p: float = 0.5
    holdout_song: str | None = "metal_madness"
    cache_dir: str | None = None    # parsed-dataset cache (npz), default <out_dir>/cache
    music_dir: str | None = None    # folder: songs to pair the motions with
    # Metres. The root's horizontal channels are standardised by this instead of their std (None: the std).
    # A corpus that travels (walks, climbs) has a root x/z std of metres; then the small normalised error
    # every channel keeps after denoising is centimetres of jitter in the root alone. A smaller scale gives
    # the root its own, finer error budget (see core/data/dataset.py fit_normalizer).
    root_scale: float | None = None
    # Metres. Every root-relative channel is standardised by this one scale instead of its own std (None: each
    # its std), so every joint gets the same error budget in metres: a hand's std is 10x the spine's, and with
    # per-channel stds the hands and feet carry 10x the error, which is what stretches the limbs' bones.
    joint_scale: float | None = None
    # dance: the other mocap beside the pairs ("text": as text-only examples, "paired": also retimed onto songs,
    # "none"), and the held-out test dances (None: core.data.dance_corpus.TEST_DANCES)
    mocap: str = "text"
    # dance: sources of core.data.motion_corpus added as music-free examples, each under its style's captions
    # (core.data.motion_corpus.MOTION_SOURCE_STYLES: cmu_salsa as "a salsa"); their held-out clips stay out
    motion_sources: list[str] | None = None
    test_dances: list[str] | None = None
    # Tempo augmentation: this share of the crops with music is played faster or slower, song and motion
    # together, by a rate drawn log-uniformly from tempo_range (see core/data/dataset.py)
    tempo_p: float = 0.0
    tempo_range: tuple[float, float] = (0.8, 1.25)
    sampling: str = "uniform"       # "frames": examples drawn in proportion to their length
    style_balance: float = 0.0      # with "frames": styles drawn in proportion to their frames ** (1 - this)
    balance_by: str = "style"       # what style_balance evens out: "style", or "source" (kind "motion")
    # Augmentations for motion without music (core/data/dataset.py): speed changes of music-free crops by
    # tempo_p / tempo_range, new headings, other bodies (height in body_range, each part +- part_jitter)
    tempo_without_music: bool = False
    rotate_p: float = 0.0
    body_p: float = 0.0
    body_range: tuple[float, float] = (0.9, 1.1)
    part_jitter: float = 0.05
    # kind "motion": which sources of core.data.motion_corpus (None: all)
    sources: list[str] | None = None


LR_SCHEDULES = ("constant", "cosine")


@dataclass
class OptimConfig:
    steps: int = 20000
    batch_size: int = 32
    lr: float = 2e-4
    weight_decay: float = 0.0
    warmup_steps: int = 500
    grad_clip: float = 1.0
    ema_decay: float = 0.999
    amp: bool = True                # bf16 autocast on CUDA, and on CPUs with AMX/AVX512-BF16
    # after the warm-up: "constant" lr, or "cosine" from lr down to lr_min at the last step (an anneal: the
    # bundled model's loss was flat at a constant lr, docs/demo_model_loss_stage4.png)
    lr_schedule: str = "constant"
    lr_min: float = 0.0

    def __post_init__(self):
        if self.lr_schedule not in LR_SCHEDULES:
            raise ConfigError(f"optim.lr_schedule must be one of {', '.join(LR_SCHEDULES)}, got {self.lr_schedule!r}")
        if not 0.0 <= float(self.lr_min) <= float(self.lr):
            raise ConfigError(f"optim.lr_min must lie in [0, lr = {self.lr}], got {self.lr_min}")


@dataclass
class RunConfig:
    seed: int = 0
    device: str = "auto"
    log_every: int = 50
    checkpoint_every: int = 1000
    keep_checkpoints: int = 3
    threads: int | None = None
    init_from: str | None = None    # start a new run from a checkpoint's weights (fine-tuning; new layers stay fresh)
    # with init_from: parameters whose names start with one of these are zeroed after loading (e.g. ["out.2"]: the
    # output layer, so that a pin_base model starts from exactly its interpolation)
    init_zero: list[str] = field(default_factory=list)
    # > 0: stop after this many seconds of training in this process (state and a checkpoint are written first);
    # for a machine lent for minutes (scripts/device_train.sh)
    max_seconds: float = 0.0


@dataclass
class TrainConfig:
    name: str = "mofusion"
    data: DataConfig = field(default_factory=DataConfig)
    model: dict = field(default_factory=dict)        # UNetConfig fields except n_features (from the skeleton)
    schedule: dict = field(default_factory=dict)     # NoiseSchedule fields
    loss: dict = field(default_factory=dict)         # LossConfig fields
    optim: OptimConfig = field(default_factory=OptimConfig)
    run: RunConfig = field(default_factory=RunConfig)
    skeleton: str = "smpl22"
    text_encoder: str = "all-MiniLM-L6-v2"
    # "diffusion": the denoising U-Net (model: UNetConfig fields). "inbetween": the deterministic in-betweener
    # trained by regression (model: InbetweenerConfig fields; core/train/inbetween_trainer.py)
    objective: str = "diffusion"

    def __post_init__(self):
        if self.objective not in OBJECTIVES:
            raise ConfigError(f"objective must be one of {', '.join(OBJECTIVES)}, got {self.objective!r}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> TrainConfig:
        d = dict(d)
        sections = {"data": DataConfig, "optim": OptimConfig, "run": RunConfig}
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ConfigError(f"unknown training-config key(s): {', '.join(unknown)}; known: {', '.join(sorted(known))}")
        for key, klass in sections.items():
            if key in d:
                sub = d[key]
                if not isinstance(sub, dict):
                    raise ConfigError(f"training config: {key!r} must be an object")
                ok = {f.name for f in fields(klass)}
                bad = sorted(set(sub) - ok)
                if bad:
                    raise ConfigError(f"unknown key(s) in {key!r}: {', '.join(bad)}; known: {', '.join(sorted(ok))}")
                d[key] = klass(**sub)
        return cls(**d)

    @classmethod
    def load(cls, path: str | Path) -> TrainConfig:
        path = Path(path)
        try:
            raw = json.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"training config {path} does not exist") from None
        except json.JSONDecodeError as e:
            raise ConfigError(f"training config {path} is not valid JSON: {e.msg} at line {e.lineno} column {e.colno}") from None
        if not isinstance(raw, dict):
            raise ConfigError(f"training config {path} must hold a JSON object")
        return cls.from_dict(raw)
