"""Our sampler beside the denoisers users compare it with, in one run, on the same CPU and threads.

    python bench/peers.py [--threads 1] [--repeat 3] [--checkpoint DIR]

EDGE (Tseng et al., CVPR 2023) and MDM (Tevet et al., ICLR 2023) are built here at their published sizes with
random weights (speed depends on the shapes, not on the values), and sampled along their default paths for
10 seconds of dance:

- EDGE: a 49.5 M-parameter FiLM transformer decoder (latent 512, 8 layers, 8 heads, feed-forward 1024,
  rotary positions, a 2-layer encoder over the music features, Jukebox's 4800-d features as the condition),
  5-second windows (150 frames at 30 fps) of which 10 s needs three, overlapping by half and batched together;
  DDIM with 50 steps (eta 1), x0 prediction, classifier-free guidance as two passes (unconditional, then
  conditional) per step. Its Jukebox feature extraction is not counted.
- MDM: a transformer encoder (latent 512, 8 layers, 4 heads, feed-forward 1024, sequence-first as in its code),
  a timestep token and a CLIP-sized (512-d) text embedding as the condition, 200 frames (10 s at 20 fps);
  its 50-step DDPM (ancestral, cosine schedule), x0 prediction, guidance as two passes per step. CLIP is not counted.
- ours: the bundled checkpoint through ``Pipeline``, timed on the requests users make (``bench/_requests.py``):
  10 s of the demo song and of a Sectoid song far from the reference tempo (150 BPM), at the request defaults
  (``core.names``: DPM-Solver++, 14 steps spaced in log-SNR, tempo lock, foot cleanup), with no prompt, with a
  prompt and with a named style; and, as a reference row, the demo song without the lock and without a prompt.
  ``Pipeline.request`` and ``Pipeline.sample`` are timed together; the song is conditioned once, outside.

MDM's 50 guided steps and our requests take turns in each round (:func:`_requests.round_robin`), so they see the
same load; EDGE runs after them. Prints two Markdown tables: the systems (ours: the defaults on the demo song),
and each of our requests with its ratio to MDM's 50 guided steps of the same rounds: parameters, ms per denoising
step and time to the 10-second result, as the range (min-max) over ``--repeat`` runs. A benchmark prints; it
never asserts.
"""
from __future__ import annotations

import argparse
import math
import sys
import time
from itertools import pairwise

import numpy as np
from _common import load_average, machine, table  # first: it puts the repository on sys.path

# isort: split

import torch  # noqa: E402
from _requests import ratio_range, round_robin, user_requests  # noqa: E402
from torch import nn  # noqa: E402

from core.device import configure_threads  # noqa: E402
from core.pipeline import Pipeline  # noqa: E402

LATENT = 512


# --- shared pieces ---------------------------------------------------------------------------------
def sinusoidal(t: torch.Tensor, dim: int) -> torch.Tensor:
    half = dim // 2
    freqs = torch.exp(-math.log(10000) * torch.arange(half, dtype=torch.float32) / (half - 1))
    a = t.float()[:, None] * freqs[None]
    return torch.cat([a.sin(), a.cos()], dim=-1)


def rotate(x: torch.Tensor) -> torch.Tensor:
    """Rotary positions over the whole feature width (rotary-embedding-torch's rotate_queries_or_keys)."""
    n, d = x.shape[-2], x.shape[-1]
    freqs = 1.0 / (10000 ** (torch.arange(0, d, 2, dtype=torch.float32) / d))
    ang = torch.arange(n, dtype=torch.float32)[:, None] * freqs[None]
    ang = ang.repeat_interleave(2, dim=-1)
    x1, x2 = x[..., 0::2], x[..., 1::2]
    rot = torch.stack((-x2, x1), dim=-1).flatten(-2)
    return x * ang.cos() + rot * ang.sin()


def n_params(m: nn.Module) -> int:
    return sum(p.numel() for p in m.parameters())


# --- EDGE ----------------------------------------------------------------------------------------------
class FiLM(nn.Module):
    def __init__(self, dim):
        super().__init__()
        self.block = nn.Sequential(nn.Mish(), nn.Linear(dim, dim * 2))

    def forward(self, x, cond):
        scale, shift = self.block(cond)[:, None].chunk(2, dim=-1)
        return (scale + 1) * x + shift


class EdgeDecoderLayer(nn.Module):
    """EDGE's FiLMTransformerDecoderLayer (norm first): rotary self-attention, cross-attention to the music,
    feed-forward, each modulated by FiLM from the timestep."""

    def __init__(self, d=LATENT, heads=8, ff=1024):
        super().__init__()
        self.self_attn = nn.MultiheadAttention(d, heads, batch_first=True)
        self.cross_attn = nn.MultiheadAttention(d, heads, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(d, ff), nn.GELU(), nn.Linear(ff, d))
        self.norm1, self.norm2, self.norm3 = nn.LayerNorm(d), nn.LayerNorm(d), nn.LayerNorm(d)
        self.film1, self.film2, self.film3 = FiLM(d), FiLM(d), FiLM(d)

    def forward(self, x, memory, t):
        h = self.norm1(x)
        qk = rotate(h)
        x = x + self.film1(self.self_attn(qk, qk, h, need_weights=False)[0], t)
        h = self.norm2(x)
        x = x + self.film2(self.cross_attn(h, memory, memory, need_weights=False)[0], t)
        x = x + self.film3(self.ff(self.norm3(x)), t)
        return x


class EdgeEncoderLayer(nn.Module):
    """The music encoder's layer: rotary self-attention and feed-forward (norm first)."""

    def __init__(self, d=LATENT, heads=8, ff=1024):
        super().__init__()
        self.attn = nn.MultiheadAttention(d, heads, batch_first=True)
        self.ff = nn.Sequential(nn.Linear(d, ff), nn.GELU(), nn.Linear(ff, d))
        self.norm1, self.norm2 = nn.LayerNorm(d), nn.LayerNorm(d)

    def forward(self, x):
        h = self.norm1(x)
        qk = rotate(h)
        x = x + self.attn(qk, qk, h, need_weights=False)[0]
        return x + self.ff(self.norm2(x))


class EdgeDenoiser(nn.Module):
    def __init__(self, features=151, cond_dim=4800, seq_len=150, d=LATENT, layers=8):
        super().__init__()
        self.input_projection = nn.Linear(features, d)
        self.cond_projection = nn.Linear(cond_dim, d)
        self.cond_encoder = nn.Sequential(EdgeEncoderLayer(d), EdgeEncoderLayer(d))
        self.time_mlp = nn.Sequential(nn.Linear(d, d * 4), nn.Mish())
        self.to_time_cond = nn.Linear(d * 4, d)
        self.to_time_tokens = nn.Linear(d * 4, d * 2)
        self.null_cond_embed = nn.Parameter(torch.randn(1, seq_len, d))
        self.null_cond_hidden = nn.Parameter(torch.randn(1, d))
        self.norm_cond = nn.LayerNorm(d)
        self.non_attn_cond_projection = nn.Sequential(nn.LayerNorm(d), nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.decoder = nn.ModuleList(EdgeDecoderLayer(d) for _ in range(layers))
        self.final_layer = nn.Linear(d, features)

    def forward(self, x, cond, t, unconditional: bool):
        b = x.shape[0]
        x = self.input_projection(x)
        c = self.cond_encoder(self.cond_projection(cond))
        if unconditional:
            c = self.null_cond_embed.expand(b, -1, -1)
        hidden = self.non_attn_cond_projection(c.mean(dim=-2))
        if unconditional:
            hidden = self.null_cond_hidden.expand(b, -1)
        tt = self.time_mlp(sinusoidal(t, LATENT))
        t_hidden = self.to_time_cond(tt) + hidden
        t_tokens = self.to_time_tokens(tt).view(b, 2, LATENT)
        memory = self.norm_cond(torch.cat([c, t_tokens], dim=-2))
        for layer in self.decoder:
            x = layer(x, memory, t_hidden)
        return self.final_layer(x)


def cosine_abar(T=1000, s=0.008):
    steps = torch.arange(T + 1, dtype=torch.float64) / T
    f = torch.cos((steps + s) / (1 + s) * math.pi / 2) ** 2
    betas = (1 - f[1:] / f[:-1]).clamp(max=0.999)
    return torch.cumprod(1 - betas, dim=0).float()


def edge_sample(model, windows=3, frames=150, steps=50, guidance=2.0, seed=0, step_times=None):
    """EDGE's long_ddim_sample: windows batched, each step two passes, x0 prediction, DDIM eta 1, and the
    first half of each window replaced by the second half of the previous one (its long-form consistency)."""
    g = torch.Generator().manual_seed(seed)
    abar = cosine_abar()
    cond = torch.randn(windows, frames, 4800, generator=g)
    x = torch.randn(windows, frames, 151, generator=g)
    times = torch.linspace(-1, 999, steps + 1).long().flip(0)
    half = frames // 2
    for t, t_next in pairwise(times):
        t0 = time.perf_counter()
        tb = torch.full((windows,), int(t))
        unc = model(x, cond, tb, unconditional=True)
        con = model(x, cond, tb, unconditional=False)
        x0 = unc + guidance * (con - unc)
        a = abar[t]
        eps = (x - a.sqrt() * x0) / (1 - a).sqrt()
        if t_next < 0:
            x = x0
        else:
            a_next = abar[t_next]
            sigma = ((1 - a / a_next) * (1 - a_next) / (1 - a)).sqrt()      # eta = 1
            c = (1 - a_next - sigma ** 2).sqrt()
            x = x0 * a_next.sqrt() + c * eps + sigma * torch.randn(x.shape, generator=g)
        x[1:, :half] = x[:-1, half:]
        if step_times is not None:
            step_times.append(time.perf_counter() - t0)
    return x


# --- MDM -----------------------------------------------------------------------------------------------
class MdmDenoiser(nn.Module):
    """MDM's MDM class, trans_enc architecture: a timestep+text token before the frames, sequence first."""

    def __init__(self, features=263, d=LATENT, layers=8, heads=4, ff=1024, clip_dim=512, max_len=5000):
        super().__init__()
        self.input_process = nn.Linear(features, d)
        pe = torch.zeros(max_len, d)
        pos = torch.arange(max_len, dtype=torch.float32)[:, None]
        div = torch.exp(torch.arange(0, d, 2).float() * (-math.log(10000.0) / d))
        pe[:, 0::2], pe[:, 1::2] = torch.sin(pos * div), torch.cos(pos * div)
        self.register_buffer("pe", pe[:, None])                         # (max_len, 1, d)
        self.time_embed = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
        self.embed_text = nn.Linear(clip_dim, d)
        layer = nn.TransformerEncoderLayer(d, heads, ff, dropout=0.1, activation="gelu")
        self.encoder = nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)
        self.output_process = nn.Linear(d, features)

    def forward(self, x, t, text, unconditional: bool):
        # x (B, frames, features) -> sequence first, as MDM's code
        emb = self.time_embed(self.pe[t].squeeze(1))                      # (B, d)
        if not unconditional:
            emb = emb + self.embed_text(text)
        h = self.input_process(x).transpose(0, 1)                          # (frames, B, d)
        seq = torch.cat([emb[None], h], dim=0)
        seq = seq + self.pe[: seq.shape[0]]
        out = self.encoder(seq)[1:]
        return self.output_process(out).transpose(0, 1)


def mdm_betas(T=50, max_beta=0.999):
    """MDM's default noise schedule: guided-diffusion's cosine betas over its T diffusion steps."""
    def f(u):
        return math.cos((u + 0.008) / 1.008 * math.pi / 2) ** 2
    betas = torch.tensor([min(1 - f((i + 1) / T) / f(i / T), max_beta) for i in range(T)], dtype=torch.float64)
    return betas, torch.cumprod(1 - betas, dim=0)


def mdm_sample(model, frames=200, steps=50, guidance=2.5, seed=0, step_times=None):
    """MDM's p_sample_loop for its 50-step model: x0 prediction, guidance as two passes, ancestral DDPM."""
    g = torch.Generator().manual_seed(seed)
    betas, abar = mdm_betas(steps)
    abar_prev = torch.cat([torch.ones(1, dtype=torch.float64), abar[:-1]])
    text = torch.randn(1, 512, generator=g)
    x = torch.randn(1, frames, 263, generator=g)
    for t in reversed(range(steps)):
        t0 = time.perf_counter()
        tb = torch.tensor([t])
        con = model(x, tb, text, unconditional=False)
        unc = model(x, tb, text, unconditional=True)
        x0 = unc + guidance * (con - unc)
        c0 = float(betas[t] * abar_prev[t].sqrt() / (1 - abar[t]))
        ct = float((1 - abar_prev[t]) * (1 - betas[t]).sqrt() / (1 - abar[t]))
        mean = c0 * x0 + ct * x
        if t > 0:
            var = float(betas[t] * (1 - abar_prev[t]) / (1 - abar[t]))
            x = mean + math.sqrt(var) * torch.randn(x.shape, generator=g)
        else:
            x = mean
        if step_times is not None:
            step_times.append(time.perf_counter() - t0)
    return x


def measure(run, repeat: int):
    totals, per_step = [], []
    run([])                                             # warm-up: first-call allocations, caches
    for _ in range(repeat):
        steps = []
        t0 = time.perf_counter()
        run(steps)
        totals.append(time.perf_counter() - t0)
        per_step.append(float(np.median(steps)))
    return totals, per_step


def _range(values, scale=1.0, fmt="{:.2f}"):
    lo, hi = min(values) * scale, max(values) * scale
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}-{fmt.format(hi)}"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=1, help="torch threads for every system (default 1)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--checkpoint", default=None, help="ours: default the bundled demo model")
    ap.add_argument("--precision", default="fp32", choices=["fp32", "bf16"], help="ours only (default fp32)")
    args = ap.parse_args()
    configure_threads(args.threads)
    torch.manual_seed(0)
    pipe = Pipeline.from_checkpoint(args.checkpoint, device="cpu", precision=args.precision)
    edge, mdm = EdgeDenoiser().eval(), MdmDenoiser().eval()
    # the songs conditioned and the prompts encoded here (the warm-up round), outside the timing, as the peers'
    # CLIP and Jukebox features are
    requests, notes = user_requests(pipe)
    from _requests import describe
    shapes = [describe(pipe, u) for u in requests]
    load_start = load_average()

    steps: dict[str, list[list[float]]] = {}

    def recorded(name, fn):
        def run():
            s = []
            fn(s)
            steps.setdefault(name, []).append(s)
        return run

    jobs = {"MDM": recorded("MDM", lambda s: mdm_sample(mdm, step_times=s))}
    for i, u in enumerate(requests):
        jobs[i] = recorded(i, lambda s, u=u: u.run(pipe, s))
    with torch.inference_mode():
        totals = round_robin(jobs, args.repeat)
        edge_totals, edge_steps = measure(lambda s: edge_sample(edge, step_times=s), args.repeat)

    def per_step(name):
        return [float(np.median(s)) for s in steps[name][1:]]          # the warm-up round's dropped

    ours = totals[0]                     # the defaults on the demo song: the app's first dance to its song
    first = requests[0]
    rows = []
    for name, params, how, ms, tot in (
            ("EDGE", n_params(edge), "DDIM 50 steps, guidance as two passes, three 5 s windows batched (3 x 150 frames)",
             edge_steps, edge_totals),
            ("MDM", n_params(mdm), "DDPM 50 steps, guidance as two passes (1 x 200 frames)", per_step("MDM"),
             totals["MDM"]),
            ("ours", pipe.model.n_parameters(), f"DPM-Solver++ {first.make(pipe).settings.steps} steps, the "
             f"defaults on the demo song: tempo lock, {shapes[0][0]} frames at reference tempo, {shapes[0][1]} "
             f"row(s) a step, {args.precision}", per_step(0), ours)):
        # EDGE ran after the rounds: its range against ours' whole range; MDM took turns with ours: round by round
        ratio = "1x" if name == "ours" else f"{ratio_range(tot, ours, paired=name == 'MDM')} ours"
        rows.append([name, f"{params / 1e6:.2f} M", how, _range(ms, 1e3, "{:.0f}"), _range(tot), ratio])
    print(f"# Peers: 10 s of dance on this CPU\n\ncommand: `python bench/peers.py {' '.join(sys.argv[1:])}`\n\n"
          f"machine: {machine()}; {args.repeat} runs after a warm-up; random weights for EDGE and MDM (their "
          f"published sizes), the bundled checkpoint for ours\n\nat the start: {load_start}; at the end: "
          f"{load_average()}\n")
    print(table(["system", "parameters", "sampling path", "ms per step", "total (s)", "total vs ours"], rows))
    print("\n## Our requests beside MDM's 50 guided steps, taking turns in the same rounds\n")
    rows = [["MDM-sized denoiser (the baseline)", "-", "DDPM 50 steps, guidance as two passes", "200", "2",
             _range(per_step("MDM"), 1e3, "{:.0f}"), _range(totals["MDM"]), "1x"]]
    for i, (u, (frames, n_rows)) in enumerate(zip(requests, shapes, strict=True)):
        rows.append([f"ours: {u.what}", u.song, f"DPM-Solver++ {u.make(pipe).settings.steps} steps", frames, n_rows,
                     _range(per_step(i), 1e3, "{:.0f}"), _range(totals[i]), ratio_range(totals["MDM"], totals[i], paired=True)])
    print(table(["request", "song", "sampling path", "frames generated", "rows a step", "ms per step", "total (s)",
                 "MDM's time / this (round by round)"], rows))
    print("\nours: `Pipeline.request` and `Pipeline.sample` timed together, the song conditioned once outside; "
          "frames generated: at the reference tempo where the lock is on (10 s of song is 300 frames).")
    for n in notes:
        print(f"\n{n}")
    print("\nNot counted: EDGE's Jukebox features, MDM's CLIP, our text encoder's first encoding of each prompt "
          "(each encoded once, outside the timing).")


if __name__ == "__main__":
    main()
