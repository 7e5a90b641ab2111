"""The sampling settings of a generation request: one type, its defaults and choices from :mod:`core.names`.

:class:`RequestSettings` is what ``Pipeline.request`` takes, what the CLI's options and ``mofusion eval``'s
generation become, and what the editor's ``GenerationSettings`` hands over. ``check_settings`` is the one
check of these fields: the sampler runs it on a ``SampleRequest`` and the CLI on its options, each naming
the fields in its own words (``SampleRequest.steps``, ``--steps``). Importable without torch or numpy.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass

from core import limits as L
from core import names as N


class RequestError(ValueError):
    """A generation setting out of its range or not among its choices."""


def _whole(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


# the fields every request carries, as SampleRequest and RequestSettings both name them
CHECKED = ("sampler", "steps", "eta", "guidance_music", "guidance_text", "seed", "candidates", "enforcement",
           "impute_until", "warm_strength")


def check_settings(values, label: Callable[[str], str] = str, fail: Callable[[str], Exception] = RequestError,
                   fields: tuple[str, ...] = CHECKED) -> None:
    """Raise ``fail(message)`` for the first of ``fields`` of ``values`` (an object with those attributes) out of
    its range; ``label(field)`` is the field's name in the message (an option, ``SampleRequest.steps``, ...)."""

    def between(name: str, low: float, high: float, low_open: bool = False) -> None:
        v = getattr(values, name)
        ok = _real(v) and math.isfinite(v) and (v > low if low_open else v >= low) and v <= high
        if not ok:
            shown = f"{v:g}" if _real(v) else repr(v)
            raise fail(f"{label(name)} must be {'more than' if low_open else 'at least'} {low:g} and at most "
                       f"{high:g}, got {shown}")

    def whole(name: str, low: int, high: int) -> None:
        v = getattr(values, name)
        if not _whole(v) or not low <= v <= high:
            raise fail(f"{label(name)} must be a whole number from {low} to {high}, got {v!r}")

    def choice(name: str, choices: tuple[str, ...]) -> None:
        v = getattr(values, name)
        if v not in choices:
            raise fail(f"unknown {label(name)} {v!r}; choose one of {', '.join(choices)}")

    checks = {
        "sampler": lambda: choice("sampler", N.SAMPLERS),
        "steps": lambda: whole("steps", 1, L.STEPS),
        "eta": lambda: between("eta", 0.0, 1.0),
        "guidance_music": lambda: between("guidance_music", 0.0, L.GUIDANCE),
        "guidance_text": lambda: between("guidance_text", 0.0, L.GUIDANCE),
        "seed": lambda: whole("seed", 0, L.SEED),
        "candidates": lambda: whole("candidates", 1, L.CANDIDATES),
        "enforcement": lambda: choice("enforcement", N.ENFORCEMENTS),
        "impute_until": lambda: between("impute_until", 0.0, 1.0),
        "warm_strength": lambda: between("warm_strength", 0.0, 1.0, low_open=True),
    }
    for name in fields:
        checks[name]()


@dataclass(frozen=True)
class RequestSettings:
    """How a request is sampled (what it is conditioned on, its length, pins and warm start travel beside).

    ``rigid`` rebuilds the motion with one length per bone, ``plant_feet`` holds each foot during its
    contacts, ``tempo_lock`` generates at the style's reference tempo and warps the dance onto the song: the
    pipeline turns these into the sampler's objects for its model."""

    sampler: str = N.DEFAULT_SAMPLER
    steps: int = N.DEFAULT_STEPS
    eta: float = N.DEFAULT_ETA
    guidance_music: float = N.DEFAULT_GUIDANCE_MUSIC
    guidance_text: float = N.DEFAULT_GUIDANCE_TEXT
    seed: int = N.DEFAULT_SEED
    candidates: int = N.DEFAULT_CANDIDATES
    enforcement: str = N.DEFAULT_ENFORCEMENT
    impute_until: float = N.DEFAULT_IMPUTE_UNTIL
    warm_strength: float = N.DEFAULT_WARM_STRENGTH
    rigid: bool = N.DEFAULT_RIGID
    plant_feet: bool = N.DEFAULT_PLANT_FEET
    tempo_lock: bool = N.DEFAULT_TEMPO_LOCK

    def __post_init__(self):
        check_settings(self)
        for name in ("rigid", "plant_feet", "tempo_lock"):
            if not isinstance(getattr(self, name), bool):
                raise RequestError(f"{name} must be True or False, got {getattr(self, name)!r}")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def replaced(self, **changes) -> RequestSettings:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def split(cls, options: dict) -> tuple[dict, dict]:
        """``options`` parted into ``(this type's fields, the rest)``."""
        names = set(cls.field_names())
        return ({k: v for k, v in options.items() if k in names},
                {k: v for k, v in options.items() if k not in names})
