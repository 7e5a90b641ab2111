"""Tempo-locked generation: the time map, the warp there and back, pins exact, through the pipeline."""
from __future__ import annotations

import numpy as np
import pytest

from core.diffusion import Constraint
from core.diffusion.tempo_lock import RATE_RANGE, local_rates, resample_frames, time_map, warp_constraint
from core.evaluation.dance import click_music
from core.io.checkpoint import save_checkpoint
from core.model import MoFusionUNet
from core.pipeline import Pipeline
from core.testing import rest_pose, tiny_config


@pytest.fixture(scope="module")
def pipe(tmp_path_factory):
    import torch
    ucfg, config = tiny_config(rhythm_dim=32)
    config["conditioning"]["style_tempo"] = {"all": 100.0, "waltz": 90.0}
    config["conditioning"]["styles"] = {"waltz": "a waltz"}
    torch.manual_seed(0)
    path = save_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny", MoFusionUNet(ucfg).state_dict(), config)
    return Pipeline.from_checkpoint(path, device="cpu")


def test_the_map_runs_at_the_songs_tempo_over_the_reference():
    beats = np.arange(0.0, 30.0, 60.0 / 120.0)           # 120 BPM against a 100 BPM reference: 1.2x
    tm = time_map(beats, 5.0, 300, 30.0, 100.0)
    # the song is heard at 1 / 1.2 of its speed at reference time, where it has 1.2x the frames
    np.testing.assert_allclose(tm.rates, 1 / 1.2, rtol=1e-6)
    assert tm.n_ref == int(np.floor(299 * 1.2)) + 1
    np.testing.assert_allclose(tm.ref_frames, np.arange(300) * 1.2, atol=1e-6)
    np.testing.assert_allclose(tm.song_times, np.arange(tm.n_ref) / 30.0 / 1.2, atol=1e-6)
    # far from the reference the rate is clipped; without beats there is no warp
    assert local_rates(np.arange(0, 30, 60 / 300.0), [10.0], 100.0)[0] == RATE_RANGE[1]
    assert local_rates([], [1.0, 2.0], 100.0).tolist() == [1.0, 1.0]


def test_a_tempo_change_inside_the_song_changes_the_rate():
    beats = np.concatenate([np.arange(0, 10, 0.6), np.arange(10, 20, 0.4)])      # 100 then 150 BPM
    r = local_rates(beats, [3.0, 17.0], 100.0)
    np.testing.assert_allclose(r, [1.0, 1.5], rtol=1e-6)


def test_pins_land_on_their_reference_frames():
    tm = time_map(np.arange(0.0, 30.0, 0.5), 0.0, 90, 30.0, 80.0)    # 120 vs 80 BPM: 1.5x, 134 reference frames
    ref = np.repeat(rest_pose()[None], 90, axis=0)
    ref[:, :, 0] += np.arange(90)[:, None] * 0.01
    c = warp_constraint(Constraint.keyframes(ref, [0, 45, 89]), tm)
    assert c.mask.shape[0] == tm.n_ref and c.mask.any(axis=1).sum() == 3
    k = int(np.round(tm.ref_frames[45]))
    np.testing.assert_allclose(c.values[k], ref[45])
    x = np.arange(10.0)[None, :, None]
    np.testing.assert_allclose(resample_frames(x, [0.5, 9.5], axis=1)[0, :, 0], [0.5, 9.0])


def test_a_tempo_locked_dance_keeps_the_songs_length_and_its_pins(pipe):
    music = click_music(150.0, 120)
    assert pipe.tempo_lock_available and pipe.reference_tempo("a waltz") == 90.0
    assert pipe.reference_tempo("something else") == 100.0
    ref = np.repeat(rest_pose()[None], 120, axis=0)
    ref[:, :, 2] += np.linspace(0, 0.5, 120)[:, None]
    keys = [0, 50, 119]
    req = pipe.request(120, music=music, steps=3, tempo_lock=True, plant_feet=True,
                       constraint=Constraint.keyframes(ref, keys))
    assert req.tempo_lock.time_map.n_ref == int(np.floor(119 * 1.5)) + 1
    steps = []
    gen = pipe.stream(req)
    while True:
        try:
            steps.append(next(gen))
        except StopIteration as stop:
            out = stop.value
            break
    # 179 reference frames are longer than the tiny model's window: generated window by window, each step's
    # preview the whole dance on the song's clock
    assert len(steps) > 3 and all(s.preview.shape == (1, 120, 22, 3) for s in steps)
    assert out.positions.shape == (1, 120, 22, 3)
    np.testing.assert_allclose(out.positions[0, keys], ref[keys], atol=1e-5)


def test_the_sampler_alone_refuses_a_tempo_locked_request(pipe):
    from core.diffusion.sampler import sample
    req = pipe.request(60, music=click_music(120.0, 60), steps=2, tempo_lock=True)
    with pytest.raises(ValueError, match="Pipeline.stream"):
        sample(pipe.model, pipe.schedule, pipe.normalizer, req)


def test_tempo_lock_is_the_default_where_the_model_knows_its_tempi(pipe, monkeypatch):
    music = click_music(150.0, 60)
    assert pipe.request(60, music=music, steps=2).tempo_lock is not None
    assert pipe.request(60, music=music, steps=2, tempo_lock=False).tempo_lock is None
    assert pipe.request(60, steps=2).tempo_lock is None                  # no music: nothing to lock to
    monkeypatch.delitem(pipe.config["conditioning"], "style_tempo")
    assert not pipe.tempo_lock_available
    req = pipe.request(60, music=music, steps=2)                         # the default, on a model without tempi
    assert req.tempo_lock is None and req.music is not None


def test_a_tempo_locked_dance_reports_no_attention_maps(pipe):
    # its maps would be on the reference clock: drawn on the song's they would be misplaced
    req = pipe.request(60, music=click_music(150.0, 60), steps=2, capture_attention=True)
    assert req.tempo_lock is not None
    steps = list(pipe.stream(req))
    assert steps and all(s.attention is None for s in steps)
    unlocked = list(pipe.stream(pipe.request(60, music=click_music(150.0, 60), steps=2, capture_attention=True,
                                             tempo_lock=False)))
    assert any(s.attention is not None for s in unlocked)
