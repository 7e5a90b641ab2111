"""Training crops carry the rhythm channels of their music, stretched with tempo augmentation."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.dataset import MotionMusicDataset, PairedExample, collate
from core.features.audio import log_mel
from core.features.rhythm import FEATURE_NAMES, RHYTHM_DIM, rhythm_track
from core.testing import rest_pose

TEMPO = FEATURE_NAMES.index("tempo")


def _example(with_track: bool) -> PairedExample:
    sr, seconds, bpm = 16000, 20.0, 120.0
    y = np.zeros(int(sr * seconds), np.float32)
    beats = np.arange(0.0, seconds - 0.1, 60.0 / bpm)
    for b in beats:
        y[int(b * sr):int(b * sr) + 160] = 0.5
    n = int(seconds * 30) - 30
    pos = np.repeat(rest_pose()[None], n, axis=0)
    pos[:, :, 0] += np.sin(np.arange(n) / 10.0)[:, None] * 0.1
    mel = log_mel(y, sr)
    return PairedExample(positions=pos, texts=["a dance"], clip_name="clicks", mel=mel, music_beats_in_span=beats,
                         rhythm=rhythm_track(y, sr, beats, mel) if with_track else None)


@pytest.mark.parametrize("with_track", [True, False])
def test_crops_hear_the_tempo_they_are_played_at(with_track):
    ex = _example(with_track)
    text_only = PairedExample(positions=ex.positions, texts=["a walk"], clip_name="walk")
    ds = MotionMusicDataset([ex, text_only], window=64, tempo_p=1.0, tempo_range=(0.8, 1.25), rhythm=True,
                            samples_per_epoch=40)
    seen = []
    for i in range(40):
        item = ds[i]
        assert item["rhythm"].shape == (64, RHYTHM_DIM)
        if item["has_music"]:
            bpm = 120 * 2 ** float(item["rhythm"][:, TEMPO].mean())
            seen.append(bpm / item["tempo"])
        else:
            assert float(item["rhythm"].abs().max()) == 0.0
    assert seen and np.allclose(seen, 120.0, rtol=1e-3)     # the tempo channel is the song's tempo times the rate
    assert collate([ds[0], ds[1]])["rhythm"].shape == (2, 64, RHYTHM_DIM)
    assert "rhythm" not in MotionMusicDataset([ex], window=64)[0]
