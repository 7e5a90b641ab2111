"""The attention maps the engine records, checked before the panel draws them, and brought to motion frames."""
from __future__ import annotations

import numpy as np


class AttentionError(ValueError):
    """The attention maps handed to the panel do not fit together."""


def resample_to_motion(attn: np.ndarray, stride: int, n_frames: int) -> np.ndarray:
    """``(H, Nq, La)`` at ``stride`` -> ``(H, n_frames, La)``: motion frame i reads query ``i // stride``."""
    rows = np.minimum(np.arange(n_frames) // stride, attn.shape[1] - 1)
    return attn[:, rows, :]


def checked_maps(maps, strides) -> tuple[list[dict], list[str], int, int]:
    """One window's recorded steps ``[{level: (H, Nq, La)}]`` checked against each other and ``strides``:
    ``(steps, levels, heads, audio frames)``, or :class:`AttentionError` naming what does not fit."""
    if maps is None or len(maps) == 0:
        raise AttentionError("no attention maps: the list of recorded steps is empty")
    steps = []
    levels = None
    heads = None
    n_audio = None
    for s, m in enumerate(maps):
        if not m:
            raise AttentionError(f"recorded step {s} holds no levels")
        names = list(m.keys())      # the order the engine recorded them: down the U-Net and back
        if levels is None:
            levels = names
        elif names != levels:
            raise AttentionError(f"recorded step {s} has levels {names}, step 0 has {levels}")
        d = {}
        for name in names:
            a = np.asarray(m[name])
            if not np.issubdtype(a.dtype, np.floating):
                a = a.astype(np.float32)       # float16 maps (the engine's) are kept as they are
            if a.ndim != 3:
                raise AttentionError(f"level {name!r} at step {s}: expected (heads, motion queries, audio "
                                     f"frames), got shape {a.shape}")
            if name not in strides or int(strides[name]) < 1:
                raise AttentionError(f"level {name!r} has no positive stride in the strides given")
            heads = a.shape[0] if heads is None else heads
            n_audio = a.shape[2] if n_audio is None else n_audio
            if a.shape[0] != heads:
                raise AttentionError(f"level {name!r} at step {s} has {a.shape[0]} heads, others {heads}")
            if a.shape[2] != n_audio:
                raise AttentionError(f"level {name!r} at step {s} attends to {a.shape[2]} audio frames, "
                                     f"others to {n_audio}")
            if a.shape[1] < 1:
                raise AttentionError(f"level {name!r} at step {s} has no motion queries")
            if s > 0 and a.shape != steps[0][name].shape:
                raise AttentionError(f"level {name!r} changes shape between steps: {steps[0][name].shape} "
                                     f"then {a.shape}")
            d[name] = a
        steps.append(d)
    return steps, levels, heads, n_audio
