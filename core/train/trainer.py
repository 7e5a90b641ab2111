"""The training loop: one process or many under torchrun (DDP), EMA weights, gradient clipping, bf16 on GPUs,
resumable state every ``checkpoint_every`` steps, CSV + TensorBoard logs and a loss-curve plot."""
from __future__ import annotations

import csv
import json
import math
import platform
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch.nn.parallel import DistributedDataParallel
from torch.optim.swa_utils import AveragedModel, get_ema_multi_avg_fn

from core.device import configure_threads, cpu_bf16_fast, resolve_device
from core.diffusion import LossConfig, NoiseSchedule, training_loss
from core.io.checkpoint import save_checkpoint
from core.model import MoFusionUNet, UNetConfig
from core.motion_repr import Normalizer
from core.skeleton import get_skeleton
from core.train.config import TrainConfig
from core.train.distributed import DistInfo, barrier, init_distributed, shutdown
from core.train.state import load_state, save_state

INIT_NORMALIZER = "init_normalization.json"   # a run from run.init_from keeps that model's normaliser here


@dataclass
class TrainingData:
    """What the loop needs from a dataset: an infinite batch iterator factory plus the facts for the card."""

    dataset: torch.utils.data.Dataset
    collate: callable
    normalizer: Normalizer
    card: dict = field(default_factory=dict)
    card_markdown: str = ""
    has_music: bool = True
    has_text: bool = True


def _lr_lambda(warmup: int, steps: int | None = None, schedule: str = "constant", min_ratio: float = 0.0):
    """The lr factor at each step: a linear warm-up, then 1 (``constant``) or a half cosine from 1 at the warm-up's
    end to ``min_ratio`` at ``steps`` (``cosine``)."""
    def factor(step: int) -> float:
        up = min(1.0, (step + 1) / max(1, warmup))
        if schedule != "cosine" or not steps or step < warmup:
            return up
        frac = min(1.0, (step - warmup) / max(1, steps - warmup))
        return min_ratio + (1.0 - min_ratio) * 0.5 * (1.0 + math.cos(math.pi * frac))
    return factor


def inference_config(cfg: TrainConfig, ucfg: UNetConfig, schedule: NoiseSchedule, normalizer: Normalizer,
                     data: TrainingData, training: dict) -> dict:
    """The checkpoint's config.json: everything needed to rebuild, condition and denormalise the model."""
    skel = get_skeleton(cfg.skeleton)
    return {
        "model": ucfg.to_dict(),
        "schedule": schedule.to_dict(),
        "skeleton": skel.to_dict(),
        "fps": cfg.data.fps,
        "conditioning": {
            "music": {"sample_rate": 16000, "n_mels": 80, "hop_length": 512, "fmin": 0.0, "fmax": 8000.0}
            if ucfg.music_dim else None,
            "text": {"encoder": cfg.text_encoder, "dim": ucfg.text_dim} if ucfg.text_dim else None,
            "window": cfg.data.window,
            # style prompts the model was trained with ({"waltz": "a waltz", ...}), for the app's style menu
            "styles": (data.card or {}).get("prompts"),
            # each style's median tempo in the training dances (BPM; "all": every dance): tempo-locked generation
            "style_tempo": (data.card or {}).get("style_tempo"),
            "loss": LossConfig.from_dict(cfg.loss).to_dict(),
        },
        "normalization": normalizer.to_dict(),
        "training": training,
        "data_card": data.card,
    }


class Trainer:
    def __init__(self, cfg: TrainConfig, out_dir: str | Path, data: TrainingData):
        self.cfg = cfg
        self.out = Path(out_dir)
        self.data = data
        self.device = resolve_device(cfg.run.device)
        self.dist: DistInfo = init_distributed(self.device.type)
        if self.dist.enabled and self.device.type == "cuda":
            self.device = torch.device("cuda", self.dist.local_rank)
        configure_threads(cfg.run.threads)
        torch.manual_seed(cfg.run.seed)  # identical initial weights on every rank

        self.skeleton = get_skeleton(cfg.skeleton)
        self.model = self._build_model().to(self.device)
        self.ema = AveragedModel(self.model, multi_avg_fn=get_ema_multi_avg_fn(cfg.optim.ema_decay))
        self.opt = torch.optim.AdamW(self.model.parameters(), lr=cfg.optim.lr, weight_decay=cfg.optim.weight_decay)
        o = cfg.optim
        self.sched = torch.optim.lr_scheduler.LambdaLR(self.opt, _lr_lambda(
            o.warmup_steps, o.steps, o.lr_schedule, float(o.lr_min) / float(o.lr) if o.lr else 0.0))
        self.step = 0
        self.seconds = 0.0
        self.net = (DistributedDataParallel(self.model, device_ids=[self.device.index] if self.device.type == "cuda" else None)
                    if self.dist.enabled else self.model)
        # bf16 autocast: on GPUs, and on CPUs with bf16 matrix units (AMX / AVX512-BF16)
        self.amp = cfg.optim.amp and (self.device.type == "cuda" or (self.device.type == "cpu" and cpu_bf16_fast()))
        self.state_path = self.out / "state" / "latest"
        self._loss_rng = torch.Generator().manual_seed(cfg.run.seed * 7919 + self.dist.rank)

    # --- what is trained (a subclass trains another network with another loss) ------------------
    def _build_model(self) -> torch.nn.Module:
        model_kw = dict(self.cfg.model)
        model_kw["n_features"] = 3 * self.skeleton.n_joints
        if not self.data.has_music:
            model_kw["music_dim"] = 0
            model_kw["rhythm_dim"] = 0
        if not self.data.has_text:
            model_kw["text_dim"] = 0
        self.ucfg = UNetConfig.from_dict(model_kw)
        self.schedule = NoiseSchedule.from_dict(self.cfg.schedule) if self.cfg.schedule else NoiseSchedule()
        if self.cfg.run.init_from:
            self._adopt_init_normalizer(self.cfg.run.init_from)
        self.loss_cfg = LossConfig.from_dict(self.cfg.loss) if self.cfg.loss else LossConfig()
        model = MoFusionUNet(self.ucfg)
        model.set_noise_schedule(self.schedule.alphas_cumprod)
        return model

    def _loss(self, batch: dict) -> tuple[torch.Tensor, dict]:
        return training_loss(self.net, batch, self.schedule, self.data.normalizer, self.skeleton, self.loss_cfg,
                             generator=self._loss_rng)

    def _after_init_from(self) -> None:
        self.model.set_noise_schedule(self.schedule.alphas_cumprod)

    def _adopt_init_normalizer(self, path: str) -> None:
        """A run from another model's weights works in that model's feature space: its normaliser replaces the
        one fitted on this run's data (new data, e.g. salsa beside the ballroom, moves the fitted one: 2.6 cm in
        the pelvis height's mean, and the weights then start in the wrong space), and is kept in the run folder
        (:data:`INIT_NORMALIZER`) so that a resumed run keeps it even if the model at ``path`` has since been
        replaced."""
        kept = self.out / INIT_NORMALIZER
        if kept.is_file():
            self.data.normalizer = Normalizer.from_dict(json.loads(kept.read_text()))
            return
        self.data.normalizer = self._init_normalizer(path)
        if self.dist.is_main:
            kept.parent.mkdir(parents=True, exist_ok=True)
            kept.write_text(json.dumps(self.data.normalizer.to_dict()))

    def _init_normalizer(self, path: str) -> Normalizer:
        """The normaliser of the checkpoint at ``path`` (a subclass reads its own network's file)."""
        from core.io.checkpoint import load_checkpoint_config
        return Normalizer.from_dict(load_checkpoint_config(path)[0]["normalization"])

    def _save_export(self, folder: Path, weights: dict, training: dict) -> None:
        config = inference_config(self.cfg, self.ucfg, self.schedule, self.data.normalizer, self.data, training)
        save_checkpoint(folder, weights, config, card_markdown=self.data.card_markdown or None)

    # --- data ----------------------------------------------------------------------------------
    def _batch_indices(self, step: int) -> list[int]:
        """The dataset items of global step ``step``: a pure function of (seed, rank, step), so a resumed run
        draws exactly the batches the uninterrupted run would have drawn."""
        n, bsz = len(self.data.dataset), self.cfg.optim.batch_size
        per_epoch = max(1, n // bsz)
        epoch, k = divmod(step, per_epoch)
        perm = np.random.default_rng([self.cfg.run.seed, self.dist.rank, epoch]).permutation(n)
        if hasattr(self.data.dataset, "set_epoch"):
            self.data.dataset.set_epoch(epoch)      # fresh random crops and mirrors every epoch
        return perm[k * bsz:(k + 1) * bsz].tolist()

    def _batch(self, step: int) -> dict:
        items = [self.data.dataset[i] for i in self._batch_indices(step)]
        batch = self.data.collate(items)
        return {k: (v.to(self.device, non_blocking=True) if isinstance(v, torch.Tensor) else v)
                for k, v in batch.items()}

    # --- state ---------------------------------------------------------------------------------
    def _resume(self) -> bool:
        if not self.state_path.with_suffix(".json").exists():
            return False
        s = load_state(self.state_path)
        self.model.load_state_dict(s["model"])
        self.ema.load_state_dict(s["ema"])
        self.opt.load_state_dict(s["optim"])
        self.sched.load_state_dict(s["lr"])
        self.step, self.seconds = int(s["step"]), float(s["seconds"])
        torch.set_rng_state(s["torch_rng"])
        if "loss_rng" in s:
            self._loss_rng.set_state(s["loss_rng"])
        return True

    def _init_from(self, path: str) -> None:
        """Load a checkpoint's weights into a fresh run. Layers the checkpoint lacks (e.g. a newly enabled
        ``pin_input``) keep their initialisation; weights the model lacks are an error."""
        from core.io.checkpoint import CheckpointError
        result = self.model.load_state_dict(self._init_state(path), strict=False)
        if result.unexpected_keys:
            raise CheckpointError(f"{path} holds weights this model does not have: {', '.join(result.unexpected_keys[:5])}")
        zeroed = []
        with torch.no_grad():
            for name, p in self.model.named_parameters():
                if any(name.startswith(prefix) for prefix in self.cfg.run.init_zero):
                    p.zero_()
                    zeroed.append(name)
        unknown = [z for z in self.cfg.run.init_zero if not any(n.startswith(z) for n in zeroed)]
        if unknown:
            raise CheckpointError(f"run.init_zero names no parameter of this model: {', '.join(unknown)}")
        self._after_init_from()
        self.ema = AveragedModel(self.model, multi_avg_fn=get_ema_multi_avg_fn(self.cfg.optim.ema_decay))
        self.init_missing = list(result.missing_keys)
        self.init_zeroed = zeroed

    def _init_state(self, path: str) -> dict:
        """The weights ``run.init_from`` names (a subclass reads its own network's file)."""
        from core.io.checkpoint import load_checkpoint
        return load_checkpoint(path)[0]

    def _save_state(self):
        save_state(self.state_path, {
            "model": self.model.state_dict(), "ema": self.ema.state_dict(), "optim": self.opt.state_dict(),
            "lr": self.sched.state_dict(), "step": self.step, "seconds": self.seconds,
            "torch_rng": torch.get_rng_state(), "loss_rng": self._loss_rng.get_state(),
        })

    def export(self, folder: str | Path) -> Path:
        """An inference checkpoint (EMA weights + config + card) that ``Pipeline.from_checkpoint`` opens."""
        training = {
            "steps": self.step, "batch_size": self.cfg.optim.batch_size * self.dist.world_size,
            "lr": self.cfg.optim.lr, "ema_decay": self.cfg.optim.ema_decay, "seconds": round(self.seconds, 1),
            "device": str(self.device), "world_size": self.dist.world_size, "torch": torch.__version__,
            "host": platform.machine(), "config_name": self.cfg.name, "seed": self.cfg.run.seed,
            "parameters": sum(p.numel() for p in self.model.parameters()), "precision": "bf16 autocast" if self.amp else "fp32",
        }
        weights = {k: v.detach().cpu() for k, v in self.ema.module.state_dict().items()}
        Path(folder).parent.mkdir(parents=True, exist_ok=True)
        self._save_export(Path(folder), weights, training)
        return Path(folder)

    # --- loop ----------------------------------------------------------------------------------
    def run(self, steps: int | None = None, progress: bool = True) -> dict:
        total = steps if steps is not None else self.cfg.optim.steps
        resumed = self._resume()
        if not resumed and self.cfg.run.init_from:
            self._init_from(self.cfg.run.init_from)
        main = self.dist.is_main
        if main:
            self.out.mkdir(parents=True, exist_ok=True)
            (self.out / "train_config.json").write_text(json.dumps(self.cfg.to_dict(), indent=2))
        log = _Logger(self.out, enabled=main, append=resumed)
        bar = None
        if progress and main:
            from tqdm import tqdm
            bar = tqdm(total=total, initial=self.step, desc=self.cfg.name, unit="step", dynamic_ncols=True)
        last = {}
        self.model.train()
        t_last = t_start = time.perf_counter()
        limit = float(self.cfg.run.max_seconds or 0.0)
        while self.step < total:
            if limit and time.perf_counter() - t_start >= limit:
                if main:                    # out of time: keep what was learned, resumable
                    if last:
                        log.write(self.step, self.seconds, last)
                    self._save_state()
                    self.export(self.out / "checkpoints" / f"step_{self.step:07d}")
                    self._prune()
                break
            batch = self._batch(self.step)
            with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.amp):
                loss, terms = self._loss(batch)
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = torch.nn.utils.clip_grad_norm_(self.model.parameters(), self.cfg.optim.grad_clip)
            if not torch.isfinite(grad_norm):
                raise FloatingPointError(f"step {self.step}: the gradient norm is {grad_norm.item()}; "
                                         "lower the learning rate or check the data for extreme values")
            self.opt.step()
            self.sched.step()
            self.ema.update_parameters(self.model)
            self.step += 1
            now = time.perf_counter()
            self.seconds += now - t_last
            t_last = now
            last = {"loss": float(loss.detach()), **{k: float(v) for k, v in terms.items()},
                    "grad_norm": float(grad_norm), "lr": self.sched.get_last_lr()[0]}
            if self.step % self.cfg.run.log_every == 0 or self.step == total:
                log.write(self.step, self.seconds, last)
            if bar is not None:
                bar.update(1)
                bar.set_postfix(loss=f"{last['loss']:.4f}")
            if self.step % self.cfg.run.checkpoint_every == 0 or self.step == total:
                if main:
                    self._save_state()
                    self.export(self.out / "checkpoints" / f"step_{self.step:07d}")
                    self._prune()
                    log.plot()
                barrier(self.dist)
        if bar is not None:
            bar.close()
        if main:
            self.export(self.out / "final")
            log.plot()
        log.close()
        barrier(self.dist)
        shutdown(self.dist)
        return last

    def _prune(self):
        ckpts = sorted((self.out / "checkpoints").glob("step_*"))
        for old in ckpts[:-self.cfg.run.keep_checkpoints]:
            shutil.rmtree(old, ignore_errors=True)


class _Logger:
    """CSV (always) and TensorBoard (when installed) logs, plus a loss-curve PNG."""

    def __init__(self, out: Path, enabled: bool, append: bool):
        self.enabled = enabled
        self.path = out / "log.csv"
        self.fields: list[str] | None = None
        self.tb = None
        if not enabled:
            return
        if not append and self.path.exists():
            self.path.unlink()
        try:
            from torch.utils.tensorboard import SummaryWriter
            self.tb = SummaryWriter(str(out / "tensorboard"))
        except ImportError:
            self.tb = None

    def write(self, step: int, seconds: float, values: dict):
        if not self.enabled:
            return
        row = {"step": step, "seconds": round(seconds, 2), **{k: round(v, 6) for k, v in values.items()}}
        new = not self.path.exists()
        if self.fields is None:
            self.fields = list(row)
            if not new:
                with self.path.open() as f:
                    self.fields = next(csv.reader(f))
        with self.path.open("a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=self.fields, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)
        if self.tb is not None:
            for k, v in values.items():
                self.tb.add_scalar(f"train/{k}", v, step)

    def plot(self):
        if not self.enabled or not self.path.exists():
            return
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        with self.path.open() as f:
            rows = list(csv.DictReader(f))
        if not rows:
            return
        steps = np.array([float(r["step"]) for r in rows])
        fig, ax = plt.subplots(figsize=(7, 4))
        for key in ("loss", "da", "kinematic", "s", "a", "m", "f"):
            if key in rows[0] and rows[0][key] not in ("", None):
                vals = np.array([float(r[key]) for r in rows])
                if np.all(np.isfinite(vals)) and np.any(vals > 0):
                    ax.plot(steps, vals, label=key)
        ax.set_yscale("log")
        ax.set_xlabel("step")
        ax.set_ylabel("loss")
        ax.grid(alpha=0.3)
        ax.legend()
        fig.tight_layout()
        fig.savefig(self.path.with_name("loss_curve.png"), dpi=100)
        plt.close(fig)

    def close(self):
        if self.tb is not None:
            self.tb.close()
