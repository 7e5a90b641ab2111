"""`mofusion sample --audio` with songs that have no usable beat, and `--bpm`: each case a named answer whose
exit code agrees with what was written."""
from __future__ import annotations

import numpy as np
import pytest
import soundfile as sf

from core.cli import main
from core.pipeline import Pipeline
from core.testing import make_tiny_checkpoint

SR = 16000


@pytest.fixture(scope="module")
def ckpt(tmp_path_factory):
    return make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt") / "tiny")


def _clicks(path, bpm=120.0, seconds=8.0, subtype="PCM_16"):
    y = np.zeros(int(seconds * SR), np.float32)
    for t in np.arange(0.1, seconds, 60.0 / bpm):
        i = int(t * SR)
        y[i:i + 400] = np.hanning(800)[400:] * 0.8
    sf.write(path, y, SR, subtype=subtype)
    return path


def _sample(ckpt, audio, out, *extra):
    return main(["sample", "--checkpoint", str(ckpt), "--audio", str(audio), "--seconds", "8", "--steps", "2",
                 "--out", str(out), *extra])


def test_a_silent_song_gives_a_dance_at_the_styles_tempo_and_says_so(ckpt, tmp_path, capsys):
    """As in the editor, which opens a silent song: the dance is written, the exit code is 0, and the output
    says why there is no beat report."""
    silent = tmp_path / "silent.wav"
    sf.write(silent, np.zeros(8 * SR, np.float32), SR)
    out = tmp_path / "dance.npz"
    assert _sample(ckpt, silent, out) == 0
    cap = capsys.readouterr()
    assert "silent.wav is silent: it has no beat, so the dance follows its style's tempo" in cap.err
    assert "no beat of the song falls inside the dance: no beat alignment to report" in cap.out
    assert "Traceback" not in cap.err and out.exists()


def test_a_song_of_nan_samples_is_refused_by_name_and_nothing_is_written(ckpt, tmp_path, capsys):
    nan = tmp_path / "nan.wav"
    sf.write(nan, np.full(8 * SR, np.nan, np.float32), SR, subtype="FLOAT")
    out = tmp_path / "dance.npz"
    assert _sample(ckpt, nan, out) == 2
    err = capsys.readouterr().err
    assert "nan.wav contains NaN or infinite sample values (first at 0.00 s)" in err
    assert not out.exists()


def test_a_song_shorter_than_the_dance_is_noted_beside_the_metrics(ckpt, tmp_path, capsys):
    short = _clicks(tmp_path / "short.wav", seconds=0.5)
    out = tmp_path / "dance.npz"
    assert _sample(ckpt, short, out) == 0
    text = capsys.readouterr().out
    assert "the song ends 0.50 s in; the last 7.50 s of the dance has no music" in text
    assert out.exists()


def test_bpm_sets_the_songs_tempo(ckpt, tmp_path, capsys):
    song = _clicks(tmp_path / "song.wav", bpm=120.0)
    pipe = Pipeline.from_checkpoint(ckpt, device="cpu")
    music = pipe.music_condition(song)
    assert 60.0 / np.median(np.diff(music.beats)) == pytest.approx(120.0, rel=0.04)

    import core.editing.tempo as tempo
    seen = []
    real = tempo.retimed_music
    tempo.retimed_music = lambda m, beats, *a: (seen.append(np.asarray(beats)), real(m, beats, *a))[1]
    try:
        assert _sample(ckpt, song, tmp_path / "a.npz", "--bpm", "60") == 0
    finally:
        tempo.retimed_music = real
    assert "BAS" in capsys.readouterr().out
    # the user halves it: every other tracked beat, as the editor's tempo field gives it
    assert 60.0 / np.median(np.diff(seen[0])) == pytest.approx(60.0, rel=0.04)
    assert np.isin(np.round(seen[0], 6), np.round(music.beats, 6)).mean() > 0.9
    assert main(["sample", "--checkpoint", str(ckpt), "--seconds", "1", "--bpm", "90",
                 "--out", str(tmp_path / "b.npz")]) == 2
    assert "--bpm sets the song's tempo: give --audio too" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        _sample(ckpt, song, tmp_path / "c.npz", "--bpm", "0")
    assert "a tempo is 20 to 400 BPM" in capsys.readouterr().err
