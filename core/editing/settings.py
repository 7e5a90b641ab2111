"""Generation settings: what the controls edit, what projects store; their ``sampling`` is what a job carries."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from core.names import ENFORCEMENTS, SAMPLERS  # noqa: F401  (the editor's menus read them here too)
from core.request_settings import RequestSettings

# the largest seed the editor offers and draws (the CLI takes up to core.limits.SEED): the controls' seed box is a
# Qt spin box, which holds 32-bit integers
MAX_SEED = 2**31 - 1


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
