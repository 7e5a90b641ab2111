"""The settings of ``mofusion eval``: how motions are generated and measured, checked when made."""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

from core.evaluation.errors import EvaluationError
from core.evaluation.music_shuffle import SHUFFLES
from core.request_settings import RequestSettings


@dataclass
class EvalSettings:
    """How motions are generated and measured. Defaults are sized for a CPU; the paper uses K = 50 samples.

    ``max_frames``: items are cut to their first ``max_frames`` frames (None: the model's training window).
    ``mm_inputs`` items get ``mm_samples`` samples each for multimodality (0 turns it off).
    ``shuffle``: how the music is destroyed for the music-use test: ``"blocks"`` permutes blocks of
    ``shuffle_block_s`` seconds of mel frames; ``"shift"`` rolls the mel circularly by a random whole number
    of beats plus half a beat (never beat-aligned).
    ``sampling.plant_feet`` is off by default: the suite measures the network's own motion (its foot skating included); the
    app's foot cleanup is measured by ``bench/quality.py``.
    """

    # how every motion is sampled; item i is drawn with seed ``sampling.seed + i``
    sampling: RequestSettings = field(default_factory=lambda: RequestSettings(plant_feet=False))
    max_items: int | None = None
    max_frames: int | None = None
    min_frames: int = 48
    mm_samples: int = 5
    mm_inputs: int = 3
    inbetween_spacings: tuple[int, ...] = (15, 30)
    forecast_seed: int = 40
    shuffle: str = "blocks"
    shuffle_block_s: float = 0.5
    attention: bool = True
    attention_window_s: float = 0.05          # ±1.5 mel frames: about a quarter of the frames at 150 BPM
    device: str = "auto"
    threads: int | None = None

    def __post_init__(self):
        self.inbetween_spacings = tuple(int(s) for s in self.inbetween_spacings)
        if not isinstance(self.sampling, RequestSettings):
            raise EvaluationError(f"evaluation settings: sampling must be RequestSettings, got "
                                  f"{type(self.sampling).__name__}")
        checks = [
            (self.max_items is None or self.max_items >= 1, f"max items must be >= 1, got {self.max_items}"),
            (self.max_frames is None or self.max_frames >= 8, f"max frames must be >= 8, got {self.max_frames}"),
            (self.mm_samples >= 2 or self.mm_inputs == 0,
             f"multimodality needs at least 2 samples per input, got {self.mm_samples}"),
            (self.mm_inputs >= 0, f"multimodality inputs must be >= 0, got {self.mm_inputs}"),
            (all(s >= 2 for s in self.inbetween_spacings),
             f"keyframe spacings must be >= 2 frames, got {self.inbetween_spacings}"),
            (self.forecast_seed >= 1, f"forecasting needs >= 1 seed frame, got {self.forecast_seed}"),
            (self.shuffle in SHUFFLES, f"shuffle must be one of {', '.join(SHUFFLES)}, got {self.shuffle!r}"),
            (self.shuffle_block_s > 0, f"the shuffle block must be > 0 s, got {self.shuffle_block_s}"),
        ]
        for ok, message in checks:
            if not ok:
                raise EvaluationError(f"evaluation settings: {message}")

    def request(self, seed: int | None = None, candidates: int = 1) -> RequestSettings:
        """The sampling settings of one of the suite's requests (item ``i`` is drawn with seed ``seed + i``)."""
        return self.sampling.replaced(seed=int(self.sampling.seed if seed is None else seed),
                                      candidates=int(candidates))

    def to_dict(self) -> dict:
        """Flat, as the report reads it: the sampling fields (``guidance`` the music's) beside the protocol's."""
        d = {k: v for k, v in asdict(self).items() if k != "sampling"}
        s = self.sampling.to_dict()
        return {**s, "guidance": s["guidance_music"], **d}
