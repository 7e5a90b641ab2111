"""MoFusion's 1D U-Net (paper Sec. 3.3, Fig. 3): residual blocks over time, each followed by a
cross-modal transformer block; three downsamplings N -> N/8 and a mirrored decoder with skips."""
from __future__ import annotations

import math

import torch
from torch import nn

from .attention import TransformerBlock
from .blocks import Downsample, ResBlock, Upsample, group_norm
from .capture import STRIDES, AttentionCapture
from .conditioning import Conditioning
from .config import ModelInputError, UNetConfig
from .embeddings import TimestepMLP

N_DOWN = 3
MULTIPLE = 2 ** N_DOWN


def interpolate_pins(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``(B, C, N)``: per channel, the pinned ``values`` joined linearly over time (held flat before the first
    pin and after the last; 0 on a channel without pins). ``mask`` ``(B, C, N)`` bool marks the pins."""
    n = values.shape[-1]
    idx = torch.arange(n, device=values.device).expand_as(values)
    prev = torch.where(mask, idx, -1).cummax(dim=-1).values
    nxt = torch.where(mask, idx, n).flip(-1).cummin(dim=-1).values.flip(-1)
    has_prev, has_next = prev >= 0, nxt < n
    v_prev = values.gather(-1, prev.clamp(min=0))
    v_next = values.gather(-1, nxt.clamp(max=n - 1))
    span = (nxt - prev).clamp(min=1).to(values.dtype)
    w = ((idx - prev).to(values.dtype) / span).clamp(0, 1)
    both = v_prev + w * (v_next - v_prev)
    out = torch.where(has_prev & has_next, both, torch.where(has_prev, v_prev, v_next))
    return torch.where(has_prev | has_next, out, torch.zeros_like(out))


def hermite_pins(values: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """``(B, C, N)``: per channel, a cubic Hermite curve through the pinned ``values`` with Catmull-Rom
    tangents (the slope from the previous to the next pin, one-sided at the first and last pin), held flat
    before the first and after the last pin, 0 on a channel without pins. On the test dances it in-betweens
    keyframes every 15 / 30 frames with 0.86x / 0.93x linear interpolation's joint error (bench/reports/ab)."""
    n = values.shape[-1]
    idx = torch.arange(n, device=values.device).expand_as(values)
    prev = torch.where(mask, idx, -1).cummax(dim=-1).values            # last pin at or before i
    nxt = torch.where(mask, idx, n).flip(-1).cummin(dim=-1).values.flip(-1)   # first pin at or after i
    has_prev, has_next = prev >= 0, nxt < n
    p0, p1 = prev.clamp(min=0), nxt.clamp(max=n - 1)
    # the pins before p0 and after p1, for the tangents
    pp = torch.where(p0 > 0, prev.gather(-1, (p0 - 1).clamp(min=0)), -1)
    nn_ = torch.where(p1 < n - 1, nxt.gather(-1, (p1 + 1).clamp(max=n - 1)), n)
    v0, v1 = values.gather(-1, p0), values.gather(-1, p1)
    vpp, vnn = values.gather(-1, pp.clamp(min=0)), values.gather(-1, nn_.clamp(max=n - 1))
    h = (p1 - p0).clamp(min=1).to(values.dtype)
    chord = (v1 - v0) / h
    m0 = torch.where(pp >= 0, (v1 - vpp) / (p1 - pp).clamp(min=1).to(values.dtype), chord)
    m1 = torch.where(nn_ < n, (vnn - v0) / (nn_ - p0).clamp(min=1).to(values.dtype), chord)
    s = ((idx - p0).to(values.dtype) / h).clamp(0, 1)
    s2, s3 = s * s, s * s * s
    curve = ((2 * s3 - 3 * s2 + 1) * v0 + (s3 - 2 * s2 + s) * h * m0 + (-2 * s3 + 3 * s2) * v1
             + (s3 - s2) * h * m1)
    out = torch.where(has_prev & has_next, curve, torch.where(has_prev, v0, v1))
    return torch.where(has_prev | has_next, out, torch.zeros_like(out))


PIN_INTERPOLANTS = {"linear": interpolate_pins, "hermite": hermite_pins}


class MoFusionUNet(nn.Module):
    """``forward(x (B, n_features, N), t (B,)) -> eps (B, n_features, N)`` for any N >= 1.

    The length is zero-padded to a multiple of 8 inside and cropped back, so the bottleneck has
    ``ceil(N / 8)`` frames. ``drop_music``/``drop_text`` are per-sample bool flags that hide a
    condition (classifier-free guidance's null condition); ``music=None`` equals dropping music for all.
    Training under DDP should pass every condition and drop it with the flags: an absent modality leaves
    its projection out of the graph, and DDP (without find_unused_parameters) needs every parameter used.
    """

    def __init__(self, cfg: UNetConfig):
        super().__init__()
        if not isinstance(cfg, UNetConfig):
            raise TypeError(f"MoFusionUNet needs a UNetConfig, got {type(cfg).__name__}")
        self.cfg = cfg
        c0, c1, c2, c3 = cfg.level_channels
        widths = (c0, c1, c2)
        ctx = cfg.context_dim if cfg.conditional else None
        k, td, drop = cfg.kernel_size, cfg.time_embed_dim, cfg.dropout

        def block(dim: int) -> TransformerBlock:
            return TransformerBlock(dim, ctx, cfg.n_heads, cfg.ff_mult, drop, cfg.music_locality,
                                    float(cfg.music_band_s))

        self.time_mlp = TimestepMLP(cfg.base_channels, td)
        self.conditioning = Conditioning(cfg) if cfg.conditional else None
        self.init_conv = nn.Conv1d(cfg.n_features, c0, k, padding=k // 2)
        if cfg.pin_input:
            # The pins (known values, normalised, zero where free; and the 0/1 mask) enter beside x_t, so the
            # network sees the keyframes it has to join instead of only having them imposed on its output.
            # Zero-initialised: a checkpoint without this layer loads and behaves exactly as before.
            # With pin_interp a third block of channels holds the pins' linear interpolation over time: a dense
            # first guess between keyframes, so that the network learns how a dance departs from it.
            self.pin_conv = nn.Conv1d((3 if cfg.pin_interp else 2) * cfg.n_features, c0, k, padding=k // 2)
            nn.init.zeros_(self.pin_conv.weight)
            nn.init.zeros_(self.pin_conv.bias)
        if cfg.rhythm_dim:
            # Rhythm on the motion's own frames (core.features.rhythm: beat and bar phase, tempo, onsets, MFCC,
            # chroma) beside x_t, where timing is easiest to learn; zero-initialised like the pin inputs, so a
            # checkpoint without it loads and behaves as before. Dropped with the music (guidance's null).
            self.rhythm_conv = nn.Conv1d(cfg.rhythm_dim, c0, k, padding=k // 2)
            nn.init.zeros_(self.rhythm_conv.weight)
            nn.init.zeros_(self.rhythm_conv.bias)

        self.down = nn.ModuleList()
        prev = c0
        for w in widths:
            self.down.append(nn.ModuleDict(
                {"res": ResBlock(prev, w, td, k, drop), "attn": block(w), "down": Downsample(w)}))
            prev = w
        self.mid_res1 = ResBlock(c2, c3, td, k, drop)
        self.mid_attn = block(c3)
        self.mid_res2 = ResBlock(c3, c3, td, k, drop)

        self.up = nn.ModuleList()         # coarsest first: up2, up1, up0
        prev = c3
        for w in reversed(widths):
            self.up.append(nn.ModuleDict(
                {"up": Upsample(prev), "res": ResBlock(prev + w, w, td, k, drop), "attn": block(w)}))
            prev = w
        self.out = nn.Sequential(group_norm(c0), nn.SiLU(), nn.Conv1d(c0, cfg.n_features, k, padding=k // 2))
        if cfg.pin_base != "none":
            # M0_hat = interpolation of the pins + this output: an untrained model in-betweens exactly like the
            # interpolation, and training only has to learn how the dance departs from it.
            nn.init.zeros_(self.out[-1].weight)
            nn.init.zeros_(self.out[-1].bias)
        if cfg.prediction == "x0":
            # The network's output is M0_hat; the noise is derived from it, eps = (x_t - sqrt(abar) M0_hat) /
            # sqrt(1 - abar), so samplers and guidance see a noise prediction as always. Why: predicting eps, the
            # net must find white noise on 66 smooth channels to the last digit at small t, or the sample keeps
            # it as jitter (the eps models of this project kept centimetres of root jitter and bone drift,
            # however they were trained); predicting M0, a smooth output is the easy answer at every t.
            # sqrt(abar_t) and sqrt(1 - abar_t), computed in float64: 1 - abar in float32 keeps 3 digits at t = 0
            self.register_buffer("x0_coefs", torch.zeros(2, 1000))
        if cfg.eps_skip:
            # E[eps | x_t] for standardised data is sqrt(1 - abar_t) x_t: the network learns only the residual,
            # which it reaches in far fewer steps. Filled from the noise schedule by set_noise_schedule(); the
            # buffer travels in the checkpoint, so a loaded model needs no schedule to run.
            self.register_buffer("eps_skip_coef", torch.zeros(1000))

    def set_noise_schedule(self, alphas_cumprod) -> None:
        """Give an ``eps_skip`` model its baseline coefficients ``sqrt(1 - abar_t)`` and an ``x0`` model its
        ``abar_t`` (one per training step); both travel in the checkpoint as buffers."""
        if not (self.cfg.eps_skip or self.cfg.prediction == "x0"):
            return
        abar = torch.as_tensor(alphas_cumprod, dtype=torch.float64)
        if abar.ndim != 1:
            raise ModelInputError(f"alphas_cumprod must be 1-D, got shape {tuple(abar.shape)}")
        if self.cfg.prediction == "x0":
            coefs = torch.stack([abar.sqrt(), (1 - abar).clamp(min=0).sqrt()]).float()
            if coefs.shape != self.x0_coefs.shape:
                self.x0_coefs = torch.zeros_like(coefs, device=self.x0_coefs.device)
            self.x0_coefs.copy_(coefs)
            return
        abar = abar.float()
        if abar.shape[0] != self.eps_skip_coef.shape[0]:
            self.eps_skip_coef = torch.zeros(abar.shape[0], device=self.eps_skip_coef.device)
        self.eps_skip_coef.copy_((1 - abar).clamp(min=0).sqrt())

    @property
    def config(self) -> UNetConfig:
        return self.cfg

    def n_parameters(self) -> int:
        return sum(p.numel() for p in self.parameters())

    # --- forward ----------------------------------------------------------------------------
    def _check_inputs(self, x, t):
        cfg = self.cfg
        if not isinstance(x, torch.Tensor) or x.ndim != 3 or x.shape[1] != cfg.n_features or x.shape[2] < 1:
            shape = tuple(x.shape) if isinstance(x, torch.Tensor) else type(x).__name__
            raise ModelInputError(f"x must be motion features of shape (B, n_features={cfg.n_features}, N>=1), "
                                  f"got {shape}")
        b = x.shape[0]
        t = torch.as_tensor(t, device=x.device)
        if t.ndim == 0:
            t = t.expand(b)
        if t.shape != (b,):
            raise ModelInputError(f"t must hold one diffusion timestep per sample, shape ({b},), got {tuple(t.shape)}")
        if t.is_complex() or t.dtype == torch.bool:
            raise ModelInputError(f"t must be int or float timesteps, got dtype {t.dtype}")
        return t

    def _pin_features(self, x, pin_values, pin_mask) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """``(B, 2C or 3C, N)``: the known values (zeroed where free), the mask and (``pin_interp``) their linear
        interpolation, and the ``pin_base`` interpolation ``(B, C, N)`` in float32 (None without a base); ``(None,
        None)`` when nothing is pinned."""
        if not self.cfg.pin_input:
            if pin_values is not None or pin_mask is not None:
                raise ModelInputError("this model was not trained with pin inputs (pin_input=false): "
                                      "pass neither pin_values nor pin_mask")
            return None, None
        if (pin_values is None) != (pin_mask is None):
            raise ModelInputError("pin_values and pin_mask go together: pass both or neither")
        if pin_values is None:
            return None, None        # nothing pinned: the pin layer's output is its bias (see _input_terms)
        if pin_values.shape != x.shape or pin_mask.shape[-2:] != x.shape[-2:]:
            raise ModelInputError(f"pin_values {tuple(pin_values.shape)} must match x {tuple(x.shape)} and "
                                  f"pin_mask {tuple(pin_mask.shape)} must be (B or 1, C, N)")
        mask = pin_mask.expand_as(x) > 0
        base = None
        if self.cfg.pin_base != "none":
            with torch.autocast(device_type=x.device.type, enabled=False):
                vf = torch.where(mask, pin_values.float(), 0.0)
                base = PIN_INTERPOLANTS[self.cfg.pin_base](vf, mask)
        m = mask.to(x.dtype)
        v = pin_values.to(x.dtype) * m
        if self.cfg.pin_interp:
            return torch.cat([v, m, interpolate_pins(v, mask)], dim=1), base
        return torch.cat([v, m], dim=1), base

    def _rhythm_features(self, x, rhythm, drop_music) -> torch.Tensor | None:
        """``(B, R, N)`` rhythm channels, zero for the samples whose music is dropped; None without rhythm."""
        if rhythm is None:
            return None
        b, _, n = x.shape
        if not self.cfg.rhythm_dim:
            raise ModelInputError("this model reads no rhythm channels (rhythm_dim=0): pass no rhythm")
        if rhythm.ndim != 3 or rhythm.shape[0] != b or rhythm.shape[1] != n or rhythm.shape[2] != self.cfg.rhythm_dim:
            raise ModelInputError(f"rhythm must have shape (B={b}, N={n}, rhythm_dim={self.cfg.rhythm_dim}), "
                                  f"got {tuple(rhythm.shape)}")
        r = rhythm.to(x.dtype).transpose(1, 2)
        if drop_music is not None:
            r = r * (~torch.as_tensor(drop_music, device=x.device)).to(x.dtype)[:, None, None]
        return r

    def _input_terms(self, x, pin_values, pin_mask, rhythm, drop_music, n_pad, cache):
        """What the pin and rhythm layers add to the first features, and the pins' ``pin_base`` curve. Neither
        depends on x_t, so a sampling run (``cache``) computes them at its first step and reuses them: the cache
        holds the very tensors they were made from and recomputes when other ones come. Unpinned, the pin layer
        sees zeros, and a convolution of zeros is its bias."""
        key = (x.shape, x.dtype, torch.is_autocast_enabled())
        held = cache.get("inputs") if cache is not None else None
        if held is not None and held[0] == key and all(a is b for a, b in zip(held[1], (pin_values, pin_mask, rhythm,
                                                                                        drop_music), strict=True)):
            return held[2]
        pins, base = self._pin_features(x, pin_values, pin_mask)
        rhythm_in = self._rhythm_features(x, rhythm, drop_music)
        terms = []
        if pins is not None:
            terms.append(self.pin_conv(nn.functional.pad(pins, (0, n_pad - x.shape[2]))))
        if rhythm_in is not None:
            terms.append(self.rhythm_conv(nn.functional.pad(rhythm_in, (0, n_pad - x.shape[2]))))
        out = (terms, base)
        if cache is not None:
            cache["inputs"] = (key, (pin_values, pin_mask, rhythm, drop_music), out)
        return out

    def forward(self, x, t, music=None, text=None, text_mask=None, drop_music=None, drop_text=None,
                capture_attention: bool = False, cache: dict | None = None, pin_values=None, pin_mask=None,
                rhythm=None, reuse_deep: bool = False):
        """``cache``: an empty dict shared by the calls of one sampling run, whose conditions are the same at every
        step: the context tokens and each block's keys/values are computed on the first call and reused.
        Inference only (the cached tensors carry no gradient history across steps).

        ``pin_values``/``pin_mask`` (``pin_input`` models): ``(B, C, N)`` normalised known features and the
        mask of the pinned entries (``(1, C, N)`` broadcasts); omitted = nothing pinned.

        ``rhythm`` (``rhythm_dim`` models): ``(B, N, rhythm_dim)`` music features on the motion's frames
        (:func:`core.features.rhythm.rhythm_window`), hidden where ``drop_music`` is set; omitted = none.

        ``reuse_deep`` (with ``cache``): run only the finest level (its residual and attention blocks on the way
        down and up) and read the coarser levels' output from the run's last full pass, as DeepCache does (Ma,
        Fang and Wang, "DeepCache: Accelerating Diffusion Models for Free", CVPR 2024): the coarse features change
        little from one denoising step to the next, and they hold 70 % of a pass's time. Without a full pass of
        the same batch and length in ``cache`` (or when capturing attention) the pass is full."""
        t = self._check_inputs(x, t)
        b, _, n = x.shape
        n_pad = math.ceil(n / MULTIPLE) * MULTIPLE
        terms, base = self._input_terms(x, pin_values, pin_mask, rhythm, drop_music, n_pad, cache)
        h = nn.functional.pad(x, (0, n_pad - n))
        temb = self.time_mlp(t, x.dtype)

        kv_cache = None
        if self.conditioning is not None:
            if cache is not None and "context" in cache:
                c = cache["context"]
            else:
                c = self.conditioning(b, x.device, x.dtype, music, text, text_mask, drop_music, drop_text)
                if cache is not None:
                    cache["context"] = c
            if cache is not None:
                kv_cache = cache.setdefault("kv", {})
            context, context_mask, layout = c.tokens, c.mask, c.layout
            key_seconds = None
            if self.cfg.music_locality or self.cfg.music_band_s:
                key_seconds = torch.full((context.shape[1],), float("nan"), device=x.device)
                lo, hi = layout.get("music", (0, 0))
                key_seconds[lo:hi] = torch.arange(hi - lo, device=x.device, dtype=torch.float32) / self.cfg.audio_fps
        else:
            if music is not None or text is not None:
                raise ModelInputError("this model is unconditional (music_dim=0 and text_dim=0): "
                                      "pass neither music nor text")
            context, context_mask, layout, key_seconds = None, None, {}, None
        maps: dict[str, torch.Tensor] = {}

        def attend(level: str, block: TransformerBlock, h: torch.Tensor) -> torch.Tensor:
            stride = STRIDES[level]
            frames = torch.arange(h.shape[-1], device=h.device, dtype=torch.float32)
            seconds = frames * stride / self.cfg.motion_fps
            valid = math.ceil(n / stride)
            if context is None:       # self-attention: hide the padded frames as keys
                mask = (frames < valid)[None].expand(b, -1)
            else:
                mask = context_mask
            h, w = block(h, seconds, context, mask, capture_attention, kv_cache, key_seconds)
            if capture_attention:
                w = w[:, :, :valid]
                if context is None:
                    w = w[..., :valid]
                maps[level] = w.detach().float().cpu()
            return h

        h = self.init_conv(h)
        if self.cfg.pin_input and pin_values is None:
            h = h + self.pin_conv.bias.to(h.dtype)[:, None]
        for term in terms:
            h = h + term
        deep = cache.get("deep") if cache is not None else None
        if reuse_deep and not capture_attention and deep is not None and deep.shape[0] == b \
                and deep.shape[-1] == n_pad and deep.dtype == h.dtype:
            # a pass of the finest level only, on the coarser levels' features from the run's last full pass
            level = self.down[0]
            skip = attend("down0", level["attn"], level["res"](h, temb))
            level = self.up[-1]
            h = level["res"](torch.cat([deep, skip], dim=1), temb)
            h = attend("up0", level["attn"], h)
        else:
            skips = []
            for i, level in enumerate(self.down):
                h = level["res"](h, temb)
                h = attend(f"down{i}", level["attn"], h)
                skips.append(h)
                h = level["down"](h)
            h = self.mid_res1(h, temb)
            h = attend("mid", self.mid_attn, h)
            h = self.mid_res2(h, temb)
            for i, level in zip(reversed(range(N_DOWN)), self.up, strict=True):
                h = level["up"](h)
                if i == 0 and cache is not None:
                    cache["deep"] = h         # what the finest level reads of the coarser ones: kept for reuse_deep
                h = level["res"](torch.cat([h, skips.pop()], dim=1), temb)
                h = attend(f"up{i}", level["attn"], h)
        eps = self.out(h)[..., :n]
        # What mixes the output with x_t (eps_skip, the x0 model's derived noise) runs in at least float32 even
        # under bf16 autocast: bf16 keeps 8 bits, 1.6 cm on a root 4 normalised units (2.8 m) from the origin,
        # more than the noise left at the last denoising steps.
        dtype = torch.promote_types(x.dtype, torch.float32)
        with torch.autocast(device_type=x.device.type, enabled=False):
            xf, eps = x.to(dtype), eps.to(dtype)
            if self.cfg.eps_skip:
                idx = t.round().long().clamp(0, self.eps_skip_coef.shape[0] - 1)
                eps = eps + self.eps_skip_coef[idx].to(dtype)[:, None, None] * xf
            if self.cfg.prediction == "x0":
                c = self.x0_coefs[:, t.round().long().clamp(0, self.x0_coefs.shape[1] - 1)].to(dtype)
                c0, c1 = c[0][:, None, None], c[1][:, None, None]
                if self.cfg.precondition:      # M0_hat = b + c0 (x_t - c0 b) + c1 F (config.py says why)
                    b = base.to(dtype) if base is not None else torch.zeros_like(xf)
                    eps = b + c0 * (xf - c0 * b) + c1 * eps
                elif base is not None:
                    eps = eps + base.to(dtype)      # the output is the correction of the pins' interpolation
                eps = (xf - c0 * eps) / c1.clamp(min=1e-12)
            elif base is not None:
                eps = eps + base.to(dtype)

        if not capture_attention:
            return eps
        return eps, AttentionCapture(maps=maps, stride={k: STRIDES[k] for k in maps}, layout=dict(layout))
