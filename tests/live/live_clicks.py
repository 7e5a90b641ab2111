"""Click tracks for the live tests (made in the test, so nothing is downloaded)."""
from __future__ import annotations

import numpy as np
import soundfile as sf


def click_track(path, parts=((90, 12.0), (150, 12.0)), sr=44100):
    """Clicks (30 ms, 1.5 kHz) at each part's BPM for its seconds, one part after the other, as 16-bit WAV."""
    t = np.arange(int(0.03 * sr)) / sr
    click = (0.8 * np.sin(2 * np.pi * 1500 * t) * np.exp(-t * 120)).astype(np.float32)
    out = []
    for bpm, secs in parts:
        y = np.zeros(int(secs * sr), np.float32)
        for b in np.arange(0.0, secs - 1e-9, 60.0 / bpm):
            i = int(round(b * sr))
            y[i:i + click.size] += click[:y.size - i]
        out.append(y)
    sf.write(str(path), np.concatenate(out), sr, subtype="PCM_16")
    return path


def click_times(y: np.ndarray, sr: int) -> np.ndarray:
    """Onsets of the clicks in ``y``: where the amplitude first exceeds a third of the peak after 0.2 s of quiet."""
    a = np.abs(np.asarray(y, np.float64))
    if a.size == 0 or a.max() <= 0:
        return np.zeros(0)
    hits = np.nonzero(a > a.max() / 3)[0]
    keep = hits[np.concatenate([[True], np.diff(hits) > 0.2 * sr])]
    return keep / sr
