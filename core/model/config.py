"""The network's hyper-parameters: a plain dataclass that travels as JSON beside the weights."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from core.features.audio import AUDIO_FPS

PIN_BASES = ("none", "linear", "hermite")
# Options that are gone, with the value that meant "off": older configs (the bundled model's, earlier
# checkpoints) write them at that value and still load; a model that used one cannot be built any more.
REMOVED_OPTIONS = {"noise_path": False, "noise_wide_taps": 0}


class ModelConfigError(ValueError):
    """A :class:`UNetConfig` that cannot describe a working network."""


class ModelInputError(ValueError):
    """Inputs to :class:`MoFusionUNet.forward` of the wrong shape, type or kind."""


@dataclass
class UNetConfig:
    """Hyper-parameters of :class:`MoFusionUNet` (paper Sec. 3.3, Fig. 3).

    ``channel_mults`` has exactly four entries: the encoder levels at lengths N, N/2, N/4 and the
    bottleneck at N/8, so the network downsamples exactly three times as in the paper.
    """

    n_features: int                 # 3J, e.g. 66 for SMPL22
    base_channels: int = 64
    channel_mults: tuple[int, ...] = (1, 2, 4, 4)
    kernel_size: int = 5
    time_embed_dim: int = 256
    context_dim: int = 256
    n_heads: int = 4
    ff_mult: int = 2
    dropout: float = 0.1
    music_dim: int = 80             # 0 = no music conditioning
    text_dim: int = 384             # 0 = no text conditioning
    max_text_tokens: int = 64
    eps_skip: bool = False          # add the linear baseline sqrt(1 - abar_t) * x_t to the predicted noise
    pin_input: bool = False         # the pinned values and their mask as extra input channels (see unet.py)
    # A learnable per-head penalty on |query time - music key time| in the music cross-attention (see attention.py)
    music_locality: bool = False
    # > 0: music keys farther than this many seconds from a motion query are hidden from it (a banded attention:
    # the cost grows with the length, not its square; see attention.py). 0 = every query sees the whole song.
    music_band_s: float = 0.0
    # "eps": the network predicts the noise (the paper). "x0": it predicts the clean motion M0 and the noise is
    # derived from it (MDM, EDGE); see unet.py for why the demo model uses it.
    prediction: str = "eps"
    pin_interp: bool = False        # pin_input models also read the pins' linear interpolation (see unet.py)
    # "linear" / "hermite": an x0 model's estimate is the pins' interpolation plus the network's output, a learned
    # correction whose last layer starts at zero (the Delta-interpolator's idea; see unet.py). "none": the paper.
    pin_base: str = "none"
    # x0 models: M0_hat = b + sqrt(abar) (x_t - sqrt(abar) b) + sqrt(1 - abar) F, with b the pin base (or 0) and F
    # the network: EDM's c_skip / c_out for unit-variance data on the VP schedule. Why: without it, the demo
    # model's M0_hat at t = 20 was 2-4x farther from the truth than its own input x_t (it must rebuild the motion
    # through the U-Net at every t); with it, the input passes through where it is nearly clean.
    precondition: bool = False
    # > 0: that many rhythm channels on the motion's frame grid (core.features.rhythm) enter beside x_t
    rhythm_dim: int = 0
    motion_fps: float = 30.0        # time-in-seconds encodings align motion frames with audio frames
    audio_fps: float = AUDIO_FPS    # mel frames per second (16000 / 512)

    def __post_init__(self):
        self.channel_mults = tuple(int(m) for m in self.channel_mults)
        positive = ("n_features", "base_channels", "kernel_size", "time_embed_dim", "context_dim",
                    "n_heads", "ff_mult", "max_text_tokens")
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ModelConfigError(f"model config: {name} must be a positive integer, got {value!r}")
        for name in ("music_dim", "text_dim"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ModelConfigError(f"model config: {name} must be an integer >= 0 (0 = no such condition), "
                                       f"got {value!r}")
        if len(self.channel_mults) != 4:
            raise ModelConfigError(
                f"model config: channel_mults needs exactly 4 entries (3 encoder levels and the bottleneck, "
                f"i.e. 3 downsamplings), got {len(self.channel_mults)}: {self.channel_mults}")
        if any(m < 1 for m in self.channel_mults):
            raise ModelConfigError(f"model config: channel_mults must all be >= 1, got {self.channel_mults}")
        if self.kernel_size % 2 == 0:
            raise ModelConfigError(f"model config: kernel_size must be odd so convolutions keep the length, "
                                   f"got {self.kernel_size}")
        for width in self.level_channels:
            if width % self.n_heads:
                raise ModelConfigError(f"model config: level width {width} (base_channels x channel_mults) "
                                       f"is not divisible by n_heads={self.n_heads}")
        if self.prediction not in ("eps", "x0"):
            raise ModelConfigError(f"model config: prediction must be 'eps' or 'x0', got {self.prediction!r}")
        if self.prediction == "x0" and self.eps_skip:
            raise ModelConfigError("model config: eps_skip refines a noise prediction; with prediction 'x0' "
                                   "switch it off")
        if self.pin_interp and not self.pin_input:
            raise ModelConfigError("model config: pin_interp needs pin_input: true")
        if self.pin_base not in PIN_BASES:
            raise ModelConfigError(f"model config: pin_base must be one of {', '.join(PIN_BASES)}, got {self.pin_base!r}")
        if self.pin_base != "none" and not (self.pin_input and self.prediction == "x0"):
            raise ModelConfigError("model config: pin_base needs pin_input: true and prediction 'x0' (the base is an "
                                   "interpolation of the pins, added to the estimate of the clean motion)")
        if self.precondition and self.prediction != "x0":
            raise ModelConfigError("model config: precondition applies to prediction 'x0' (the skip mixes x_t into "
                                   "the estimate of the clean motion)")
        r = self.rhythm_dim
        if isinstance(r, bool) or not isinstance(r, int) or r < 0:
            raise ModelConfigError(f"model config: rhythm_dim must be an integer >= 0 (0 = no rhythm input), got {r!r}")
        if r and not self.music_dim:
            raise ModelConfigError("model config: rhythm_dim needs music conditioning (music_dim > 0): the rhythm "
                                   "channels are dropped together with the music")
        if not (isinstance(self.music_band_s, (int, float)) and not isinstance(self.music_band_s, bool)
                and 0.0 <= float(self.music_band_s) < float("inf")):
            raise ModelConfigError(f"model config: music_band_s must be a number of seconds >= 0, "
                                   f"got {self.music_band_s!r}")
        if not 0.0 <= float(self.dropout) < 1.0:
            raise ModelConfigError(f"model config: dropout must be in [0, 1), got {self.dropout}")
        for name in ("motion_fps", "audio_fps"):
            if not float(getattr(self, name)) > 0:
                raise ModelConfigError(f"model config: {name} must be > 0, got {getattr(self, name)!r}")

    @property
    def level_channels(self) -> tuple[int, ...]:
        """Widths of the levels N, N/2, N/4 and the bottleneck N/8."""
        return tuple(self.base_channels * m for m in self.channel_mults)

    @property
    def conditional(self) -> bool:
        """False when the model has neither music nor text: its transformer blocks self-attend."""
        return self.music_dim > 0 or self.text_dim > 0

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["channel_mults"] = list(self.channel_mults)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> UNetConfig:
        if not isinstance(d, dict):
            raise ModelConfigError(f"model config must be a dict, got {type(d).__name__}")
        fields = {f.name: f for f in dataclasses.fields(cls)}
        d = dict(d)
        for key, off in REMOVED_OPTIONS.items():
            if key in d:
                value = d.pop(key)
                if isinstance(value, bool) is not isinstance(off, bool) or value != off:
                    raise ModelConfigError(
                        f"model config: {key} = {value!r}, but the option {key} was removed from MoFusion (only "
                        f"{off!r}, off, is still read); this model needs the version it was trained with")
        for key in d:
            if key not in fields:
                raise ModelConfigError(f"model config has an unknown key {key!r}; known keys: {', '.join(fields)}")
        for name, f in fields.items():
            required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
            if required and name not in d:
                raise ModelConfigError(f"model config lacks the required key {name!r}")
        return cls(**d)
