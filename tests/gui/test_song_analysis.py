"""A song's beats are tracked by a helper interpreter: the tracker's libraries never load into the app, and the
helper exits once it has been idle, giving their memory back."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import soundfile as sf

CHILD = """
import json, sys, time, types
import numpy as np
from core.features.audio import load_audio
from mofusion_gui import song_analysis
from mofusion_gui.song_analysis import helper_pid, song_beats
song_analysis.IDLE_S = 1.0
clip = load_audio(sys.argv[1])
if sys.argv[2] == "condition":      # the engine's own MusicCondition (it reads a tempo map when first asked)
    from core.pipeline import MusicCondition
    music = MusicCondition(mel=np.zeros((1, 80), np.float32), beats=None, duration=clip.duration, path=clip.path,
                           clip=clip)
else:                               # what song_beats uses of it, without importing the engine (torch)
    music = types.SimpleNamespace(clip=clip, beats=None)
found = song_beats(music)
beats = found.beats
helper = helper_pid()
t0 = time.monotonic()
while helper_pid() is not None and time.monotonic() - t0 < 60:
    time.sleep(0.1)
print(json.dumps({"helper": helper, "helper_left": helper_pid() is None, "beats": beats.tolist(), "librosa": "librosa" in sys.modules, "numba": "numba" in sys.modules,
                  "levels": {k: v.tolist() for k, v in found.levels.items()},
                  "clip_kept": music.clip is not None, "stored": np.asarray(music.beats).tolist(),
                  "chroma": float(music.track[:, 16:].sum()) if getattr(music, "track", None) is not None else None}))
"""


def _clicks(path, bpm=120.0, seconds=12.0, sr=16000):
    y = np.zeros(int(seconds * sr), np.float32)
    for t in np.arange(0.25, seconds, 60.0 / bpm):
        i = int(t * sr)
        y[i:i + 400] = np.hanning(800)[400:] * 0.8
    sf.write(path, y, sr)
    return path


def _child(*args):
    out = subprocess.run([sys.executable, "-c", CHILD, *map(str, args)], capture_output=True, text=True,
                         timeout=300, env=dict(os.environ))
    assert out.returncode == 0, out.stderr[-3000:]
    return json.loads(out.stdout.strip().splitlines()[-1])


def test_beats_of_a_song_without_tempo_map_come_from_the_helper_and_equal_the_trackers(tmp_path):
    from core.features.audio import load_audio
    from core.features.beats import beat_times
    song = _clicks(tmp_path / "clicks.wav", bpm=140.0)
    got = _child(song, "plain")
    assert not got["librosa"] and not got["numba"]          # the tracker ran elsewhere
    assert got["helper"] is not None and got["helper_left"]  # in a helper, gone once idle
    clip = load_audio(song)
    expected = beat_times(clip.samples, clip.sr)
    assert len(expected) > 10
    np.testing.assert_array_equal(np.array(got["beats"]), expected)
    assert got["stored"] == got["beats"] and not got["clip_kept"]   # kept in the condition; the clip let go
    # and at each style's level where it differs (the waltz's: every other click), from the same analysis
    assert set(got["levels"]) == {"waltz"}
    np.testing.assert_array_equal(np.array(got["levels"]["waltz"]), beat_times(clip.samples, clip.sr, style="waltz"))


def test_a_tempo_map_beside_the_song_is_read_without_any_tracker(tmp_path):
    song = _clicks(tmp_path / "song.wav")
    (tmp_path / "song.beats.json").write_text(json.dumps({"beats": [0.5, 1.0, 1.5, 2.0]}))
    got = _child(song, "condition")
    assert got["beats"] == [0.5, 1.0, 1.5, 2.0] and got["levels"] == {}     # a tempo map holds at every style
    assert not got["librosa"] and got["helper"] is None
    assert got["chroma"] > 0 and not got["clip_kept"]      # the rhythm track was made from the audio before it went
