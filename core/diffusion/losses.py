"""Training losses: the denoising term plus the paper's kinematic losses on ``M0_hat`` (Sec. 3.2).

All kinematic terms run on world joint positions in metres: ``M0_hat`` (normalised, channels first) is
denormalised with the checkpoint's :class:`Normalizer` and turned into positions with the differentiable
:func:`features_to_positions`. Each term is returned per sample ``(B,)`` so it can be weighted by that
sample's ``abar_t`` (``lambda_k(t) = abar_t``: the kinematic losses count where ``M_t`` still holds signal).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch

from core.motion_repr import Normalizer, features_to_positions
from core.skeleton import Skeleton

from .guidance import supports_pins, supports_rhythm
from .pin_masks import training_pin_mask
from .schedule import NoiseSchedule

_LENGTH_EPS = 1e-12   # keeps the gradient of a bone length finite when a predicted bone collapses to a point


@dataclass
class LossConfig:
    """Weights of the kinematic terms and the classifier-free condition dropout.

    ``foot_contact_height`` (m above the clip's lowest foot point) and ``foot_contact_speed`` (m per frame)
    decide where the ground-truth foot is planted, for the optional foot-sliding term.
    """

    lambda_s: float = 1.0      # eq. (4) has no weight on L_s; 1 is the paper. Its size in m^2 is arbitrary
    lambda_a: float = 1.0      # against L_da's, so a corpus may need more of it.
    lambda_m: float = 1.0
    lambda_f: float = 1.0
    lambda_v: float = 0.0      # velocity term (MDM's L_vel); 0 = off, the paper
    use_foot: bool = False
    p_drop_music: float = 0.1
    p_drop_text: float = 0.1
    p_pins: float = 0.0        # share of samples given a random pin mask (models with pin_input only)
    # x0 models: the root's three channels count this many times in L_da. The normaliser puts the root's path in
    # units of 0.7 m and the joints' offsets in 0.1 m, so at 1 a root metre weighs 49x less than a joint metre
    # (and the demo model's in-betweens erred most on the root: bench/reports/ab/inbetween_cause.md); 49 weighs
    # the metres alike.
    root_weight: float = 1.0
    foot_contact_height: float = 0.05
    foot_contact_speed: float = 0.01

    def __post_init__(self):
        for name in ("p_drop_music", "p_drop_text", "p_pins"):
            p = getattr(self, name)
            if not 0.0 <= p <= 1.0:
                raise ValueError(f"LossConfig.{name} is a probability and must lie in [0, 1], got {p}")
        for name in ("lambda_s", "lambda_a", "lambda_m", "lambda_f", "lambda_v", "foot_contact_height",
                     "foot_contact_speed", "root_weight"):
            if getattr(self, name) < 0:
                raise ValueError(f"LossConfig.{name} must be >= 0, got {getattr(self, name)}")

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> LossConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(d) - known
        if unknown:
            raise ValueError(f"loss configuration has unknown keys: {', '.join(sorted(unknown))}")
        return cls(**d)


# --- individual terms (each per sample, shape (B,)) ----------------------------------------------
def loss_denoise(eps: torch.Tensor, eps_hat: torch.Tensor) -> torch.Tensor:
    """``L_da``: mean squared error between the true and the predicted noise, per sample."""
    if eps.shape != eps_hat.shape:
        raise ValueError(f"predicted noise {tuple(eps_hat.shape)} does not match the noise {tuple(eps.shape)}")
    return (eps - eps_hat).pow(2).flatten(1).mean(1)


def bone_lengths(positions: torch.Tensor, skeleton: Skeleton) -> torch.Tensor:
    """``(B, N, J, 3)`` -> ``(B, N, n_bones)`` bone lengths in metres (differentiable)."""
    if positions.shape[-2] != skeleton.n_joints:
        raise ValueError(f"positions have {positions.shape[-2]} joints but skeleton {skeleton.name!r} "
                         f"has {skeleton.n_joints}")
    parent = [b[0] for b in skeleton.bones]
    child = [b[1] for b in skeleton.bones]
    d = positions[..., child, :] - positions[..., parent, :]
    return (d.pow(2).sum(-1) + _LENGTH_EPS).sqrt()


def loss_skeleton(positions: torch.Tensor, skeleton: Skeleton) -> torch.Tensor:
    """``L_s``, eq. (6): temporal variance of each bone length, averaged over the bones."""
    bl = bone_lengths(positions, skeleton)                       # (B, N, nb)
    return bl.var(dim=1, unbiased=False).mean(-1)


def loss_symmetry(positions: torch.Tensor, skeleton: Skeleton) -> torch.Tensor:
    """``L_a``: mean ``|BL(j1, j2) - BL(delta(j1), delta(j2))|`` over left/right bone pairs and frames."""
    pairs = skeleton.symmetric_bone_pairs
    if not pairs:
        raise ValueError(f"skeleton {skeleton.name!r} has no left/right bone pairs for the symmetry loss")
    bl = bone_lengths(positions, skeleton)
    left = bl[..., [p[0] for p in pairs]]
    right = bl[..., [p[1] for p in pairs]]
    return (left - right).abs().mean(dim=(1, 2))


def loss_reconstruction(positions_hat: torch.Tensor, positions: torch.Tensor) -> torch.Tensor:
    """``L_m``, eq. (7), in world joint positions (metres): mean squared error per sample."""
    if positions_hat.shape != positions.shape:
        raise ValueError(f"predicted positions {tuple(positions_hat.shape)} do not match the ground truth "
                         f"{tuple(positions.shape)}")
    return (positions_hat - positions).pow(2).flatten(1).mean(1)


def loss_velocity(positions_hat: torch.Tensor, positions: torch.Tensor) -> torch.Tensor:
    """``L_v``: mean squared error of the frame-to-frame joint velocities (metres per frame), per sample. A
    prediction that jitters around the right positions has the right ``L_m`` but the wrong velocities."""
    if positions.shape[1] < 2:
        return positions_hat.new_zeros(positions_hat.shape[0])
    v_hat = positions_hat[:, 1:] - positions_hat[:, :-1]
    v = positions[:, 1:] - positions[:, :-1]
    return (v_hat - v).pow(2).flatten(1).mean(1)


def foot_contacts(positions: torch.Tensor, skeleton: Skeleton, height: float = 0.05,
                  speed: float = 0.01) -> torch.Tensor:
    """``(B, N-1, n_feet)`` bool: the ground-truth foot is low (within ``height`` m of the clip's lowest foot
    point) and slow (horizontal speed below ``speed`` m per frame) between frames n and n+1."""
    feet = list(skeleton.foot_joints)
    if not feet:
        raise ValueError(f"skeleton {skeleton.name!r} names no foot joints for the foot-sliding loss")
    p = positions[..., feet, :]
    floor = p[..., 1].amin(dim=(1, 2), keepdim=True)
    low = (p[:, :-1, :, 1] - floor) < height
    vel = p[:, 1:, :, [0, 2]] - p[:, :-1, :, [0, 2]]
    slow = vel.norm(dim=-1) < speed
    return low & slow


def loss_foot(positions_hat: torch.Tensor, positions: torch.Tensor, skeleton: Skeleton,
              height: float = 0.05, speed: float = 0.01) -> torch.Tensor:
    """``L_f``: squared horizontal foot velocity (m per frame) of the prediction where the ground truth's foot
    is planted, averaged over the planted frames (0 for a sample with none)."""
    if positions.shape[1] < 2:
        return positions_hat.new_zeros(positions_hat.shape[0])
    contact = foot_contacts(positions, skeleton, height, speed).to(positions_hat.dtype)
    p = positions_hat[..., list(skeleton.foot_joints), :]
    v2 = (p[:, 1:, :, [0, 2]] - p[:, :-1, :, [0, 2]]).pow(2).sum(-1)
    return (v2 * contact).sum(dim=(1, 2)) / contact.sum(dim=(1, 2)).clamp(min=1.0)


# --- composition -------------------------------------------------------------------------------
def to_positions(x: torch.Tensor, normalizer: Normalizer) -> torch.Tensor:
    """Normalised channels-first features ``(B, 3J, N)`` -> world positions ``(B, N, J, 3)`` (differentiable)."""
    return features_to_positions(normalizer.denormalize(x.transpose(1, 2)))


def loss_breakdown(eps: torch.Tensor, eps_hat: torch.Tensor, x_t: torch.Tensor, t: torch.Tensor,
                   positions: torch.Tensor, schedule: NoiseSchedule, normalizer: Normalizer,
                   skeleton: Skeleton, cfg: LossConfig, prediction: str = "eps",
                   x0: torch.Tensor | None = None) -> dict[str, torch.Tensor]:
    """Per-sample terms ``(B,)``: ``da, s, a, m[, f][, v]``, ``weight`` (= abar_t), ``kinematic`` and ``total``.

    ``total = da + abar_t * (lambda_s s + lambda_a a + lambda_m m [+ lambda_f f] [+ lambda_v v])``; ``positions`` is the ground
    truth ``M0`` as world positions ``(B, N, J, 3)``. ``da`` is the paper's noise error for a model that
    predicts the noise (``prediction="eps"``) and the error of ``M0_hat`` itself, in normalised units, for one
    that predicts ``M0`` (``"x0"``, the simple objective of MDM and EDGE: every timestep weighted alike, where the
    noise error would weight small t by abar / (1 - abar), up to 10^4).
    """
    x0_hat = schedule.predict_x0(x_t, t, eps_hat)
    pos_hat = to_positions(x0_hat, normalizer)
    if prediction == "x0":
        target = schedule.predict_x0(x_t, t, eps) if x0 is None else x0
        if cfg.root_weight != 1.0:
            w = torch.ones(target.shape[1], 1, device=target.device, dtype=target.dtype)
            w[:3] = cfg.root_weight                       # features are (B, C, N): the root's x, y, z first
            da = ((target - x0_hat).pow(2) * w).flatten(1).mean(1)
        else:
            da = loss_denoise(target, x0_hat)
    elif prediction == "eps":
        da = loss_denoise(eps, eps_hat)
    else:
        raise ValueError(f"prediction must be 'eps' or 'x0', got {prediction!r}")
    terms = {
        "da": da,
        "s": loss_skeleton(pos_hat, skeleton),
        "a": loss_symmetry(pos_hat, skeleton),
        "m": loss_reconstruction(pos_hat, positions),
    }
    kin = cfg.lambda_s * terms["s"] + cfg.lambda_a * terms["a"] + cfg.lambda_m * terms["m"]
    if cfg.use_foot:
        terms["f"] = loss_foot(pos_hat, positions, skeleton, cfg.foot_contact_height, cfg.foot_contact_speed)
        kin = kin + cfg.lambda_f * terms["f"]
    if cfg.lambda_v:
        terms["v"] = loss_velocity(pos_hat, positions)
        kin = kin + cfg.lambda_v * terms["v"]
    weight = schedule.abar(t, terms["da"]).reshape(-1)
    terms["weight"] = weight
    terms["kinematic"] = kin
    terms["total"] = terms["da"] + weight * kin
    return terms


def _check_batch(batch: dict, normalizer: Normalizer) -> tuple[int, int]:
    if "motion" not in batch:
        raise ValueError("training batch lacks 'motion' (B, N, 3J) features")
    m = batch["motion"]
    if m.ndim != 3 or m.shape[-1] != normalizer.n_features:
        raise ValueError(f"batch 'motion' must be (B, N, {normalizer.n_features}) features, got {tuple(m.shape)}")
    b = m.shape[0]
    for key in ("has_music", "has_text"):
        v = batch.get(key)
        if v is not None and tuple(v.shape) != (b,):
            raise ValueError(f"batch {key!r} must be ({b},) bool, got {tuple(v.shape)}")
    if batch.get("music") is not None and (batch["music"].ndim != 3 or batch["music"].shape[0] != b):
        raise ValueError(f"batch 'music' must be (B={b}, La, 80), got {tuple(batch['music'].shape)}")
    if batch.get("text") is not None:
        if batch["text"].ndim != 3 or batch["text"].shape[0] != b:
            raise ValueError(f"batch 'text' must be (B={b}, Lt, 384), got {tuple(batch['text'].shape)}")
        mask = batch.get("text_mask")
        if mask is None or tuple(mask.shape) != tuple(batch["text"].shape[:2]):
            raise ValueError("batch 'text_mask' must be given with 'text', shaped (B, Lt) bool")
    return b, m.shape[1]


def _drop_flags(present, has, p: float, b: int, device, generator) -> torch.Tensor:
    """True where the condition is hidden: absent in the batch, missing for the sample, or dropped at random."""
    if present is None:
        return torch.ones(b, dtype=torch.bool, device=device)
    has = torch.ones(b, dtype=torch.bool) if has is None else torch.as_tensor(has, dtype=torch.bool).cpu()
    rand = torch.rand(b, generator=generator) < p
    return (~has | rand).to(device)


def training_loss(model, batch: dict, schedule: NoiseSchedule, normalizer: Normalizer, skeleton: Skeleton,
                  cfg: LossConfig, generator: torch.Generator | None = None, *, t: torch.Tensor | None = None,
                  noise: torch.Tensor | None = None) -> tuple[torch.Tensor, dict[str, float]]:
    """One training objective evaluation: ``(scalar loss, {term: batch mean})``.

    Draws ``t ~ U{0..T-1}``, the noise and the per-sample condition dropout from ``generator`` (on the CPU, so
    a seed reproduces the same draws on any device); ``t``/``noise`` may be given to fix them.
    """
    b, n = _check_batch(batch, normalizer)
    motion = batch["motion"]
    device = motion.device
    feats = motion.float()
    x0 = normalizer.normalize(feats).transpose(1, 2).contiguous()           # (B, C, N)
    if t is None:
        t = torch.randint(0, schedule.T, (b,), generator=generator)
    t = torch.as_tensor(t).long().to(device)
    if noise is None:
        noise = torch.randn(x0.shape, generator=generator).to(device)
    x_t = schedule.q_sample(x0, t, noise)
    music, text = batch.get("music"), batch.get("text")
    drop_music = _drop_flags(music, batch.get("has_music"), cfg.p_drop_music, b, device, generator)
    drop_text = _drop_flags(text, batch.get("has_text"), cfg.p_drop_text, b, device, generator)
    pins = {}
    pinned = None
    if supports_pins(model):
        pinned = training_pin_mask(b, x0.shape[1], n, cfg.p_pins, generator).to(device) if cfg.p_pins > 0 \
            else torch.zeros(x0.shape, dtype=torch.bool, device=device)
        pins = {"pin_values": torch.where(pinned, x0, 0.0), "pin_mask": pinned}
    elif cfg.p_pins > 0:
        raise ValueError("loss.p_pins > 0 needs a model with pin inputs: set model.pin_input to true")
    if supports_rhythm(model) and batch.get("rhythm") is not None:
        pins["rhythm"] = batch["rhythm"]            # hidden with the music where drop_music is set
    eps_hat = model(x_t, t, music=music, text=text, text_mask=batch.get("text_mask") if text is not None else None,
                    drop_music=drop_music if music is not None else None,
                    drop_text=drop_text if text is not None else None, **pins)
    net = getattr(model, "module", model)            # DistributedDataParallel wraps the network
    prediction = getattr(getattr(net, "cfg", None), "prediction", "eps")
    terms = loss_breakdown(noise, eps_hat, x_t, t, features_to_positions(feats), schedule, normalizer,
                           skeleton, cfg, prediction, x0=x0)
    loss = terms["total"].mean()
    report = {k: float(v.detach().mean()) for k, v in terms.items() if k != "total"}
    report["loss"] = float(loss.detach())
    report["drop_music"] = float(drop_music.float().mean())
    report["drop_text"] = float(drop_text.float().mean())
    if pinned is not None:
        report["pinned"] = float(pinned.flatten(1).any(1).float().mean())
    return loss, report
