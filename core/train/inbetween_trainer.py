"""Training the deterministic in-betweener (``objective: "inbetween"``): direct regression, the Delta-interpolator's
recipe. Each crop gets whole-pose keys (:func:`key_frames`), is solved where the sampler solves it (the first key's
root at x = z = 0), and the loss is the mean squared error of the free joints' world positions (metres, the root
weighed like any joint; ``loss.error: "euclidean"`` for the unsquared distance) plus ``velocity`` times that of
their frame-to-frame motion, per crop relative to the Hermite curve's (:data:`BASE_FLOOR_M`), so that every crop
counts alike.

The loop, the EMA, resumable state, logs and checkpoints are :class:`core.train.trainer.Trainer`'s; a
checkpoint is a folder holding ``inbetweener.safetensors`` / ``inbetweener.json`` (:mod:`core.io.inbetweener_file`),
which go beside a diffusion model's files to be used by its pipeline.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from core.io.inbetweener_file import save_inbetweener
from core.model.inbetweener import Inbetweener, InbetweenerConfig
from core.model.unet import hermite_pins
from core.motion_repr import Normalizer, features_to_positions, floor_offset
from core.train.config import ConfigError
from core.train.trainer import Trainer

# The pins drawn in training: whole poses only, the first and last frame always among them, since the pipeline
# hands the in-betweener exactly that case (every free frame between two keys; elsewhere the diffusion model
# works alone). Kinds: keys every k frames (k 4-60, the editor's 0.5-1 s among them), keys at irregular
# frames (a handful of them), and a transition (a seed range and a closing range).
KEY_KINDS = {"every": 0.6, "irregular": 0.25, "transition": 0.15}
LOSS_KEYS = ("velocity", "error")
# Each crop's loss is divided by its Hermite curve's error (at least this, metres): a tiled backflip from the
# motion library has 20 cm between keys where a dance has 2-6 cm, and would otherwise set the whole gradient.
BASE_FLOOR_M = 0.01
# In a run folder: the normaliser of the in-betweener the run started from (``run.init_from``)


def key_frames(n_frames: int, rng: np.random.Generator, kind: str | None = None) -> np.ndarray:
    """``(N,)`` bool: the frames whose whole pose is pinned, the first and the last among them."""
    if n_frames < 2:
        raise ValueError(f"in-betweening needs at least two frames, got {n_frames}")
    if kind is None:
        names, p = list(KEY_KINDS), np.array(list(KEY_KINDS.values()))
        kind = names[int(rng.choice(len(names), p=p / p.sum()))]
    keys = np.zeros(n_frames, dtype=bool)
    if kind == "every":
        k = int(rng.integers(4, 61))
        keys[int(rng.integers(0, k))::k] = True
    elif kind == "irregular":
        count = int(rng.integers(1, max(2, n_frames // 20) + 1))
        keys[rng.choice(n_frames, size=min(count, n_frames), replace=False)] = True
    elif kind == "transition":
        keys[:int(rng.integers(1, max(2, n_frames // 3) + 1))] = True
        keys[n_frames - int(rng.integers(1, max(2, n_frames // 6) + 1)):] = True
    else:
        raise ValueError(f"unknown key kind {kind!r}; choose one of {', '.join(KEY_KINDS)}")
    keys[0] = keys[-1] = True
    return keys


def draw_slot_masks(batch: int, n_frames: int, n_slots: int, rng: np.random.Generator) -> np.ndarray:
    """``(B, N, S)`` bool: one mask of whole-pose keys per crop."""
    return np.repeat(np.stack([key_frames(n_frames, rng) for _ in range(batch)])[..., None], n_slots, axis=2)


def solved_in_place(feats: torch.Tensor, slots: torch.Tensor) -> torch.Tensor:
    """``feats (B, N, C)`` with each crop's root moved on the floor so that its first frame with a pinned root
    is at x = z = 0 (where :func:`core.diffusion.sampler.horizontal_offset` solves a request); crops without a
    pinned root are left as they are."""
    pinned = slots[..., 0]
    first = pinned.float().argmax(dim=1)
    root = floor_offset(feats[torch.arange(feats.shape[0]), first, :3])
    root = torch.where(pinned.any(dim=1, keepdim=True), root, torch.zeros_like(root))
    out = feats.clone()
    out[..., :3] -= root[:, None, :]
    return out


class InbetweenTrainer(Trainer):
    def _build_model(self) -> torch.nn.Module:
        kw = dict(self.cfg.model)
        kw["n_features"] = 3 * self.skeleton.n_joints
        try:
            self.icfg = InbetweenerConfig.from_dict(kw)
        except (TypeError, ValueError) as e:
            raise ConfigError(f"in-betweener model config: {e}") from None
        bad = sorted(set(self.cfg.loss) - set(LOSS_KEYS))
        if bad:
            raise ConfigError(f"unknown in-betweener loss key(s): {', '.join(bad)}; known: {', '.join(LOSS_KEYS)}")
        self.velocity_weight = float(self.cfg.loss.get("velocity", 1.0))
        error = self.cfg.loss.get("error", "squared")
        if error not in ("squared", "euclidean"):
            raise ConfigError(f"loss.error must be 'squared' or 'euclidean', got {error!r}")
        self.squared = error == "squared"
        if self.cfg.run.init_from:
            self._adopt_init_normalizer(self.cfg.run.init_from)
        return Inbetweener(self.icfg)

    def _init_normalizer(self, path: str) -> Normalizer:
        """The normaliser of the in-betweener at ``path``; its network must have this config's shape."""
        from core.io.inbetweener_file import load_inbetweener
        _, norm, config = load_inbetweener(path)
        if InbetweenerConfig.from_dict(config["model"]) != self.icfg:
            raise ConfigError(f"run.init_from {path}: its in-betweener is {config['model']}, this config's "
                              f"{self.icfg.to_dict()}; the shapes must match")
        return norm

    def _init_state(self, path: str) -> dict:
        from safetensors.torch import load_file

        from core.io.inbetweener_file import inbetweener_paths
        return load_file(str(inbetweener_paths(path)[0]))

    def _after_init_from(self) -> None:
        pass

    def _batch(self, step: int) -> dict:
        items = [self.data.dataset[i] for i in self._batch_indices(step)]
        motion = torch.stack([it["motion"] for it in items])                  # (B, N, C) features, metres
        rng = np.random.default_rng([self.cfg.run.seed, self.dist.rank, step, 17])
        slots = torch.from_numpy(draw_slot_masks(motion.shape[0], motion.shape[1], motion.shape[2] // 3, rng))
        return {"motion": solved_in_place(motion, slots).to(self.device), "slots": slots.to(self.device)}

    def _loss(self, batch: dict) -> tuple[torch.Tensor, dict]:
        feats, slots = batch["motion"], batch["slots"]
        norm = self.data.normalizer
        x = norm.normalize(feats).transpose(1, 2)                                # (B, C, N)
        fmask = slots.repeat_interleave(3, dim=2).transpose(1, 2)
        pred = self.net(torch.where(fmask, x, 0.0), fmask).float()
        p_hat = features_to_positions(norm.denormalize(pred.transpose(1, 2)))    # (B, N, J, 3)
        p = features_to_positions(feats)
        free = (~slots).float()
        n_free = free.sum(dim=(1, 2)).clamp(min=1.0)
        power = 2.0 if self.squared else 1.0

        def mean_error(diff, where):          # (B,): per crop, over ``where``, of |diff| (or its square)
            e = torch.linalg.vector_norm(diff, dim=-1) ** power
            return (e * where).sum(dim=(1, 2)) / where.sum(dim=(1, 2)).clamp(min=1.0)

        position = mean_error(p_hat - p, free)
        moving = torch.maximum(free[:, 1:], free[:, :-1])
        velocity = mean_error(torch.diff(p_hat - p, dim=1), moving)
        with torch.no_grad():       # each crop's error is measured against its Hermite curve's
            base = hermite_pins(torch.where(fmask, x, 0.0).float(), fmask)
            scale = mean_error(features_to_positions(norm.denormalize(base.transpose(1, 2))) - p, free)
            scale = scale.clamp(min=BASE_FLOOR_M ** power)
        loss = ((position + self.velocity_weight * velocity) / scale).mean()
        with torch.no_grad():
            mpjpe = (torch.linalg.vector_norm(p_hat - p, dim=-1) * free).sum(dim=(1, 2)) / n_free
        return loss, {"position_m": mpjpe.mean(), "ratio_to_hermite": (position / scale).mean().detach()}

    def _save_export(self, folder: Path, weights: dict, training: dict) -> None:
        loss = {"velocity": self.velocity_weight, "error": "squared" if self.squared else "euclidean"}
        config = {"model": self.icfg.to_dict(), "normalization": self.data.normalizer.to_dict(),
                  "skeleton": self.cfg.skeleton, "fps": self.cfg.data.fps, "window": self.cfg.data.window,
                  "loss": loss, "keys": KEY_KINDS, "training": training, "data_card": self.data.card}
        save_inbetweener(folder, weights, config)
