"""The same music out of time, for the music-use test: a dance that follows its song aligns with its beats
better than a dance generated for the same song shuffled in time."""
from __future__ import annotations

import numpy as np

from core.evaluation.errors import EvaluationError
from core.features.audio import AUDIO_FPS

SHUFFLES = ("blocks", "shift")


def shuffle_music(mel: np.ndarray, beats_ctx: np.ndarray, mode: str, seed: int, block_s: float = 0.5,
                  audio_fps: float = AUDIO_FPS) -> tuple[np.ndarray, np.ndarray, dict]:
    """The same music out of time: ``(mel', beats', info)``.

    ``beats_ctx`` are beat times on the mel window's clock (0 = mel frame 0); ``beats'`` are where those
    beats went in ``mel'`` (for the real motion's chance-level BAS). ``"blocks"``: mel blocks of ``block_s``
    seconds (rounded to whole mel frames) randomly permuted (never the identity when there are >= 2 blocks);
    ``"shift"``: ``np.roll`` by ``(k + 1/2)`` median beat periods, k a random whole number.
    """
    mel = np.asarray(mel, dtype=np.float32)
    la = mel.shape[0]
    rng = np.random.default_rng([int(seed), 0x5A0F])
    frames = np.asarray(beats_ctx, dtype=np.float64) * audio_fps
    if mode == "blocks":
        b = max(1, int(round(block_s * audio_fps)))
        n_blocks = int(np.ceil(la / b))
        perm = np.arange(n_blocks)
        if n_blocks >= 2:
            while np.array_equal(perm, np.arange(n_blocks)):
                perm = rng.permutation(n_blocks)
        padded = np.concatenate([mel, np.repeat(mel[-1:], n_blocks * b - la, axis=0)])
        out = padded.reshape(n_blocks, b, -1)[perm].reshape(n_blocks * b, -1)[:la]
        where = np.empty(n_blocks, dtype=np.int64)
        where[perm] = np.arange(n_blocks)            # input block -> its output position
        # Mel frame k is centred on k / fps, so a beat travels with the block of its nearest frame.
        src = np.clip((np.round(frames) // b).astype(np.int64), 0, n_blocks - 1)
        moved = frames + (where[src] - src) * b
        info = {"mode": "blocks", "block_frames": b, "block_seconds": b / audio_fps,
                "description": f"mel frames permuted in random blocks of {b} frames ({b / audio_fps:.3f} s)"}
    elif mode == "shift":
        period = float(np.median(np.diff(beats_ctx))) if np.size(beats_ctx) >= 2 else 0.5
        max_beats = max(1, int(la / audio_fps / period) - 1)
        k = int(rng.integers(0, max_beats))
        off = int(round((k + 0.5) * period * audio_fps)) % max(la, 1)
        out = np.roll(mel, off, axis=0)
        moved = (frames + off) % la
        info = {"mode": "shift", "offset_frames": off, "offset_seconds": off / audio_fps,
                "description": f"mel rolled circularly by {off} frames ({off / audio_fps:.3f} s = "
                               f"{k} + 1/2 beat periods of {period:.3f} s)"}
    else:
        raise EvaluationError(f"unknown shuffle {mode!r}; choose one of {', '.join(SHUFFLES)}")
    moved = np.sort(moved[(moved >= 0) & (moved < la)]) / audio_fps
    return np.ascontiguousarray(out), moved, info
