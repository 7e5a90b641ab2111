"""Playback clocks: the sound card's frame count is the master; the wall clock stands in without a device."""
from __future__ import annotations

import time

import numpy as np
import pytest

pytest.importorskip("pytestqt")
import sounddevice as sd  # noqa: E402

from mofusion_gui.playback import Playback  # noqa: E402

pytestmark = pytest.mark.gui

SR = 8000


class FakeStream:
    """Stands in for ``sounddevice.OutputStream``: the test pulls audio blocks like a sound card would."""

    instances: list[FakeStream] = []

    def __init__(self, samplerate, channels, dtype, callback):
        self.samplerate, self.callback = samplerate, callback
        self.active = False
        FakeStream.instances.append(self)

    def start(self):
        self.active = True

    def stop(self):
        self.active = False

    def close(self):
        self.active = False

    def pull(self, frames: int) -> np.ndarray:
        out = np.full((frames, 1), np.nan, dtype=np.float32)
        self.callback(out, frames, None, None)
        return out[:, 0]


@pytest.fixture
def fake_device(monkeypatch):
    FakeStream.instances.clear()
    monkeypatch.setattr(sd, "query_devices", lambda *a, **k: {"name": "fake"})
    monkeypatch.setattr(sd, "OutputStream", FakeStream)
    return FakeStream.instances


def ramp(seconds: float) -> np.ndarray:
    return (np.arange(int(seconds * SR)) / SR).astype(np.float32)


def test_the_audio_clock_is_frames_played_over_the_sample_rate(qtbot, fake_device):
    pb = Playback()
    pb.set_audio(ramp(2.0), SR)
    pb.set_duration(2.0)
    pb.seek(0.5)
    pb.play()
    assert pb.audible and pb.silent_reason is None
    stream = fake_device[-1]
    block = stream.pull(800)
    np.testing.assert_allclose(block, ramp(2.0)[4000:4800])      # the song from the seek position
    assert pb.position == pytest.approx(0.6)                       # 0.5 + 800 / 8000
    time.sleep(0.05)
    assert pb.position == pytest.approx(0.6)                       # no wall clock involved
    pb.pause()
    assert not stream.active and pb.position == pytest.approx(0.6)
    pb.shutdown()


def test_audio_loops_sample_exactly_and_pads_past_the_song(qtbot, fake_device):
    pb = Playback()
    pb.set_audio(ramp(1.0), SR)
    pb.set_duration(1.5)                      # the motion is longer than the song
    pb.set_loop(0.25, 0.5)
    pb.seek(0.45)
    pb.play()
    block = fake_device[-1].pull(800)         # 400 frames to the loop end, then 400 from the loop start
    np.testing.assert_allclose(block[:400], ramp(1.0)[3600:4000])
    np.testing.assert_allclose(block[400:], ramp(1.0)[2000:2400])
    assert pb.position == pytest.approx(0.3)
    pb.set_loop(None)
    pb.seek(0.95)
    block = fake_device[-1].pull(800)
    np.testing.assert_allclose(block[:400], ramp(1.0)[7600:8000])
    assert (block[400:] == 0).all()           # silence after the song, the clock still runs
    assert pb.position == pytest.approx(1.05)
    pb.shutdown()


def test_without_a_device_playback_runs_silently_on_the_wall_clock(qtbot, monkeypatch):
    def fail(*a, **k):
        raise sd.PortAudioError("Error querying device -1")
    monkeypatch.setattr(sd, "query_devices", fail)
    pb = Playback()
    notices = []
    pb.notice.connect(notices.append)
    pb.set_audio(ramp(1.0), SR)
    pb.set_duration(1.0)
    positions = []
    pb.position_changed.connect(positions.append)
    pb.play()
    assert pb.playing and not pb.audible
    assert "no audio output device" in pb.silent_reason and notices
    qtbot.waitUntil(lambda: len(positions) >= 3 and positions[-1] > 0.02, timeout=3000)
    assert all(b >= a for a, b in zip(positions, positions[1:], strict=False))
    pb.shutdown()


def test_speed_other_than_one_is_silent_and_scales_the_clock(qtbot, fake_device):
    pb = Playback()
    pb.set_audio(ramp(4.0), SR)
    pb.set_duration(4.0)
    pb.set_speed(2.0)
    pb.play()
    assert not pb.audible and "2x" in pb.silent_reason
    t0 = time.monotonic()
    qtbot.wait(120)
    elapsed = time.monotonic() - t0
    assert pb.position == pytest.approx(2.0 * elapsed, abs=0.08)
    pb.set_speed(1.0)
    assert pb.audible and pb.playing
    pb.shutdown()


def test_playback_stops_at_the_end_unless_looping(qtbot, monkeypatch):
    monkeypatch.setattr(sd, "query_devices", lambda *a, **k: (_ for _ in ()).throw(sd.PortAudioError("none")))
    pb = Playback()
    pb.set_duration(0.1)
    pb.play()
    qtbot.waitUntil(lambda: not pb.playing, timeout=3000)
    assert pb.position == pytest.approx(0.1)
    pb.set_duration(0.2)
    pb.set_loop(0.0, 0.1)
    pb.seek(0.0)
    pb.play()
    qtbot.wait(250)
    assert pb.playing and 0.0 <= pb.position < 0.1 + 1e-6
    pb.shutdown()


def _real_output_device() -> str | None:
    """The name of a real output (PulseAudio's null sink in CI), or None."""
    try:
        devices = sd.query_devices()
        default = sd.query_devices(kind="output")
    except Exception:
        return None
    names = [d["name"] for d in devices if d.get("max_output_channels", 0) > 0]
    return default["name"] if any("pulse" in n for n in names) else None


@pytest.mark.realtime
def test_real_sound_plays_in_real_time_and_the_pose_stays_within_a_frame_of_what_is_heard(qtbot, tmp_path):
    """Through a real PortAudio device (PulseAudio's null sink: `.ci/run` starts one): the song is paced in real
    time, and every pose the viewport draws is the one for the sound being heard, within one motion frame
    (the stream's output latency accounted for)."""
    device = _real_output_device()
    if device is None:
        pytest.skip("no PulseAudio output here (start pulseaudio with module-null-sink, as .ci/run does)")
    import soundfile as sf
    from PySide6.QtCore import QSettings

    from core.testing import make_tiny_checkpoint
    from mofusion_gui.main_window import MainWindow
    sr = 44100
    song = tmp_path / "tone.wav"
    sf.write(song, (0.2 * np.sin(2 * np.pi * 440 * np.arange(5 * sr) / sr)).astype(np.float32), sr)
    w = MainWindow(checkpoint=make_tiny_checkpoint(tmp_path / "ckpt"), threads=1, audio=song,
                   settings=QSettings(str(tmp_path / "s.ini"), QSettings.Format.IniFormat),
                   autosave_dir=tmp_path / "autosave", offer_recovery=False)
    qtbot.addWidget(w)
    w.show()
    try:
        qtbot.waitUntil(lambda: w.model.skeleton is not None and w.model.audio is not None, timeout=60000)
        w.model.set_settings(w.model.settings.replaced(length_s=5.0, steps=2))
        with qtbot.waitSignal(w.generation_applied, timeout=60000):
            w.generation.generate()
        fps = w.model.fps
        gaps, marks = [], []
        vp = w.viewport

        def on_render(*_):
            if w.playback.playing and w.playback.audible:
                shown = (w.model.current_frame + w.display.subframe) / fps
                heard = w.playback.position          # the audio clock's: the song heard now
                gaps.append(abs(heard - shown))
                marks.append((time.monotonic(), heard))
        if hasattr(vp, "plotter"):
            vp.plotter.renderer.AddObserver("StartEvent", on_render)
        else:
            w.model.playhead_changed.connect(on_render)
        w.display.seek(0.0)
        w.act_play.trigger()
        assert w.playback.audible, w.playback.silent_reason
        qtbot.wait(3500)
        w.act_play.trigger()
        assert len(gaps) >= 10, "too few frames drawn to measure"
        # pacing: after the device's start-up, the heard song advances at the wall clock's rate
        (t0, h0), (t1, h1) = marks[len(marks) // 3], marks[-1]
        assert (h1 - h0) / (t1 - t0) == pytest.approx(1.0, abs=0.05)
        gaps = np.asarray(gaps[len(gaps) // 3:])
        print(f"pose vs sound heard ({device}): median {1000 * np.median(gaps):.1f} ms, "
              f"p95 {1000 * np.percentile(gaps, 95):.1f} ms, max {1000 * gaps.max():.1f} ms")
        assert np.percentile(gaps, 95) <= 1.0 / fps
    finally:
        w.close()
