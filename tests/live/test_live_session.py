"""A live session end to end with a tiny model and stand-in inputs: bad input gets a named message and what was
captured is kept as a project that opens."""
from __future__ import annotations

import threading
import time

import numpy as np
import pytest
import soundfile as sf
from live_clicks import click_track

from core.live.inputs import FileInput, InputSource
from core.live.session import LiveOptions, LiveSession
from core.pipeline import Pipeline
from core.project import load_project
from core.testing import make_tiny_checkpoint


@pytest.fixture(scope="module")
def pipe(tmp_path_factory):
    return Pipeline.from_checkpoint(make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt")), device="cpu", threads=1)


class Unplugged(InputSource):
    """Delivers ``seconds`` of a signal in real time, then nothing (a device pulled out)."""

    def __init__(self, y: np.ndarray, seconds: float):
        self.name, self.rate, self._y, self._n = "USB mic", 16000, y, int(seconds * 16000)
        self._stop = threading.Event()

    def start(self, sink):
        def run():
            t0 = time.perf_counter()
            for i in range(0, self._n, 320):
                if self._stop.wait(max(0.0, t0 + (i + 320) / 16000 - time.perf_counter())):
                    return
                sink(self._y[i:i + 320].astype(np.float32), t0 + i / 16000)
        threading.Thread(target=run, daemon=True).start()

    def stop(self):
        self._stop.set()


def _options(**kw):
    return LiveOptions(steps=2, window=32, first=16, **kw)


def test_an_input_unplugged_mid_session_is_named_and_its_capture_kept(pipe, tmp_path):
    y, _ = sf.read(str(click_track(tmp_path / "c.wav", ((120, 4.0),), sr=16000)), dtype="float32")
    session = LiveSession(pipe, Unplugged(y, 2.0), tmp_path / "take.mofusion", _options())
    session.start()
    result = session.run_headless()
    assert "the input 'USB mic' stopped delivering sound after 2.0 s (unplugged" in result.error
    project = load_project(result.project)
    assert project.motion.shape[0] == 60 and result.stats.frames == 60
    audio, sr = sf.read(project.audio.path, dtype="float32")
    assert audio.size == 32000 and np.abs(audio).max() > 0.5


def test_silence_is_named_and_the_session_goes_on(pipe, tmp_path):
    sf.write(str(tmp_path / "quiet.wav"), np.zeros(16000 * 4, np.float32), 16000)
    session = LiveSession(pipe, FileInput(tmp_path / "quiet.wav"), tmp_path / "q.mofusion", _options(seconds=3.5))
    session.start()
    result = session.run_headless()
    assert result.error is None
    assert any(n.startswith("silence on the input 'file:") for n in result.notes), result.notes
    assert load_project(result.project).motion.shape[0] == 105


def test_a_full_disk_while_keeping_names_it_and_writes_everything_elsewhere(pipe, tmp_path, monkeypatch):
    y, _ = sf.read(str(click_track(tmp_path / "c.wav", ((120, 3.0),), sr=16000)), dtype="float32")
    session = LiveSession(pipe, Unplugged(y, 3.0), tmp_path / "full.mofusion", _options(seconds=2.0))
    session.start()
    import core.live.session as live_session
    real = live_session.LiveSession._write_final

    def full(self, motion):
        raise OSError(28, "No space left on device")
    monkeypatch.setattr(live_session.LiveSession, "_write_final", full)
    result = session.run_headless()
    monkeypatch.setattr(live_session.LiveSession, "_write_final", real)
    assert "No space left on device" in result.error and "everything captured was written to" in result.error
    project = load_project(result.project)
    assert project.motion.shape[0] == 60
    audio, _ = sf.read(project.audio.path, dtype="float32")
    assert audio.size == 32000


def test_the_full_pass_setting_reaches_every_window_and_a_bad_one_is_refused(pipe, tmp_path, monkeypatch, capsys):
    from core.cli import main
    seen = []
    real = pipe.sample

    def sample(request, *a, **kw):
        seen.append(request.settings.full_pass_every)
        return real(request, *a, **kw)
    monkeypatch.setattr(pipe, "sample", sample)
    sf.write(str(tmp_path / "c.wav"), sf.read(str(click_track(tmp_path / "k.wav", ((120, 3.0),), sr=16000)))[0],
             16000)
    session = LiveSession(pipe, FileInput(tmp_path / "c.wav"), tmp_path / "f.mofusion",
                          _options(seconds=2.0, full_pass_every=3))
    session.start()
    assert session.run_headless().error is None
    assert seen and set(seen) == {3}
    assert main(["live", "--input", "file:" + str(tmp_path / "c.wav"), "--out", str(tmp_path / "g.mofusion"),
                 "--full-pass-every", "0"]) == 2
    assert "--full-pass-every must be a whole number from 1 to 100, got 0" in capsys.readouterr().err
    assert not (tmp_path / "g.mofusion").exists()
