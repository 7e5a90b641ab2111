"""Generation settings: what the controls edit, what projects store and what becomes a ``SampleRequest``."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from core import names as N
from core.names import ENFORCEMENTS, SAMPLERS  # noqa: F401  (the editor's menus read them here too)
from core.request_settings import RequestSettings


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
    """The one copy of the generation settings; :meth:`request` is what ``Pipeline.request`` takes.

    The sampling fields and their defaults are :class:`core.request_settings.RequestSettings`' (from
    :mod:`core.names`); the rest are the editor's own."""

    text: str = ""
    style: str = ""                 # one of the checkpoint's styles, or "" (none); joined to the text prompt
    length_s: float = 8.0
    sampler: str = N.DEFAULT_SAMPLER
    steps: int = N.DEFAULT_STEPS
    guidance_music: float = N.DEFAULT_GUIDANCE_MUSIC
    guidance_text: float = N.DEFAULT_GUIDANCE_TEXT
    seed: int = N.DEFAULT_SEED
    candidates: int = N.DEFAULT_CANDIDATES
    enforcement: str = N.DEFAULT_ENFORCEMENT
    impute_until: float = N.DEFAULT_IMPUTE_UNTIL
    rigid: bool = N.DEFAULT_RIGID
    plant_feet: bool = N.DEFAULT_PLANT_FEET   # hold each foot during its contacts (core.foot_cleanup)
    tempo_lock: bool = N.DEFAULT_TEMPO_LOCK   # generate at the style's reference tempo (models with tempi)
    live_resample: bool = True
    regenerate_all: bool = False    # a pin edit redraws the whole dance instead of the windows it touches
    snap_to_beats: bool = False     # keyframes land on the nearest music beat
    warm_start: bool = False
    warm_strength: float = N.DEFAULT_WARM_STRENGTH

    def __post_init__(self):
        if not self.length_s > 0:
            raise ValueError(f"the length must be a positive number of seconds, got {self.length_s}")
        self.request()      # the sampling fields, checked as every request's are

    @property
    def prompt(self) -> str:
        """The text the model is conditioned on: the style, then the free text."""
        return ", ".join(t for t in (self.style.strip(), self.text.strip()) if t)

    def request(self) -> RequestSettings:
        """The sampling settings of a request (the warm strength included: it counts only with a warm start)."""
        return RequestSettings(
            sampler=self.sampler, steps=int(self.steps), guidance_music=float(self.guidance_music),
            guidance_text=float(self.guidance_text), seed=int(self.seed), candidates=int(self.candidates),
            enforcement=self.enforcement, impute_until=float(self.impute_until),
            warm_strength=float(self.warm_strength), rigid=bool(self.rigid), plant_feet=bool(self.plant_feet),
            tempo_lock=bool(self.tempo_lock))

    def request_settings(self) -> dict:
        """:meth:`request` as ``Pipeline.request``'s keyword options (without the warm strength, which the
        worker passes with a warm start only)."""
        d = self.request().to_dict()
        d.pop("warm_strength")
        return d

    def replaced(self, **changes) -> GenerationSettings:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> GenerationSettings:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in dict(d).items() if k in names})
