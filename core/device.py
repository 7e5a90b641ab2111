"""Device choice and torch's CPU threads, set once per process.

Creating thread pools per request oversubscribes the cores, so the threads are configured a single time
by whoever owns torch (the CLI, or the app's one long-lived worker thread).
"""
from __future__ import annotations

import os

import torch

_threads_configured: int | None = None


def resolve_device(name: str = "auto") -> torch.device:
    """``auto`` picks CUDA, then Apple MPS, then the CPU. An explicit but unavailable device is an error."""
    name = (name or "auto").lower()
    if name == "auto":
        if torch.cuda.is_available():
            return torch.device("cuda")
        if getattr(torch.backends, "mps", None) is not None and torch.backends.mps.is_available():
            return torch.device("mps")
        return torch.device("cpu")
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ValueError(f"device {name!r} was asked for, but this torch build sees no CUDA GPU; use --device cpu")
    if name == "mps" and not (getattr(torch.backends, "mps", None) and torch.backends.mps.is_available()):
        raise ValueError("device 'mps' was asked for, but Apple MPS is not available here; use --device cpu")
    try:
        return torch.device(name)
    except RuntimeError:
        raise ValueError(f"unknown device {name!r}; use auto, cpu, cuda, cuda:N or mps") from None


def default_threads() -> int:
    """The cores not already busy: ``cores - load average``, rounded, at least 1 (all cores where the load
    average is unknown). torch's OpenMP threads spin while they wait for each other, so a thread on a core that
    another process keeps busy stalls every operation: on 2 cores shared with training runs, ``mofusion sample``
    took 47 s with 2 threads and 8 s with 1."""
    cores = os.cpu_count() or 1
    try:
        load = os.getloadavg()[0]
    except (OSError, AttributeError):
        return cores
    return max(1, min(cores, int(cores - load + 0.5)))


def configure_threads(n: int | None = None) -> int:
    """Set torch's intra-op threads once (default: :func:`default_threads`); later calls keep the first
    setting. ``MOFUSION_THREADS`` overrides both."""
    global _threads_configured
    if _threads_configured is not None:
        return _threads_configured
    env = os.environ.get("MOFUSION_THREADS")
    n = int(env) if env else (n or default_threads())
    torch.set_num_threads(max(1, n))
    try:
        torch.set_num_interop_threads(1)
    except RuntimeError:
        pass  # already fixed by earlier parallel work in this process; the intra-op setting is what matters
    _threads_configured = torch.get_num_threads()
    return _threads_configured


def cpu_bf16_fast() -> bool:
    """True where the CPU has native bfloat16 matrix units (AMX or AVX512-BF16): there bf16 autocast speeds up
    training by about a third (measured 0.61 -> 0.44 s per demo-model step); elsewhere it would be slower."""
    probes = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    for name in probes:
        fn = getattr(torch.cpu, name, None)
        try:
            if fn is not None and fn():
                return True
        except RuntimeError:
            continue
    return False
