"""Generation settings: what the controls edit, what projects store and what becomes a ``SampleRequest``."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from core.diffusion.names import ENFORCEMENTS, SCHEDULERS

# the order the interface offers them in: the few-step solvers first
SAMPLERS = tuple(s for s in ("dpmpp", "unipc", "ddim", "ddpm") if s in SCHEDULERS) + tuple(
    s for s in SCHEDULERS if s not in ("dpmpp", "unipc", "ddim", "ddpm"))


def styles_of(config: dict) -> tuple[str, ...]:
    """Style prompts a checkpoint was trained with (``config["conditioning"]["styles"]``), else ``()``."""
    styles = ((config or {}).get("conditioning") or {}).get("styles") or ()
    if isinstance(styles, dict):
        styles = list(styles)
    return tuple(str(s) for s in styles if isinstance(s, str) and s.strip())


def tempo_lock_available(config: dict) -> bool:
    """Whether a checkpoint can generate tempo-locked: music conditioning and its styles' tempi."""
    cond = (config or {}).get("conditioning") or {}
    return bool(cond.get("music")) and "all" in (cond.get("style_tempo") or {})


@dataclass
class GenerationSettings:
    """The one copy of the generation settings; ``request_settings`` is what ``Pipeline.request`` takes."""

    text: str = ""
    style: str = ""                 # one of the checkpoint's styles, or "" (none); joined to the text prompt
    length_s: float = 8.0
    sampler: str = "dpmpp"
    steps: int = 20
    guidance_music: float = 2.5
    guidance_text: float = 2.5
    seed: int = 0
    candidates: int = 1
    enforcement: str = "propagate"
    impute_until: float = 1.0
    rigid: bool = False
    plant_feet: bool = True         # hold each foot during its contacts (core.foot_cleanup); pins stay exact
    tempo_lock: bool = False        # generate at the style's reference tempo, warped onto the song (models with tempi)
    live_resample: bool = True
    regenerate_all: bool = False    # a pin edit redraws the whole dance instead of the windows it touches
    snap_to_beats: bool = False     # keyframes land on the nearest music beat
    warm_start: bool = False
    warm_strength: float = 0.5

    def __post_init__(self):
        if self.sampler not in SAMPLERS:
            raise ValueError(f"unknown sampler {self.sampler!r}; choose one of {', '.join(SAMPLERS)}")
        if self.enforcement not in ENFORCEMENTS:
            raise ValueError(f"unknown enforcement {self.enforcement!r}; choose one of {', '.join(ENFORCEMENTS)}")
        if not self.length_s > 0:
            raise ValueError(f"the length must be a positive number of seconds, got {self.length_s}")
        if int(self.steps) < 1 or int(self.candidates) < 1 or int(self.seed) < 0:
            raise ValueError("steps and candidates must be at least 1 and the seed non-negative")

    @property
    def prompt(self) -> str:
        """The text the model is conditioned on: the style, then the free text."""
        return ", ".join(t for t in (self.style.strip(), self.text.strip()) if t)

    def request_settings(self) -> dict:
        return dict(sampler=self.sampler, steps=int(self.steps), guidance_music=float(self.guidance_music),
                    guidance_text=float(self.guidance_text), seed=int(self.seed), candidates=int(self.candidates),
                    enforcement=self.enforcement, impute_until=float(self.impute_until), rigid=bool(self.rigid),
                    plant_feet=bool(self.plant_feet), tempo_lock=bool(self.tempo_lock))

    def replaced(self, **changes) -> "GenerationSettings":
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "GenerationSettings":
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in dict(d).items() if k in names})
