"""The sampling settings of a generation request: one type, its defaults and choices from :mod:`core.names`.

:class:`RequestSettings` is the one value of a request's settings: the editor's controls hold one (in
``GenerationSettings``), the GUI's job carries it, ``Pipeline.request`` takes it and the sampler's
``SampleRequest`` holds it; the CLI's options, ``mofusion eval``'s generation and the dance checks' become one.
Each field declares its range or choices, its option and its control once (:class:`Setting`):
``check_settings`` (the one check of these fields), :func:`add_options` (the CLI's options) and the editor's
controls are read off those declarations. Importable without torch or numpy.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Callable
from dataclasses import dataclass, field

from core import limits as L
from core import names as N


class RequestError(ValueError):
    """A generation setting out of its range or not among its choices."""


def _whole(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def _real(v) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


@dataclass(frozen=True)
class Setting:
    """How one :class:`RequestSettings` field is checked, offered and shown: declared once, beside the field.

    A number has its range (``low``, ``high``; ``low_open`` excludes ``low``; ``whole`` for integers), a name
    its ``choices``; a switch has neither. ``flag`` is its ``mofusion sample`` option (a switch's turns it on,
    ``off_flag`` off; a switch with both is left to the pipeline when neither is given), ``label`` and ``step``
    its control in the editor,
    ``help`` the option's help and the control's tooltip."""

    help: str
    label: str
    flag: str | None
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    whole: bool = False
    choices: tuple[str, ...] | None = None
    step: float = 1.0
    off_flag: str | None = None      # a switch's option that turns it off (``--no-plant-feet``)

    @property
    def kind(self) -> str:
        """``"choice"``, ``"whole"``, ``"number"`` or ``"switch"``."""
        if self.choices is not None:
            return "choice"
        if self.low is None:
            return "switch"
        return "whole" if self.whole else "number"

    def check(self, value, what: str, fail: Callable[[str], Exception]) -> None:
        """Raise ``fail(message)`` when ``value`` is out of this setting's range; ``what`` names it."""
        kind = self.kind
        if kind == "choice":
            if value not in self.choices:
                raise fail(f"unknown {what} {value!r}; choose one of {', '.join(self.choices)}")
        elif kind == "whole":
            if not _whole(value) or not self.low <= value <= self.high:
                raise fail(f"{what} must be a whole number from {self.low} to {self.high}, got {value!r}")
        elif kind == "number":
            ok = _real(value) and math.isfinite(value) and \
                (value > self.low if self.low_open else value >= self.low) and value <= self.high
            if not ok:
                shown = f"{value:g}" if _real(value) else repr(value)
                raise fail(f"{what} must be {'more than' if self.low_open else 'at least'} {self.low:g} and at "
                           f"most {self.high:g}, got {shown}")
        elif not isinstance(value, bool):
            raise fail(f"{what} must be True or False, got {value!r}")


def _setting(default, **declared):
    return field(default=default, metadata={"setting": Setting(**declared)})


@dataclass(frozen=True)
class RequestSettings:
    """How a request is sampled (what it is conditioned on, its length, pins and warm start travel beside).

    ``rigid`` rebuilds the motion with one length per bone, ``plant_feet`` holds each foot during its
    contacts, ``tempo_lock`` generates at the style's reference tempo and warps the dance onto the song: the
    pipeline turns these into the sampler's objects for its model. ``warm_strength`` counts only for a
    request with a warm start. Each field declares its range or choices, its option and its control
    (:class:`Setting`); :data:`SETTINGS` reads them."""

    sampler: str = _setting(N.DEFAULT_SAMPLER, choices=N.SAMPLERS, flag="--sampler", label="Solver",
                            help="dpmpp and unipc need the fewest steps; ddpm is the paper's ancestral sampler")
    steps: int = _setting(N.DEFAULT_STEPS, low=1, high=L.STEPS, whole=True, flag="--steps", label="steps",
                          help="denoising steps")
    eta: float = _setting(N.DEFAULT_ETA, low=0.0, high=1.0, flag="--eta", label="eta", step=0.1,
                          help="DDIM stochasticity (0: the deterministic ODE sampler)")
    guidance_music: float = _setting(
        N.DEFAULT_GUIDANCE_MUSIC, low=0.0, high=L.GUIDANCE, flag="--guidance", label="music", step=0.25,
        help="classifier-free guidance on the music; 1 = plain conditioning, more = stronger")
    guidance_text: float = _setting(
        N.DEFAULT_GUIDANCE_TEXT, low=0.0, high=L.GUIDANCE, flag="--text-guidance", label="text", step=0.25,
        help="classifier-free guidance on the text; 1 = plain conditioning, more = stronger")
    guide_until: float = _setting(
        N.DEFAULT_GUIDE_UNTIL, low=0.0, high=1.0, flag="--guide-until", label="guide until", step=0.05,
        help="fraction of the steps, from the noisiest, that run guidance's extra pass; the later steps run one "
             "pass with every condition on (the steps that refine detail)")
    full_pass_every: int = _setting(
        N.DEFAULT_FULL_PASS_EVERY, low=1, high=L.STEPS, whole=True, flag="--full-pass-every",
        label="full pass every",
        help="the whole network runs every this many steps and at the last; the steps between run its finest level "
             "on the coarse levels' features of the last whole pass (DeepCache), faster, the feet and the style "
             "heard in the music a little worse; the attention heatmap shows the whole passes (1 = every step)")
    seed: int = _setting(N.DEFAULT_SEED, low=0, high=L.SEED, whole=True, flag="--seed", label="Seed",
                         help="the random seed (the same seed and settings give the same dance)")
    candidates: int = _setting(N.DEFAULT_CANDIDATES, low=1, high=L.CANDIDATES, whole=True, flag="--candidates",
                               label="Candidates", help="how many variations to draw at once")
    enforcement: str = _setting(
        N.DEFAULT_ENFORCEMENT, choices=N.ENFORCEMENTS, flag="--enforcement", label="Enforce",
        help=f"how pins are imposed: {N.PROPAGATE}: pins replace the predicted clean motion and their correction "
             f"is spread to the free frames (no jump next to a pin); {N.REPLACE_XT}: pinned frames are "
             f"forward-diffused into x_t every step (paper Sec. 4.4); {N.REPLACE_X0}: they replace the predicted "
             "clean motion")
    impute_until: float = _setting(
        N.DEFAULT_IMPUTE_UNTIL, low=0.0, high=1.0, flag="--impute-until", label="Impute until", step=0.05,
        help="fraction of the steps that impose the pins; the result is exact there anyway")
    warm_strength: float = _setting(
        N.DEFAULT_WARM_STRENGTH, low=0.0, high=1.0, low_open=True, flag="--strength", label="strength",
        step=0.05, help="warm start: the fraction of the schedule re-noised (small keeps more of the motion)")
    inbetween_strength: float = _setting(
        N.DEFAULT_INBETWEEN_STRENGTH, low=0.0, high=1.0, low_open=True, flag="--inbetween-strength",
        label="texture", step=0.05,
        help="keys joined by a model with an in-betweener: the fraction of the schedule the diffusion re-noises "
             "the in-betweener's estimate to (small keeps the most likely in-between, 1 = the diffusion alone)")
    rigid: bool = _setting(N.DEFAULT_RIGID, flag="--rigid", label="Rigid bones",
                           help="rebuild the motion with one length per bone (directions kept); frames with a pin "
                                "stay exactly as pinned")
    plant_feet: bool = _setting(
        N.DEFAULT_PLANT_FEET, flag=None, off_flag="--no-plant-feet", label="Plant feet",
        help="hold each foot where it stands while it touches the floor (two-bone IK on the legs, faded in and "
             "out); pinned frames stay exactly as pinned")
    tempo_lock: bool = _setting(
        N.DEFAULT_TEMPO_LOCK, flag="--tempo-lock", off_flag="--no-tempo-lock", label="Tempo lock",
        help="generate at the style's reference tempo and warp the dance onto the song's beats (for a model that "
             "knows its styles' tempi, with music)")

    def __post_init__(self):
        check_settings(self, fields=self.field_names())

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def replaced(self, **changes) -> RequestSettings:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> RequestSettings:
        """The fields of ``d`` this type knows (a project's or a history entry's settings), defaults elsewhere."""
        return cls(**cls.split(d)[0])

    @classmethod
    def split(cls, options: dict) -> tuple[dict, dict]:
        """``options`` parted into ``(this type's fields, the rest)``."""
        names = set(cls.field_names())
        return ({k: v for k, v in options.items() if k in names},
                {k: v for k, v in options.items() if k not in names})


# every field's declaration, in the fields' order
SETTINGS: dict[str, Setting] = {f.name: f.metadata["setting"] for f in dataclasses.fields(RequestSettings)}
# the fields with a range or choices (the switches are only True or False)
CHECKED = tuple(name for name, s in SETTINGS.items() if s.kind != "switch")


def check_settings(values, label: Callable[[str], str] = str, fail: Callable[[str], Exception] = RequestError,
                   fields: tuple[str, ...] = CHECKED) -> None:
    """Raise ``fail(message)`` for the first of ``fields`` of ``values`` (an object with those attributes) out of
    its declared range; ``label(field)`` is the field's name in the message (an option, ``SampleRequest.steps``)."""
    for name in fields:
        SETTINGS[name].check(getattr(values, name), label(name), fail)


def add_options(parser, fields: tuple[str, ...] | None = None, helps: dict[str, str] | None = None) -> None:
    """Add the options of ``fields`` (default: all) to the argparse ``parser``, each with its declared flag,
    type, choices and default; ``helps`` overrides a help text. Each option's ``dest`` is its field's name."""
    defaults = RequestSettings()
    for name in fields or tuple(SETTINGS):
        s, default = SETTINGS[name], getattr(defaults, name)
        text = (helps or {}).get(name, s.help)
        if s.kind == "switch":
            if s.flag and s.off_flag:
                group = parser.add_mutually_exclusive_group()
                group.add_argument(s.flag, dest=name, action="store_true", default=None,
                                   help=f"{text} (default: {'on' if default else 'off'} where it applies)")
                group.add_argument(s.off_flag, dest=name, action="store_false", help=f"turn off: {s.label.lower()}")
            elif s.flag:
                parser.add_argument(s.flag, dest=name, action="store_true", default=default, help=text)
            else:
                parser.add_argument(s.off_flag, dest=name, action="store_false", default=default,
                                    help=f"turn off: {text}")
            continue
        kw = {"choices": s.choices} if s.kind == "choice" else {"type": int if s.kind == "whole" else float}
        parser.add_argument(s.flag, dest=name, default=default, help=f"{text} (default {default})", **kw)


def from_options(args, fail: Callable[[str], Exception] = RequestError,
                 base: RequestSettings | None = None) -> RequestSettings:
    """The settings the options of :func:`add_options` ask for (``base``'s, default the defaults, for the
    fields without an option); a bad one is ``fail(message)`` naming its option."""
    base = base or RequestSettings()
    values = {}
    for name, s in SETTINGS.items():
        v = getattr(args, name, None)
        values[name] = getattr(base, name) if v is None else v
        if v is not None:
            s.check(v, s.flag or s.off_flag, fail)
    return RequestSettings(**values)
