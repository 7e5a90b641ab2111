"""Tempo-locked generation: the time map, the warp there and back, pins exact, through the pipeline."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from core.diffusion import Constraint
from core.diffusion.tempo_lock import (
    RATE_RANGE,
    local_rates,
    resample_frames,
    running_median,
    time_map,
    warp_constraint,
)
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


def test_the_running_median_of_the_beat_intervals_is_the_windows_own():
    """The vectorised median equals each window's (cut at the ends), for songs shorter and longer than a window."""
    rng = np.random.default_rng(3)
    for n in (*range(0, 20), 500):
        d = 0.4 + 0.1 * rng.standard_normal(n)
        for half in (0, 1, 4):
            want = np.array([np.median(d[max(0, i - half):i + half + 1]) for i in range(n)])
            np.testing.assert_array_equal(running_median(d, half), want)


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
    assert pipe.checkpoint_config.tempo_lock_available and pipe.reference_tempo("a waltz") == 90.0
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
    # 179 reference frames are longer than the tiny model's window: generated window by window, each reported as
    # a window of the song's frames, the windows covering the song from its first frame to its last
    assert len(steps) > 3 and all(s.step.preview.shape == (1, s.n_frames, 22, 3) for s in steps)
    spans = sorted({(s.start_frame, s.start_frame + s.n_frames) for s in steps})
    assert spans[0][0] == 0 and spans[-1][1] == 120
    assert all(a1 < b0 < b1 for (_, b0), (a1, b1) in zip(spans, spans[1:], strict=False))    # each overlaps the last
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
    monkeypatch.setattr(pipe, "checkpoint_config", dataclasses.replace(pipe.checkpoint_config, style_tempo={}))
    assert not pipe.checkpoint_config.tempo_lock_available
    req = pipe.request(60, music=music, steps=2)                         # the default, on a model without tempi
    assert req.tempo_lock is None and req.music is not None


def test_a_named_style_is_a_prompt_at_its_styles_tempo(pipe, monkeypatch):
    """Issue 31: what a named style's request costs beyond a prompt's is its length. The same guidance rows, each
    prompt encoded once however often it is asked, and the frames made at the style's reference tempo: a song at
    140 BPM is 1.4x the reference of all the dances (100) and 1.56x the waltz's (90)."""
    from core.diffusion.guidance import plan_guidance
    from core.features.text import _CachedEncoder

    class Counting(_CachedEncoder):
        dim, name = 384, "counting"

        def __init__(self):
            super().__init__()
            self.encoded = []

        def _forward(self, texts):
            self.encoded += texts
            return [np.ones((3, self.dim), np.float32) for _ in texts]

    encoder = Counting()
    monkeypatch.setattr(pipe, "_text_encoder", encoder)
    music = click_music(140.0, 60)
    reqs = {text: [pipe.request(60, music=music, text=text, steps=2) for _ in range(3)]
            for text in ("a person dances", "a waltz")}
    assert encoder.encoded == ["a person dances", "a waltz"]
    plans = {plan_guidance(pipe.has_music, r.text is not None, r.settings.guidance_music, r.settings.guidance_text)
             for rs in reqs.values() for r in rs}
    assert len(plans) == 1 and next(iter(plans)).n_passes == 2
    n_ref = {text: rs[0].tempo_lock.time_map.n_ref for text, rs in reqs.items()}
    assert n_ref["a person dances"] == pytest.approx(60 * 1.4, abs=2)
    assert n_ref["a waltz"] == pytest.approx(60 * 140.0 / 90.0, abs=2)


def test_a_tempo_locked_dance_reports_its_attention_on_the_songs_clock(pipe):
    # generated at reference time (100 BPM for a 150 BPM song: 1.5x the frames), the maps come back with one
    # query per song frame and one music key per song mel frame
    from core.features.audio import mel_frames_for
    req = pipe.request(60, music=click_music(150.0, 60), steps=2, capture_attention=True)
    assert req.tempo_lock is not None and req.tempo_lock.time_map.n_ref > 80
    steps = list(pipe.stream(req))
    assert steps and all(s.attention is not None for s in steps)
    att = steps[-1].attention
    music = att.music_attention()
    assert music.shape == (60, mel_frames_for(60, pipe.fps))
    assert att.layout["music"][1] - att.layout["music"][0] == music.shape[1]
    # each frame's weights still sum to one over all its keys, as the network's softmax gave them
    for level, m in att.maps.items():
        np.testing.assert_allclose(m.sum(-1).numpy(), 1.0, atol=1e-4, err_msg=level)
    unlocked = list(pipe.stream(pipe.request(60, music=click_music(150.0, 60), steps=2, capture_attention=True,
                                             tempo_lock=False)))
    assert any(s.attention is not None for s in unlocked)


def _capture(weights_of_row, n_rows: int, n_keys: int):
    import torch

    from core.model.capture import AttentionCapture
    w = torch.zeros(1, 1, n_rows, 1 + n_keys)
    w[0, 0, :, 0] = 0.2                                             # the null key keeps a fifth
    for r in range(n_rows):
        w[0, 0, r, 1 + min(weights_of_row(r), n_keys - 1)] = 0.8
    return AttentionCapture(maps={"up0": w}, stride={"up0": 1}, layout={"null": (0, 1), "music": (1, 1 + n_keys)})


def test_the_attention_ridge_lies_on_the_songs_clock():
    """A song at 1.25x the reference tempo, generated at reference time. (1) A map whose reference frames listen
    to the music heard at the same reference instant must, on the song's clock, have each song frame listening
    at its own time. (2) A map whose frames listen to the nearest beat must have its ridge on the song's beats;
    read without the time map, its keys sit on the reference's 0.6 s grid, off the song's 0.48 s beats."""
    from core.diffusion.tempo_lock import song_clock_attention
    from core.features.audio import AUDIO_FPS
    fps, n, start = 30.0, 300, 3.0
    beats = np.arange(0.0, 40.0, 60.0 / 125.0)
    tm = time_map(beats, start, n, fps, 100.0)
    assert tm.n_ref == pytest.approx(n * 1.25, abs=2)
    n_keys = int(np.ceil(tm.n_ref * AUDIO_FPS / fps))
    diagonal = _capture(lambda r: int(round(r * AUDIO_FPS / fps)), tm.n_ref, n_keys)
    music = song_clock_attention(diagonal, tm, AUDIO_FPS).music_attention()
    assert music.shape[0] == n
    offset = np.abs(np.argmax(music, axis=1) / AUDIO_FPS - np.arange(n) / fps)
    assert np.median(offset) <= 0.05 and offset.max() <= 0.1

    song_beats = beats[(beats >= start) & (beats - start <= tm.song_times[-1])] - start
    ref_beats = np.interp(song_beats, tm.song_times, np.arange(tm.n_ref) / fps)   # 0.6 s apart at reference time
    np.testing.assert_allclose(np.diff(ref_beats), 0.6, atol=0.01)
    on_beat = _capture(lambda r: int(round(ref_beats[np.argmin(np.abs(ref_beats - r / fps))] * AUDIO_FPS)),
                       tm.n_ref, n_keys)

    def ridge_to_beats(att, rows):
        ridge = np.argmax(att.music_attention()[:rows], axis=1) / AUDIO_FPS
        return np.array([np.min(np.abs(song_beats - t)) for t in ridge])

    mapped = song_clock_attention(on_beat, tm, AUDIO_FPS)
    assert np.median(ridge_to_beats(mapped, n)) <= 1.0 / AUDIO_FPS + 1e-9
    assert np.median(ridge_to_beats(on_beat, n)) > 0.06                # the check can fail: unmapped, it does
    np.testing.assert_allclose(mapped.maps["up0"][0, 0, :, 0].numpy(), 0.2, atol=1e-6)


def test_a_long_locked_dances_windows_have_their_ridge_on_the_songs_beats(pipe):
    """A song at 1.25x the reference tempo, longer than 1.5 of the tiny model's windows at reference time: made
    window by window there. Each window's maps, replaced by a ridge on the nearest beat as heard at reference time,
    must come back through the window's part of the time map with the ridge on the song's beats, placed at the
    window's song start."""
    import dataclasses

    from core.diffusion.long import LongProgress
    from core.diffusion.tempo_lock import locked_stream
    from core.features.audio import AUDIO_FPS
    n = 150
    music = click_music(125.0, n)
    req = pipe.request(n, music=music, steps=2, capture_attention=True)
    tm = req.tempo_lock.time_map
    assert tm.n_ref > 1.5 * pipe.window
    song_beats = music.beats[music.beats <= n / pipe.fps]
    ref_beats = np.interp(song_beats, tm.song_times, np.arange(tm.n_ref) / pipe.fps)   # 0.6 s apart

    def on_beat(r):      # the long generator's reports, their maps a ridge on the nearest reference beat
        gen = pipe.stream(r)
        while True:
            try:
                rep = next(gen)
            except StopIteration as stop:
                return stop.value
            s = rep.start_frame
            off = int(round(s * AUDIO_FPS / pipe.fps))     # the window's first mel frame (long._mel_slice)
            n_keys = rep.step.attention.layout["music"][1] - rep.step.attention.layout["music"][0]
            cap = _capture(lambda row, s=s, off=off: max(0, int(round(ref_beats[np.argmin(np.abs(
                ref_beats - (s + row) / pipe.fps))] * AUDIO_FPS)) - off), rep.n_frames, n_keys)
            yield dataclasses.replace(rep, step=dataclasses.replace(rep.step, attention=cap))

    finals = [rep for rep in locked_stream(on_beat, req) if rep.window_positions is not None]
    assert len(finals) >= 3 and all(isinstance(rep, LongProgress) for rep in finals)
    assert finals[0].start_frame == 0 and finals[-1].start_frame + finals[-1].n_frames == n
    mapped, raw = [], []
    for rep in finals:
        music_att = rep.step.attention.music_attention()
        assert music_att.shape[0] == rep.n_frames                     # one query row per song frame of the window
        ridge = rep.start_frame / pipe.fps + np.argmax(music_att, axis=1) / AUDIO_FPS   # song seconds
        mapped += [np.min(np.abs(song_beats - t)) for t in ridge]
        np.testing.assert_allclose(rep.step.attention.maps["up0"][0, 0, :, 0].numpy(), 0.2, atol=1e-6)
    # the same ridges left on the reference clock, placed at the window's reference start, miss the beats
    for rep in on_beat(req.tempo_lock.inner(req)):
        if rep.window_positions is not None:
            ridge = rep.start_frame / pipe.fps + np.argmax(rep.step.attention.music_attention(), axis=1) / AUDIO_FPS
            raw += [np.min(np.abs(song_beats - t)) for t in ridge]
    # within a key and a half: the ridge's key, and the window's mel starting on the nearest mel frame
    assert np.median(mapped) <= 1.5 / AUDIO_FPS and np.percentile(mapped, 90) <= 2.5 / AUDIO_FPS
    assert np.median(raw) > 0.06


def _stepping_in_place(n: int, fps: float = 30.0, glide_mps: float = 0.55) -> np.ndarray:
    """Steps: 8 frames with the feet on the floor while the body glides at ``glide_mps`` (a slow contact: 15 cm at
    most, as FootPlanting asks), then 7 with the feet 20 cm up; ``(n, 22, 3)``."""
    from core.skeleton import SMPL22
    pose = np.repeat(rest_pose()[None], n, axis=0).astype(np.float64)
    feet = [i for i, name in enumerate(SMPL22.joint_names) if "foot" in name or "ankle" in name]
    x, phase = 0.0, np.arange(n) % 15
    for t in range(n):
        x += glide_mps / fps if phase[t] < 8 else 2.0 / fps
        pose[t, :, 0] += x
        if phase[t] >= 8:
            pose[t, feet, 1] += 0.2
    return pose.astype(np.float32)


def test_a_tempo_locked_dance_has_its_feet_planted_where_it_was_made(pipe):
    """At 1.5x the reference tempo a contact that glides at 0.55 m/s where the dance was made (a foot to hold)
    plays at 0.8 m/s on the song, past the cleanup's contact speed (0.7): planted only on the song's clock it
    stays gliding. The lock plants the feet at reference time too, so it is held (but for the frames blending
    into and out of each hold)."""
    from core.diffusion.sampler import SampleResult, planted
    from core.diffusion.tempo_lock import locked_stream
    from core.skeleton import SMPL22
    req = pipe.request(120, music=click_music(150.0, 120), steps=2, tempo_lock=True, plant_feet=True)
    n_ref = req.tempo_lock.time_map.n_ref
    made = _stepping_in_place(n_ref)

    def stream(inner):
        assert inner.n_frames == n_ref and inner.plant_feet is None      # the lock plants; the inner run does not
        return SampleResult(positions=made[None], features=np.zeros((1, n_ref, 66), np.float32), n_steps=1, seed=0)
        yield                                                            # a generator, as the pipeline's stream

    toe = SMPL22.joint_names.index("left_foot")

    def contact_speed(p):
        low = p[1:, toe, 1] < 0.05
        v = np.linalg.norm(np.diff(p[:, toe, [0, 2]], axis=0), axis=-1) * 30.0
        return float(v[low].mean())

    gen = locked_stream(stream, req)
    with pytest.raises(StopIteration) as stop:
        next(gen)
    out = stop.value.value.positions[0]
    song_clock_only = planted(req.tempo_lock.back(made[None])[0][None], req.plant_feet, None)[0]
    glide = contact_speed(made) * 1.5
    assert contact_speed(song_clock_only) >= glide       # the glide, played 1.5x as fast, kept (0.96 m/s)
    assert contact_speed(out) < 0.6 * glide              # held where it was made (0.45 m/s: the blends' frames)
