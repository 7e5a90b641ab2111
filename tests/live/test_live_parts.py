"""The live mode's parts without a device or a model: listening, the player's clock, keeping, named errors."""
from __future__ import annotations

import errno

import numpy as np
import pytest
import soundfile as sf
from live_clicks import click_track

from core.live import inputs
from core.live.keep import CaptureWav, LiveKeepError
from core.live.listen import LiveListener
from core.live.player import AudioClock, LivePlayer


def test_the_tempo_follows_a_change_within_two_bars(tmp_path):
    y, sr = sf.read(str(click_track(tmp_path / "c.wav", sr=16000)), dtype="float32")
    listener = LiveListener()
    hop = int(0.2 * sr)
    heard = []
    for i in range(0, y.size, hop):
        listener.feed(y[i:i + hop])
        h = listener.hear()
        heard.append((h.now, h.bpm))
    t, bpm = np.array(heard).T
    two_bars = 8 * 60 / 150
    assert np.all(np.abs(bpm[(t > 4) & (t < 12)] - 90) < 3)
    after = bpm[t >= 12 + two_bars]
    assert np.mean(np.abs(after - 150) < 4.5) >= 0.9, after      # 150, not its half, within two bars


def _clock_at_zero() -> AudioClock:
    clock = AudioClock()
    clock.block(0.0, 0.0)          # input time 0 reached the input at wall time 0
    return clock


def test_the_player_never_skips_or_repeats_a_frame_and_waits_on_an_overrun():
    player = LivePlayer(_clock_at_zero(), 30.0, goal_s=0.5)
    pose = np.zeros((30, 2, 3), np.float32) + np.arange(30, dtype=np.float32)[:, None, None]
    player.add(pose, ready=0.3)                              # frames 0-29 (sound up to 1 s), ready early
    shown = []
    for now in np.arange(0.5, 2.5, 1 / 60):
        if now > 1.6 and player.n_frames == 30:
            player.add(pose + 30, ready=now)                 # frames 30-59 arrive late: the view waited
        got = player.frame_at(now)
        if got is not None:
            shown.append(got[0])
    frames = sorted(set(shown))
    assert frames == list(range(frames[0], frames[-1] + 1))  # none skipped
    assert all(b >= a for a, b in zip(shown, shown[1:], strict=False))   # never backwards
    stats = player.stats()
    assert stats.overruns == 1 and stats.display_skipped == 0
    assert min(stats.latencies) >= 0.5 - 1 / 30
    assert stats.line().startswith("latency p50 ") and stats.line().endswith("; overruns 1; frames 60")


def test_the_capture_wav_is_valid_after_each_flush_and_a_full_disk_loses_nothing(tmp_path, monkeypatch):
    wav = CaptureWav(tmp_path / "take.wav", 16000)
    wav.add(np.full(1600, 0.5, np.float32))
    wav.flush()
    y, sr = sf.read(str(tmp_path / "take.wav"), dtype="float32")
    assert sr == 16000 and y.size == 1600 and abs(y[0] - 0.5) < 1e-3
    wav.add(np.full(800, -0.25, np.float32))
    real = wav._f

    class Full:
        def __getattr__(self, name):
            return getattr(real, name)

        def write(self, b):
            raise OSError(errno.ENOSPC, "No space left on device")
    wav._f = Full()
    with pytest.raises(LiveKeepError, match="the disk is full.*0.1 s are on disk, the rest is kept in memory"):
        wav.flush()
    assert wav.pending_samples == 800                     # kept
    wav._f = real
    wav.flush()                                           # room again: it all reaches the disk
    wav.close()
    y, _ = sf.read(str(tmp_path / "take.wav"), dtype="float32")
    assert y.size == 2400 and abs(y[-1] + 0.25) < 1e-3


def test_inputs_are_refused_by_name(monkeypatch):
    monkeypatch.setattr(inputs, "list_inputs", lambda: [])
    with pytest.raises(inputs.LiveInputError, match="no audio input device was found"):
        inputs.open_input("mic")
    info = inputs.InputInfo("USB mic", "device", "PortAudio device (ALSA)", 1, 48000.0)
    monkeypatch.setattr(inputs, "list_inputs", lambda: [info])
    with pytest.raises(inputs.LiveInputError, match="'speaker' is not among the inputs: 'USB mic'"):
        inputs.open_input("speaker")

    class RefusingPortAudio:
        def check_input_settings(self, **kw):
            raise ValueError("Invalid sample rate")
    monkeypatch.setattr(inputs, "_sounddevice", lambda: RefusingPortAudio())
    with pytest.raises(inputs.LiveInputError, match="refuses the sample rate 12345 Hz"):
        inputs.open_input("USB mic", rate=12345)
    with pytest.raises(inputs.LiveInputError, match="refuses every sample rate tried"):
        inputs.open_input("USB mic")
