"""Generation settings: what the controls edit, what projects store; their ``sampling`` is what a job carries."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from core.names import ENFORCEMENTS, SAMPLERS  # noqa: F401  (the editor's menus read them here too)
from core.request_settings import RequestSettings


def styles_of(config: dict) -> tuple[str, ...]:
    """Style prompts a checkpoint was trained with (``config["conditioning"]["styles"]``), else ``()``."""
    styles = ((config or {}).get("conditioning") or {}).get("styles") or ()
    if isinstance(styles, dict):
        styles = list(styles)
    return tuple(str(s) for s in styles if isinstance(s, str) and s.strip())


def style_of(config: dict, text: str | None) -> str | None:
    """The training style a prompt names (the style menu's prompts, e.g. "a waltz", or the style's name as a
    word), or None; only a style whose tempo the checkpoint knows (``config["conditioning"]["style_tempo"]``).
    ``core.pipeline.Pipeline.style_of`` is this, for the pipeline's checkpoint."""
    cond = (config or {}).get("conditioning") or {}
    tempi = cond.get("style_tempo") or {}
    styles = cond.get("styles") or {}
    words = (text or "").lower()
    for style, prompt in (styles.items() if isinstance(styles, dict) else ()):
        if style in tempi and (str(prompt).lower() in words or style.lower() in words.replace(",", " ").split()):
            return style
    return None


def tempo_lock_available(config: dict) -> bool:
    """Whether a checkpoint can generate tempo-locked: music conditioning and its styles' tempi."""
    cond = (config or {}).get("conditioning") or {}
    return bool(cond.get("music")) and "all" in (cond.get("style_tempo") or {})


@dataclass(frozen=True)
class GenerationSettings:
    """The editor's settings: one :class:`core.request_settings.RequestSettings` (``sampling``, what the
    controls edit and every job carries as it is) and the editor's own fields beside it.

    A project stores them flat (:meth:`to_dict`, :meth:`from_dict`); :meth:`replaced` takes any field of
    either by name (``replaced(steps=4, length_s=10.0)``)."""

    sampling: RequestSettings = RequestSettings()
    text: str = ""
    style: str = ""                 # one of the checkpoint's styles, or "" (none); joined to the text prompt
    length_s: float = 8.0
    live_resample: bool = True
    regenerate_all: bool = False    # a pin edit redraws the whole dance instead of the windows it touches
    snap_to_beats: bool = False     # keyframes land on the nearest music beat
    warm_start: bool = False        # start from the motion shown, re-noised to ``sampling.warm_strength``

    def __post_init__(self):
        if not isinstance(self.sampling, RequestSettings):
            raise TypeError(f"sampling must be RequestSettings, got {type(self.sampling).__name__}")
        if not self.length_s > 0:
            raise ValueError(f"the length must be a positive number of seconds, got {self.length_s}")

    @property
    def prompt(self) -> str:
        """The text the model is conditioned on: the style, then the free text."""
        return ", ".join(t for t in (self.style.strip(), self.text.strip()) if t)

    def replaced(self, **changes) -> GenerationSettings:
        """A copy with ``changes``, each a field of :class:`RequestSettings` or of the editor's own; an unknown
        name is a ``TypeError``, a bad value the field's own error."""
        sampled, own = RequestSettings.split(changes)
        if sampled:
            own["sampling"] = self.sampling.replaced(**sampled)
        return dataclasses.replace(self, **own)

    def to_dict(self) -> dict:
        """Flat: the sampling fields beside the editor's (as projects and history entries store them)."""
        own = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "sampling"}
        return {**self.sampling.to_dict(), **own}

    @classmethod
    def from_dict(cls, d: dict) -> GenerationSettings:
        sampled, rest = RequestSettings.split(dict(d))
        names = {f.name for f in dataclasses.fields(cls)} - {"sampling"}
        return cls(sampling=RequestSettings(**sampled), **{k: v for k, v in rest.items() if k in names})
