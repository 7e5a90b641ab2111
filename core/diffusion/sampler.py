"""The masked, guided reverse-diffusion sampler: a generator that yields every step, for live previews.

``sample_stream`` validates the request at once (so a bad request fails in the caller, not in a worker
thread later), then returns a generator that yields a :class:`SampleStep` per solver step and returns the
:class:`SampleResult`. Closing the generator cancels the run; the model's train/eval mode is restored.

Randomness: each candidate has its own ``torch.Generator`` (on the CPU, so results do not depend on the
device), derived once from the request seed and the candidate index. Candidate ``k`` of seed ``s`` is
therefore the same whether it was drawn alone or in a batch of several.
"""
from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable, Generator
from dataclasses import dataclass

import numpy as np
import torch

from core import names as N
from core.character import Character
from core.constraints import Constraint
from core.foot_cleanup import FootPlanting
from core.limits import CANDIDATE_FRAMES, REQUEST_FRAMES
from core.motion_repr import Normalizer, features_to_positions, floor_offset, positions_to_features
from core.request_settings import RequestSettings

from .guidance import (
    GuidancePlan,
    GuidedDenoiser,
    plan_guidance,
    supports_cache,
    supports_capture,
    supports_pins,
    supports_rhythm,
)
from .propagation import Propagator
from .rigid import Rigidifier, validate_parents
from .schedule import NoiseSchedule
from .schedulers import make_scheduler, scheduler_step, start_from

MUSIC_DIM = 80
TEXT_DIM = 384
PRECISIONS = ("fp32", "bf16")     # of the network's forward pass (sample_stream's ``precision``)


@dataclass
class SampleRequest:
    """What to generate: the conditions, the pins and the warm start beside the request's ``settings`` (one
    :class:`core.request_settings.RequestSettings`, the value the editor and the CLI made). Of those: guidance
    weight 1.0 means plain conditioning on that modality (no extra pass);
    ``enforcement``: ``"replace_xt"`` replaces the sample's pinned entries by the forward-diffused known values
    before every step (paper Sec. 4.4); ``"replace_x0"`` replaces them in ``M0_hat`` before the solver step;
    ``"propagate"`` (the default) replaces them in ``M0_hat`` and carries the correction to the free frames,
    linearly between pins and fading out over ``fade_frames`` beyond them (see ``propagation.py``).
    ``impute_until`` is the fraction of steps that impose them; the final motion is always exact there.
    ``guide_until`` is the fraction of steps, from the noisiest, that run guidance's extra passes; the later ones
    run one pass with every condition on.
    ``warm_start`` (``(N, J, 3)`` world positions, or ``(candidates, N, J, 3)``) is noised to about
    ``warm_strength * T`` and only the steps from there on run (SDEdit).
    ``rigid_parents`` (the skeleton's parents) rebuilds every step's ``M0_hat`` and the result with one length
    per bone, keeping each bone's direction (``rigid.py``); frames with a pinned entry stay as pinned.
    ``plant_feet`` (:class:`core.foot_cleanup.FootPlanting`) holds each foot during its contacts in the result
    (two-bone IK; pinned entries stay exact); None leaves the motion as sampled.
    ``character`` (:class:`core.character.Character`) puts the result on one length per bone and on the floor
    (the pins' where there are whole-pose pins), so that a window seeded by another keeps its size and height.
    ``seam``: the first frames, pinned in ``constraint``, are the end of an earlier window of the same dance. The
    paper's masked reverse diffusion imposes them and the model harmonises the rest; the pin channel of a
    ``pin_input`` model does not read them. Read, they were continued with the model's own deviations amplified
    (the bundled model's bones grew 2-10 % a window, its pelvis rose or sank, and a 3-minute dance ended at five
    times its size); imposed only, a 180 s dance keeps its bones within 1 % and its pelvis within 3 cm
    (``bench/stability.py``). A user's own pins stay read: they are what the pin channel was trained on.
    ``rhythm`` ``(n_frames, R)``: the music's rhythm channels on the motion's frames (``core.features.rhythm``)
    for models that read them; guided and dropped together with ``music``.
    """

    n_frames: int
    music: np.ndarray | None = None
    text: tuple[np.ndarray, np.ndarray] | None = None
    settings: RequestSettings = RequestSettings()    # sampler, steps, guidance, seed, candidates, pins, ...
    constraint: Constraint | None = None
    fade_frames: int = N.DEFAULT_FADE_FRAMES
    warm_start: np.ndarray | None = None
    capture_attention: bool = False
    rigid_parents: tuple[int, ...] | None = None
    rhythm: np.ndarray | None = None
    plant_feet: FootPlanting | None = None
    tempo_lock: object | None = None     # core.diffusion.tempo_lock.TempoLock; run by Pipeline.stream
    # (N, J, 3) world positions, NaN outside the keys' span: the in-betweener's estimate where keys do not reach
    # the ends; run by Pipeline.stream (the diffusion alone first, then again from the two joined)
    inbetween: np.ndarray | None = None
    inbetween_by: str = ""               # what made ``inbetween`` (core.inbetweening.CHOICES)
    # the character (core.character): the result is put on its bones and floor before anything else sees it
    character: Character | None = None
    # the first ``seam`` frames continue an earlier window of the same dance (a long dance's overlap, a live
    # take's past): imposed like every pin, but not shown to the model's pin channel (see the docstring)
    seam: int = 0


class Deferred:
    """A value computed on first read: ``Deferred(fn)`` given for a :class:`SampleStep` preview."""

    __slots__ = ("fn",)

    def __init__(self, fn: Callable[[], object]):
        self.fn = fn


class _LazyField:
    """A dataclass field that accepts a :class:`Deferred` and resolves it once, when it is first read.

    The previews of a run that nobody looks at (``mofusion sample``, benchmarks) then cost nothing: each is a
    float64 un-normalisation and a conversion to world positions."""

    def __set_name__(self, owner, name):
        self._slot = "_lazy_" + name

    def __get__(self, obj, objtype=None):
        if obj is None:
            raise AttributeError(self._slot)      # tells dataclass the field has no default
        value = obj.__dict__[self._slot]
        if isinstance(value, Deferred):
            value = value.fn()
            obj.__dict__[self._slot] = value
        return value

    def __set__(self, obj, value):
        obj.__dict__[self._slot] = value


@dataclass
class SampleStep:
    index: int                 # 0-based step number
    total: int                 # steps this run takes
    t: int                     # diffusion timestep the step started from
    sample: torch.Tensor       # (B, C, N) x_t after the step (normalised features)
    preview: np.ndarray = _LazyField()   # (B, N, J, 3) float32 world positions of M0_hat, pinned entries substituted
    attention: object | None   # the model's AttentionCapture of the conditional pass, when asked for


@dataclass
class SampleResult:
    positions: np.ndarray      # (B, N, J, 3) float32 world positions
    features: np.ndarray       # (B, N, 3J) float32 un-normalised features
    n_steps: int
    seed: int
    # keys at both ends joined by a most likely in-between (core.inbetweening), the first candidate: what made it
    # ("in-betweener", "hermite", "linear"); "" otherwise
    inbetween_by: str = ""


# --- randomness ----------------------------------------------------------------------------------
def candidate_generators(seed: int, candidates: int) -> list[torch.Generator]:
    """One CPU generator per candidate, each seeded once from ``(seed, k)``."""
    gens = []
    for k in range(candidates):
        state = np.random.SeedSequence([int(seed), k]).generate_state(2, dtype=np.uint32)
        gens.append(torch.Generator(device="cpu").manual_seed(int(state[0]) << 32 | int(state[1])))
    return gens


def _randn(gens: list[torch.Generator], shape: tuple[int, ...], device) -> torch.Tensor:
    return torch.stack([torch.randn(shape, generator=g) for g in gens]).to(device)


# --- validation --------------------------------------------------------------------------------------
def _is_int(v) -> bool:
    return isinstance(v, (int, np.integer)) and not isinstance(v, bool)


def validate_request(request: SampleRequest, n_joints: int) -> None:
    """Raise ``ValueError`` naming the first bad field of ``request`` for a skeleton of ``n_joints``."""
    r = request
    if not _is_int(r.n_frames) or not 1 <= r.n_frames <= REQUEST_FRAMES:
        raise ValueError(f"SampleRequest.n_frames must be an integer from 1 to {REQUEST_FRAMES}, got {r.n_frames!r}")
    if not isinstance(r.settings, RequestSettings):      # checked when made: its fields are in range
        raise ValueError(f"SampleRequest.settings must be RequestSettings, got {type(r.settings).__name__}")
    if r.settings.candidates * r.n_frames > CANDIDATE_FRAMES:
        raise ValueError(f"SampleRequest asks for {r.settings.candidates} candidates x {r.n_frames} frames; the limit is "
                         f"{CANDIDATE_FRAMES:,} frames in all")
    if not _is_int(r.fade_frames) or r.fade_frames < 0:
        raise ValueError(f"SampleRequest.fade_frames must be a non-negative integer, got {r.fade_frames!r}")
    if r.music is not None:
        m = np.asarray(r.music)
        if m.ndim != 2 or m.shape[1] != MUSIC_DIM or m.shape[0] < 1:
            raise ValueError(f"SampleRequest.music must be a log-mel spectrogram (frames, {MUSIC_DIM}), "
                             f"got shape {m.shape}")
        if not np.isfinite(m).all():
            raise ValueError("SampleRequest.music contains NaN or infinite values")
    if r.tempo_lock is not None:
        raise ValueError("a tempo-locked request runs through Pipeline.stream, which generates it at the reference "
                         "tempo; the sampler alone cannot")
    if r.plant_feet is not None and not isinstance(r.plant_feet, FootPlanting):
        raise ValueError(f"SampleRequest.plant_feet must be a FootPlanting or None, got {type(r.plant_feet).__name__}")
    if r.rhythm is not None:
        rh = np.asarray(r.rhythm)
        if rh.ndim != 2 or rh.shape[0] != r.n_frames or rh.shape[1] < 1:
            raise ValueError(f"SampleRequest.rhythm must be (n_frames={r.n_frames}, channels), got shape {rh.shape}")
        if not np.isfinite(rh).all():
            raise ValueError("SampleRequest.rhythm contains NaN or infinite values")
    if r.text is not None:
        if not isinstance(r.text, (tuple, list)) or len(r.text) != 2:
            raise ValueError("SampleRequest.text must be a pair (embeddings (Lt, 384), mask (Lt,) bool)")
        emb, mask = np.asarray(r.text[0]), np.asarray(r.text[1])
        if emb.ndim != 2 or emb.shape[1] != TEXT_DIM or emb.shape[0] < 1:
            raise ValueError(f"SampleRequest.text embeddings must be (tokens, {TEXT_DIM}), got shape {emb.shape}")
        if mask.shape != (emb.shape[0],):
            raise ValueError(f"SampleRequest.text mask must be ({emb.shape[0]},) bool, got shape {mask.shape}")
        if not mask.astype(bool).any():
            raise ValueError("SampleRequest.text mask marks no real token")
        if not np.isfinite(emb).all():
            raise ValueError("SampleRequest.text embeddings contain NaN or infinite values")
    shape = (r.n_frames, n_joints)
    if r.rigid_parents is not None:
        validate_parents(r.rigid_parents, n_joints)
    if not _is_int(r.seam) or not 0 <= r.seam <= r.n_frames:
        raise ValueError(f"SampleRequest.seam must be an integer in [0, n_frames = {r.n_frames}], got {r.seam!r}")
    if r.character is not None and len(r.character.parents) != n_joints:
        raise ValueError(f"SampleRequest.character has {len(r.character.parents)} joints but the model has {n_joints}")
    if r.constraint is not None:
        c = r.constraint
        if not isinstance(c, Constraint):
            raise ValueError(f"SampleRequest.constraint must be a Constraint, got {type(c).__name__}")
        if c.mask.shape != shape:
            raise ValueError(f"SampleRequest.constraint covers {c.mask.shape} (frames, joints) but the request "
                             f"asks for {shape}")
        if c.values.ndim == 4 and c.values.shape[0] not in (1, r.settings.candidates):
            raise ValueError(f"SampleRequest.constraint has values for {c.values.shape[0]} candidates, "
                             f"the request asks for {r.settings.candidates}")
    if r.warm_start is not None:
        w = np.asarray(r.warm_start)
        if w.shape[-3:] != (*shape, 3) or w.ndim not in (3, 4) or (w.ndim == 4 and w.shape[0] not in (1, r.settings.candidates)):
            raise ValueError(f"SampleRequest.warm_start must be world positions {(*shape, 3)} (or with a leading "
                             f"axis of {r.settings.candidates} candidates), got shape {w.shape}")
        if not np.isfinite(w).all():
            raise ValueError("SampleRequest.warm_start contains NaN or infinite values")


# --- helpers -------------------------------------------------------------------------------------
def _to_x(features: np.ndarray, normalizer: Normalizer, device) -> torch.Tensor:
    """Un-normalised ``(K, N, 3J)`` -> normalised channels-first ``(K, 3J, N)`` float32 on ``device``."""
    f = torch.as_tensor(np.ascontiguousarray(features, dtype=np.float32))
    return normalizer.normalize(f).transpose(1, 2).contiguous().to(device)


def _features(x: torch.Tensor, normalizer: Normalizer) -> np.ndarray:
    """Normalised channels-first ``(B, 3J, N)`` -> un-normalised ``(B, N, 3J)`` float64 numpy."""
    f = x.detach().to("cpu", torch.float32).transpose(1, 2).numpy().astype(np.float64)
    return f * normalizer.std.astype(np.float64) + normalizer.mean.astype(np.float64)


@dataclass
class _Known:
    features: np.ndarray        # (K, N, 3J) float64, K = 1 or candidates
    fmask: np.ndarray           # (N, 3J) bool
    x0: torch.Tensor            # (K, C, N) normalised
    xmask: torch.Tensor         # (1, C, N) bool
    spread: Propagator | None   # set for the "propagate" enforcement

    def substitute(self, feats: np.ndarray, spread: bool = True) -> np.ndarray:
        """The known values at the pins (exact, float64); with ``spread``, their correction carried around
        (``spread=False`` where the step already carried it, as ``propagate`` does while it imposes)."""
        if spread and self.spread is not None:
            feats = feats + self.spread.spread(np.where(self.fmask, self.features - feats, 0.0))
        return np.where(self.fmask, self.features, feats)


def _positions(feats: np.ndarray) -> np.ndarray:
    return features_to_positions(feats).astype(np.float32)


def _preview(x0_hat, x_t, t, eps, schedule: NoiseSchedule, normalizer: Normalizer, known: _Known | None,
             spread: bool, offset: np.ndarray | None) -> np.ndarray:
    """A step's preview: world positions of ``M0_hat`` (computed from ``x_t`` and ``eps`` when the step had no
    reason to), pins substituted, moved back on the floor."""
    if x0_hat is None:
        with torch.no_grad():
            x0_hat = schedule.predict_x0(x_t, t, eps)
    feats = _features(x0_hat, normalizer)
    if known is not None:
        feats = known.substitute(feats, spread=spread)
    return _positions(_moved(feats, offset))


def _rigidifier(r: SampleRequest) -> Rigidifier | None:
    if r.rigid_parents is None:
        return None
    pinned_any = reference = None
    c = r.constraint
    if c is not None and c.any:
        pinned_any, full = c.mask.any(axis=1), c.mask.all(axis=1)
        if full.any():
            values = c.values if c.values.ndim == 4 else c.values[None]
            reference = values[:, full]
    return Rigidifier(r.rigid_parents, r.n_frames, pinned_any, reference)


def _rigid_x(x: torch.Tensor, rigid: Rigidifier, normalizer: Normalizer) -> torch.Tensor:
    """Normalised channels-first ``(B, 3J, N)`` -> the same on rigid bones (computed in float64)."""
    pos = features_to_positions(normalizer.denormalize(x.transpose(1, 2).double()))
    return normalizer.normalize(positions_to_features(rigid(pos))).transpose(1, 2).to(x.dtype).contiguous()


def _rigid_features(feats: np.ndarray, rigid: Rigidifier) -> np.ndarray:
    pos = rigid(torch.as_tensor(features_to_positions(np.asarray(feats, np.float64))))
    return positions_to_features(pos).numpy()


# --- the sampler ---------------------------------------------------------------------------------
def check_precision(precision: str) -> str:
    if precision not in PRECISIONS:
        raise ValueError(f"precision {precision!r} is unknown; choose one of {', '.join(PRECISIONS)}")
    return precision


def sample_stream(model, schedule: NoiseSchedule, normalizer: Normalizer, request: SampleRequest,
                  device="cpu", precision: str = "fp32") -> Generator[SampleStep, None, SampleResult]:
    """Validate ``request`` now and return the step generator (see the module docstring).

    ``precision="bf16"`` runs the network under bfloat16 autocast (its noise paths stay float32); the solver,
    pins and previews stay float32/float64. An explicit option: results differ from float32 by bf16 rounding,
    and it is faster only on CPUs with bf16 matrix units (AMX, AVX512-BF16; ``core.device.cpu_bf16_fast``)."""
    if normalizer.n_features % 3:
        raise ValueError(f"the normaliser has {normalizer.n_features} features, not a multiple of 3 (x, y, z per joint)")
    validate_request(request, normalizer.n_features // 3)
    check_precision(precision)
    offset = horizontal_offset(request)
    if offset is None:
        return _stream(model, schedule, normalizer, request, torch.device(device), precision=precision)
    shifted = dataclasses.replace(
        request,
        constraint=None if request.constraint is None else request.constraint.translated(-offset),
        warm_start=None if request.warm_start is None else np.asarray(request.warm_start, np.float64) - _expand(offset, request.warm_start))
    return _stream(model, schedule, normalizer, shifted, torch.device(device), offset, precision=precision)


def horizontal_offset(request: SampleRequest) -> np.ndarray | None:
    """Where the given motion stands on the floor: the root's x/z at the first frame whose root is pinned (or
    of the warm start). The model was trained on crops starting near x = z = 0 and motion is the same
    anywhere on the floor, so the request is solved there and moved back; ``(3,)`` or ``(K, 3)``."""
    c = request.constraint
    if c is not None and c.any and c.mask[:, 0].any():
        first = int(np.argmax(c.mask[:, 0]))
        root = np.asarray(c.values, np.float64)[..., first, 0, :]
    elif request.warm_start is not None:
        root = np.asarray(request.warm_start, np.float64)[..., 0, 0, :]
    else:
        return None
    return floor_offset(root)             # height stays: the floor is at y = 0 for every crop


def _expand(offset: np.ndarray, like) -> np.ndarray:
    """``(3,)`` or ``(K, 3)`` -> broadcastable against ``(..., N, J, 3)`` positions."""
    like = np.asarray(like)
    return offset if offset.ndim == 1 else offset.reshape(offset.shape[0], *([1] * (like.ndim - 2)), 3)


def _moved(feats: np.ndarray, offset: np.ndarray | None) -> np.ndarray:
    """Features moved on the floor by ``offset`` (root slot only; the relative slots are unchanged), float64."""
    if offset is None:
        return feats
    out = np.array(feats, dtype=np.float64, copy=True)
    out[..., :3] += offset if offset.ndim == 1 else offset[:, None, :]
    return out


def _stream(model, schedule, normalizer, r: SampleRequest, device, offset: np.ndarray | None = None,
            precision: str = "fp32") -> Generator[SampleStep, None, SampleResult]:
    b, n, c = r.settings.candidates, r.n_frames, normalizer.n_features
    gens = candidate_generators(r.settings.seed, b)

    music = None
    if r.music is not None:
        music = torch.as_tensor(np.asarray(r.music, dtype=np.float32), device=device)[None].expand(b, -1, -1)
    text = text_mask = None
    if r.text is not None:
        text = torch.as_tensor(np.asarray(r.text[0], dtype=np.float32), device=device)[None].expand(b, -1, -1)
        text_mask = torch.as_tensor(np.asarray(r.text[1], dtype=bool), device=device)[None].expand(b, -1)
    plan: GuidancePlan = plan_guidance(music is not None, text is not None, r.settings.guidance_music, r.settings.guidance_text)
    capture = bool(r.capture_attention) and supports_capture(model)

    known = None
    if r.constraint is not None and r.constraint.any:
        feats = r.constraint.features()
        feats = feats[None] if feats.ndim == 2 else feats
        fmask = r.constraint.feature_mask()
        known = _Known(feats, fmask, _to_x(np.where(fmask, feats, normalizer.mean), normalizer, device),
                       torch.as_tensor(fmask.T[None].copy(), device=device),
                       Propagator.from_mask(fmask, r.fade_frames) if r.settings.enforcement == N.PROPAGATE else None)

    rigid = _rigidifier(r)
    scheduler = make_scheduler(r.settings.sampler, schedule, r.settings.steps, r.settings.eta)
    timesteps = scheduler.timesteps
    x = _randn(gens, (c, n), device)
    if r.warm_start is not None:
        # re-noised to about warm_strength * T: the steps at or below that noise level run (at least the last),
        # whatever the solver's spacing; with steps uniform in t it is the last ~warm_strength * steps of them
        t_warm = float(r.settings.warm_strength) * (schedule.T - 1)
        below = np.flatnonzero(np.asarray(timesteps) <= t_warm + 0.5)
        begin = int(below[0]) if below.size else len(timesteps) - 1
        start_from(scheduler, begin)
        timesteps = timesteps[begin:]
        w = np.asarray(r.warm_start, dtype=np.float64)
        x0_warm = _to_x(positions_to_features(w if w.ndim == 4 else w[None]), normalizer, device)
        x = schedule.q_sample(x0_warm.expand(b, -1, -1), int(timesteps[0]), x)
    else:
        start_from(scheduler, 0)
    n_run = len(timesteps)
    n_impose = math.ceil(float(r.settings.impute_until) * n_run) if known is not None else 0

    was_training = getattr(model, "training", None)
    if was_training:
        model.eval()
    cache = {} if supports_cache(model) else None      # the context is projected once per run
    pin_kw = {}
    if known is not None and supports_pins(model):      # the model reads the pins as well as having them imposed
        xmask = known.xmask.expand(known.x0.shape[0], -1, -1)
        if r.seam:                                      # but not a seam (see SampleRequest)
            xmask = xmask.clone()
            xmask[..., :r.seam] = False
        if bool(xmask.any()):
            pin_kw = {"pin_values": torch.where(xmask, known.x0, 0.0), "pin_mask": xmask}
    rhythm = None
    if r.rhythm is not None and music is not None and supports_rhythm(model):
        rhythm = torch.as_tensor(np.asarray(r.rhythm, dtype=np.float32), device=device)[None]
    denoiser = GuidedDenoiser(model, plan, b, music, text, text_mask, capture, cache, device=device, rhythm=rhythm,
                              **pin_kw)
    # after the guided steps, one pass with every condition on (a cache of its own: its batch is smaller)
    n_guided = math.ceil(float(r.settings.guide_until) * n_run) if plan.n_passes > 1 else n_run
    plain = denoiser
    if n_guided < n_run:
        plain = GuidedDenoiser(model, plan_guidance(music is not None, text is not None), b, music, text, text_mask,
                               capture, {} if cache is not None else None, device=device, rhythm=rhythm, **pin_kw)
    bf16 = precision == "bf16"
    every = int(r.settings.full_pass_every)

    def full_pass(i: int) -> bool:
        """Steps 0, k, 2k, ... and the last run the whole network, the others reuse its coarse levels
        (``full_pass_every``). The last step makes the dance the user gets: its contacts and its detail come from
        a whole pass (bench/reports/ab/full_pass.md: the feet skated less so)."""
        return every <= 1 or i % every == 0 or i == n_run - 1

    try:
        for i, t in enumerate(timesteps):
            t_int = int(t)
            tb = torch.full((b,), t_int, dtype=torch.long, device=device)
            with torch.no_grad():
                impose = i < n_impose
                if impose and r.settings.enforcement == "replace_xt":
                    x_known = schedule.q_sample(known.x0.expand(b, -1, -1), tb, _randn(gens, (c, n), device))
                    x = torch.where(known.xmask, x_known, x)
                with torch.autocast(device.type, dtype=torch.bfloat16, enabled=bf16):
                    eps, attention = (denoiser if i < n_guided else plain)(x, tb, reuse_deep=not full_pass(i))
                if bf16:
                    eps = eps.float()
                x0_hat = None                   # M0_hat; without pins or rigid bones only the preview needs it
                changed = rigid is not None or (impose and r.settings.enforcement in (N.REPLACE_X0, N.PROPAGATE))
                if changed:
                    x0_hat = schedule.predict_x0(x, tb, eps)
                if rigid is not None:
                    x0_hat = _rigid_x(x0_hat, rigid, normalizer)
                if impose and r.settings.enforcement == "replace_x0":
                    x0_hat = torch.where(known.xmask, known.x0.expand(b, -1, -1), x0_hat)
                elif impose and r.settings.enforcement == N.PROPAGATE:
                    resid = torch.where(known.xmask, known.x0.expand(b, -1, -1) - x0_hat, 0.0)
                    x0_hat = torch.where(known.xmask, known.x0.expand(b, -1, -1),
                                         x0_hat + known.spread.spread_torch(resid))
                if changed:
                    eps = schedule.eps_from_x0(x, tb, x0_hat)
                x_t = x
                x = scheduler_step(scheduler, eps, t, x, r.settings.eta, gens)
            preview = Deferred(functools.partial(_preview, x0_hat, x_t, tb, eps, schedule, normalizer, known,
                                                 not impose, offset))
            yield SampleStep(i, n_run, t_int, x.detach().clone(), preview, attention)
    finally:
        if was_training:
            model.train()

    feats = _features(x, normalizer)
    if known is not None:
        feats = known.substitute(feats)   # exact pins: the known features, converted in float64
    if rigid is not None:
        feats = _rigid_features(feats, rigid)    # frames with pins are left as they are
    feats = _moved(feats, offset)
    feats = np.broadcast_to(feats, (b, n, c))
    positions = _positions(feats)
    if r.character is not None:
        positions = on_character(positions, r.character, r.constraint, r.seam)
        feats = positions_to_features(positions.astype(np.float64))
    if r.plant_feet is not None:
        positions = planted(positions, r.plant_feet, r.constraint)
        feats = positions_to_features(positions.astype(np.float64))
    return SampleResult(positions=positions, features=feats.astype(np.float32), n_steps=n_run, seed=int(r.settings.seed))


def on_character(positions: np.ndarray, character: Character, constraint: Constraint | None,
                 seam: int = 0) -> np.ndarray:
    """The result on the character's bones and floor; the pinned entries (exact in ``positions``) stay as they are."""
    pinned = constraint.mask if constraint is not None and constraint.any else None
    return character.put_on(positions, pinned, seam).astype(np.float32)


def planted(positions: np.ndarray, planting: FootPlanting, constraint: Constraint | None) -> np.ndarray:
    """The result's feet held during their contacts, the constraint's pinned entries exactly as they were."""
    pinned = constraint.mask if constraint is not None and constraint.any else None
    return planting(positions, pinned).astype(np.float32)


def sample(model, schedule: NoiseSchedule, normalizer: Normalizer, request: SampleRequest, device="cpu",
           progress: Callable[[SampleStep], None] | None = None, precision: str = "fp32") -> SampleResult:
    """Run :func:`sample_stream` to the end, calling ``progress(step)`` after every step."""
    gen = sample_stream(model, schedule, normalizer, request, device, precision)
    try:
        while True:
            step = next(gen)
            if progress is not None:
                progress(step)
    except StopIteration as stop:
        return stop.value
    finally:
        gen.close()
