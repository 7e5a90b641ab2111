"""Cross-modal transformer block (paper eq. 8-9): Q from motion, K/V from the conditioning context."""
from __future__ import annotations

import torch
from torch import nn

from .embeddings import SECONDS_DIM, seconds_embedding


class Attention(nn.Module):
    """Multi-head attention. Fused SDPA by default; explicit softmax only when the weights are wanted."""

    def __init__(self, dim: int, context_dim: int, n_heads: int, dropout: float):
        super().__init__()
        self.n_heads = n_heads
        self.dropout = dropout
        self.to_q = nn.Linear(dim, dim, bias=False)
        self.to_k = nn.Linear(context_dim, dim, bias=False)
        self.to_v = nn.Linear(context_dim, dim, bias=False)
        self.to_out = nn.Linear(dim, dim)

    def _heads(self, x: torch.Tensor) -> torch.Tensor:
        b, n, d = x.shape
        return x.view(b, n, self.n_heads, d // self.n_heads).transpose(1, 2)

    def keys_values(self, k_in, v_in, kv_cache: dict | None = None) -> tuple[torch.Tensor, torch.Tensor]:
        """The context's keys and values by head, projected once per sampling run when ``kv_cache`` is given."""
        if kv_cache is not None and id(self) in kv_cache:
            return kv_cache[id(self)]
        k, v = self._heads(self.to_k(k_in)), self._heads(self.to_v(v_in))
        if kv_cache is not None:
            kv_cache[id(self)] = (k, v)
        return k, v

    def forward(self, q_in, k_in, v_in, key_mask=None, capture: bool = False, kv_cache: dict | None = None):
        """``q_in (B, Nq, dim)``, ``k_in/v_in (B, Lk, context_dim)``, ``key_mask (B, Lk)`` bool, True = visible,
        or an additive float mask ``(B, H, Nq, Lk)`` (-inf = hidden).

        ``kv_cache``: a dict kept for one sampling run; the context is the same at every denoising step, so its
        keys and values are projected once and reused. Returns ``(out (B, Nq, dim), weights or None)``.
        """
        q = self._heads(self.to_q(q_in))
        k, v = self.keys_values(k_in, v_in, kv_cache)
        mask = key_mask[:, None, None, :] if key_mask is not None and key_mask.ndim == 2 else key_mask
        if mask is not None and mask.dtype != torch.bool:
            mask = mask.to(q.dtype)           # an additive mask in the queries' dtype (bf16 under autocast)
        p = self.dropout if self.training else 0.0
        if not capture:
            out, weights = nn.functional.scaled_dot_product_attention(q, k, v, attn_mask=mask, dropout_p=p), None
        else:
            scores = (q @ k.transpose(-2, -1)) * q.shape[-1] ** -0.5
            if mask is not None and mask.dtype == torch.bool:
                scores = scores.masked_fill(~mask, float("-inf"))
            elif mask is not None:
                scores = scores + mask
            weights = scores.softmax(dim=-1)
            out = nn.functional.dropout(weights, p=p) @ v
        b, h, n, d = out.shape
        return self.to_out(out.transpose(1, 2).reshape(b, n, h * d)), weights


class TransformerBlock(nn.Module):
    """Pre-LayerNorm attention then feed-forward, both residual, over the motion features as tokens.

    With a context it cross-attends (queries: motion, keys/values: context); without one
    (``context_dim=None``, the unconditional model) it self-attends over the motion tokens. Each query
    carries an encoding of its time in seconds (frame index x level stride / fps), the same encoding
    the music keys carry, so the attention can learn which music frames line up with which motion frames.
    """

    # Initial locality slopes (logit per second of distance), one per head, spread from nearly global to
    # about a beat: heads that read the whole window and heads that read the music around their own frame.
    LOCALITY_SLOPES = (0.25, 1.0, 3.0, 8.0)

    # Queries per chunk of the banded path, and the size (queries x keys) from which it is used: below it one
    # dense call with the band as a mask is faster; above it the dense mask alone would take gigabytes.
    BAND_CHUNK = 128
    BAND_DENSE_MAX = 1 << 17

    def __init__(self, dim: int, context_dim: int | None, n_heads: int, ff_mult: int, dropout: float,
                 music_locality: bool = False, music_band_s: float = 0.0):
        super().__init__()
        self.self_attention = context_dim is None
        self.band = float(music_band_s) if not self.self_attention else 0.0
        self.locality = None
        if music_locality and not self.self_attention:
            # ALiBi-style: logit -= slope_h * |t_query - t_key| for music keys (null and text keys unbiased).
            # A dance at time t answers the music near t; with near-uniform attention over the window the
            # network only ever saw a global average of the song. Slopes are learnable (softplus keeps them >= 0).
            k = len(self.LOCALITY_SLOPES)
            slopes = torch.tensor([self.LOCALITY_SLOPES[round(i * (k - 1) / max(n_heads - 1, 1))]
                                   for i in range(n_heads)])
            self.locality = nn.Parameter(slopes.expm1().log())      # softplus^-1
        self.norm = nn.LayerNorm(dim)
        self.norm_context = nn.Identity() if self.self_attention else nn.LayerNorm(context_dim)
        self.time_proj = nn.Linear(SECONDS_DIM, dim)
        self.attn = Attention(dim, dim if self.self_attention else context_dim, n_heads, dropout)
        self.norm_ff = nn.LayerNorm(dim)
        self.ff = nn.Sequential(nn.Linear(dim, dim * ff_mult), nn.GELU(), nn.Dropout(dropout),
                                nn.Linear(dim * ff_mult, dim))

    def music_bias(self, query_seconds: torch.Tensor, key_seconds: torch.Tensor | None) -> torch.Tensor | None:
        """``(H or 1, Nq, Lk)`` logit bias; ``key_seconds (Lk,)`` holds each music key's time and NaN for other
        keys. Music keys beyond the band get -inf; the locality slopes add ``-slope_h * distance``."""
        if key_seconds is None or (self.locality is None and not self.band):
            return None
        dist = (query_seconds[:, None] - key_seconds[None, :]).abs().nan_to_num(0.0)
        if self.locality is not None:
            bias = -nn.functional.softplus(self.locality)[:, None, None] * dist[None]
        else:
            bias = torch.zeros_like(dist)[None]
        if self.band:
            bias = bias.masked_fill((dist > self.band)[None], float("-inf"))
        return bias

    def _key_mask(self, query_seconds, key_seconds, key_mask, kv_cache, dtype=torch.float32):
        """``key_mask`` as it is, or with the locality bias: one additive float mask (-inf where hidden) in the
        queries' ``dtype``. It is the same at every step of a sampling run, so it is built once per run
        (``kv_cache``), already cast (under bf16 autocast the cast alone cost ~10 ms a step)."""
        ck = ("mask", id(self), dtype)
        if kv_cache is not None and ck in kv_cache:
            return kv_cache[ck]
        bias = self.music_bias(query_seconds.float(), key_seconds)
        if bias is None:
            return key_mask
        mask = bias[None]
        if key_mask is not None:
            mask = mask.masked_fill(~key_mask[:, None, None, :], float("-inf"))
        mask = mask.to(dtype)
        if kv_cache is not None:
            kv_cache[ck] = mask
        return mask

    def _banded(self, n_queries: int, key_seconds, capture: bool) -> bool:
        return (bool(self.band) and key_seconds is not None and not capture
                and n_queries * key_seconds.shape[0] > self.BAND_DENSE_MAX)

    def _band_chunks(self, ctx, query_seconds, key_seconds, key_mask, dtype, kv_cache):
        """Per chunk of queries: its span, the keys and values it reads and its additive mask. They are the same at
        every step of a sampling run, so a run (``kv_cache``) gathers them once: rebuilt at every step they cost
        about a third of a banded block's time (the distances, the band's fill, the gathers)."""
        ck = ("band", id(self), query_seconds.shape[0], dtype)
        if kv_cache is not None and ck in kv_cache:
            return kv_cache[ck]
        k, v = self.attn.keys_values(ctx, ctx, kv_cache)
        music = torch.isfinite(key_seconds)
        other = torch.nonzero(~music).flatten()
        mus_idx = torch.nonzero(music).flatten()
        mus_t = key_seconds[mus_idx]                       # ascending: music frames in order
        qs = query_seconds.float()
        chunks = []
        for a in range(0, qs.shape[0], self.BAND_CHUNK):
            b = min(a + self.BAND_CHUNK, qs.shape[0])
            lo = int(torch.searchsorted(mus_t, qs[a] - self.band))
            hi = int(torch.searchsorted(mus_t, qs[b - 1] + self.band, right=True))
            keys = torch.cat([other, mus_idx[lo:hi]])
            mask = self.music_bias(qs[a:b], key_seconds[keys])[None]
            if key_mask is not None:
                mask = mask.masked_fill(~key_mask[:, keys][:, None, None, :], float("-inf"))
            chunks.append(((a, b), k[:, :, keys], v[:, :, keys], mask.to(dtype)))
        if kv_cache is not None:
            kv_cache[ck] = chunks
        return chunks

    def _banded_attention(self, q, ctx, query_seconds, key_seconds, key_mask, kv_cache):
        """The same attention as the dense path with the band mask, in chunks of queries that each read only the
        music keys within the band (plus the null and text keys): memory and time grow with the length."""
        attn = self.attn
        qh = attn._heads(attn.to_q(q))
        outs = []
        for (a, b), k, v, mask in self._band_chunks(ctx, query_seconds, key_seconds, key_mask, qh.dtype, kv_cache):
            outs.append(nn.functional.scaled_dot_product_attention(
                qh[:, :, a:b], k, v, attn_mask=mask, dropout_p=attn.dropout if attn.training else 0.0))
        out = torch.cat(outs, dim=2)
        bsz, h, n, d = out.shape
        return attn.to_out(out.transpose(1, 2).reshape(bsz, n, h * d))

    def _query_time(self, query_seconds, dtype, kv_cache):
        """The queries' time encoding, projected: the same at every step of a run, so built once per run."""
        ck = ("qtime", id(self), query_seconds.shape[0], dtype, torch.is_autocast_enabled())
        if kv_cache is not None and ck in kv_cache:
            return kv_cache[ck]
        out = self.time_proj(seconds_embedding(query_seconds).to(dtype))
        if kv_cache is not None:
            kv_cache[ck] = out
        return out

    def forward(self, x: torch.Tensor, query_seconds: torch.Tensor, context=None, key_mask=None,
                capture: bool = False, kv_cache: dict | None = None, key_seconds: torch.Tensor | None = None):
        """``x (B, C, L)`` channels-first; ``query_seconds (L,)``; ``context (B, Lk, context_dim)``;
        ``key_seconds (Lk,)``: music keys' times (NaN elsewhere), read by ``music_locality`` blocks.

        In self-attention mode ``key_mask (B, L)`` hides padded frames. Returns ``(x, weights or None)``.
        """
        tokens = x.transpose(1, 2)
        h = self.norm(tokens)
        q = h + self._query_time(query_seconds, h.dtype, kv_cache)
        if self.self_attention:
            out, weights = self.attn(q, q, h, key_mask, capture)      # keys change every step: no cache
        elif self._banded(q.shape[1], key_seconds, capture):
            ctx = None if kv_cache is not None and id(self.attn) in kv_cache else self.norm_context(context)
            out, weights = self._banded_attention(q, ctx, query_seconds, key_seconds, key_mask, kv_cache), None
        else:
            ctx = None if kv_cache is not None and id(self.attn) in kv_cache else self.norm_context(context)
            mask = self._key_mask(query_seconds, key_seconds, key_mask, kv_cache, q.dtype)
            out, weights = self.attn(q, ctx, ctx, mask, capture, kv_cache)
        tokens = tokens + out
        tokens = tokens + self.ff(self.norm_ff(tokens))
        return tokens.transpose(1, 2), weights
