"""A song's beats for the timeline and the metrics, found without loading the beat tracker into the app.

librosa's tracker imports librosa, numba, llvmlite and scipy, which stayed in the app's memory for good (225 MB
after a 3-minute song, ``bench/memory.py``) for a result of a few hundred numbers. It runs in a helper
interpreter instead. Starting one costs what the first song costs in the app (the imports, numba's start), so
the helper stays for the songs that follow and exits :data:`IDLE_S` seconds after its last one, giving all of
that memory back. A song with a tempo map beside it (``<name>.beats.json`` or the folder's ``notes.mid``, read
by ``core.pipeline.song_beats``) needs no tracker.

The helper tracks the song once for every style's level (``core.features.beats.beats_by_style``: one onset
envelope, one tempo salience, one tracking per distinct level), so a prompt that names a style later re-levels the
song's beats (``core.editing.tempo.SongTempo``) without the audio being analysed again.
"""
from __future__ import annotations

import atexit
import logging
import os
import subprocess
import sys
import tempfile
import threading
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

log = logging.getLogger(__name__)

# Seconds the helper waits for another song before it exits ($MOFUSION_BEATS_IDLE_S; the tests keep one helper
# for the whole run, as the tracker inside the app used to stay warm).
IDLE_S = float(os.environ.get("MOFUSION_BEATS_IDLE_S", "120"))
# The helper: one request per line ("samples.npy<TAB>beats.npz<TAB>sr"), one reply per line ("ok" or
# "error <message>"); the .npz holds "beats" (no style) and "style:<name>" for each style whose beats differ. It
# exits when no request has come for the idle time given as its argument.
_HELPER = """
import select, sys
import numpy as np
from core.features.beats import beats_by_style
idle = float(sys.argv[1])
while select.select([sys.stdin], [], [], idle)[0]:
    line = sys.stdin.readline()
    if not line:
        break
    src, out, sr = line.rstrip("\\n").split("\\t")
    try:
        found = beats_by_style(np.load(src), int(sr))
        plain = found.pop(None)
        np.savez(out, beats=plain, **{"style:" + k: v for k, v in found.items() if not np.array_equal(v, plain)})
        reply = "ok"
    except Exception as e:
        reply = "error " + (str(e).splitlines() or [type(e).__name__])[0]
    print(reply, flush=True)
"""


@dataclass(frozen=True, eq=False)
class SongBeats:
    """A song's beats as loaded: ``beats`` without a style, ``levels`` the beats at each style's level where they
    differ (``core.features.tempo.STYLE_TEMPO_PRIOR``'s styles; empty for a tempo map, which holds at every
    style, or a song without a beat)."""

    beats: np.ndarray
    levels: dict[str, np.ndarray] = field(default_factory=dict)


class HelperStopped(RuntimeError):
    """The helper was ended while it analysed a song (the app is closing)."""


class _Helper:
    """The helper interpreter, started on demand; requests are served one at a time."""

    def __init__(self):
        self._lock = threading.Lock()
        self._proc: subprocess.Popen | None = None
        self._stopped: subprocess.Popen | None = None
        self._busy = False

    @property
    def pid(self) -> int | None:
        proc = self._proc
        return proc.pid if proc is not None and proc.poll() is None else None

    def _start(self) -> subprocess.Popen:
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in sys.path if p))
        return subprocess.Popen([sys.executable, "-c", _HELPER, str(IDLE_S)], env=env, text=True,
                                stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)

    def beats(self, samples: np.ndarray, sr: int) -> SongBeats:
        with self._lock, tempfile.TemporaryDirectory(prefix="mofusion_beats_") as tmp:
            self._busy = True
            try:
                return self._ask(Path(tmp), samples, sr)
            finally:
                self._busy = False

    def _ask(self, tmp: Path, samples: np.ndarray, sr: int) -> SongBeats:
        src, out = Path(tmp) / "samples.npy", Path(tmp) / "beats.npz"
        np.save(src, np.asarray(samples, dtype=np.float32))
        for _ in range(2):          # a helper that exited idle just now: start another, once
            if self._proc is None or self._proc.poll() is not None:
                _retire(self._proc)
                self._proc = self._start()
            try:
                self._proc.stdin.write(f"{src}\t{out}\t{int(sr)}\n")
                self._proc.stdin.flush()
                reply = self._proc.stdout.readline().strip()
            except OSError:
                reply = ""
            if reply:
                break
            _retire(self._proc)
            if self._stopped is self._proc:
                raise HelperStopped("the app is closing")
        if reply != "ok":
            raise RuntimeError(reply[len("error "):] if reply.startswith("error ") else
                               "the beat tracker's helper process stopped")
        with np.load(out) as found:
            return SongBeats(found["beats"].astype(np.float64),
                             {k[len("style:"):]: found[k].astype(np.float64) for k in found.files if k != "beats"})

    def stop(self) -> None:
        """End the helper if it is analysing a song; an idle one stays for the next window, and exits by itself
        when this process does (its input closes) or when it has waited long enough."""
        proc = self._proc
        if self._busy and proc is not None and proc.poll() is None:
            self._stopped = proc
            proc.kill()


def _retire(proc: subprocess.Popen | None) -> None:
    """Close an ended (or ending) helper's pipes and reap it: its input closed, a waiting helper exits."""
    if proc is None:
        return
    for pipe in (proc.stdin, proc.stdout):
        try:
            pipe.close()
        except OSError:
            pass
    try:
        proc.wait(timeout=5)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()


_helper = _Helper()
atexit.register(lambda: _retire(_helper._proc))


def has_tempo_map(path) -> bool:
    """Whether the song's beats come from a file beside it rather than from the tracker."""
    if not path:
        return False
    p = Path(path)
    return p.with_name(p.stem + ".beats.json").exists() or p.with_name("notes.mid").exists()


def track_beats(samples: np.ndarray, sr: int) -> SongBeats:
    """``core.features.beats.beats_by_style(samples, sr)`` (the beats without a style and at each style's level),
    computed by the helper interpreter."""
    return _helper.beats(samples, sr)


def helper_pid() -> int | None:
    """The helper's process id while it runs (for the memory benchmark), else None."""
    return _helper.pid


def song_beats(music, rhythm_next=None) -> SongBeats:
    """The beats of ``music`` (a ``core.pipeline.MusicCondition``), tracked by the helper interpreter unless the
    song has a tempo map, and at each style's level (:class:`SongBeats`); the beats without a style are stored in
    ``music`` with its rhythm track, and the decoded clip (kept only to make them) is let go. ``rhythm_next()`` is
    called between the two (a loading song's stage)."""
    clip = getattr(music, "clip", None)
    levels: dict[str, np.ndarray] = {}
    if clip is not None and not has_tempo_map(clip.path):
        try:
            found = track_beats(clip.samples, clip.sr)
        except HelperStopped:
            raise
        except (OSError, RuntimeError) as e:
            log.warning("beats tracked in the app's own process: %s", e)      # no helper here
            from core.features.beats import beats_by_style
            by_style = beats_by_style(clip.samples, clip.sr)
            plain = by_style.pop(None)
            found = SongBeats(plain, {k: v for k, v in by_style.items() if not np.array_equal(v, plain)})
        music.beats, levels = found.beats, found.levels
    beats = np.asarray(music.beats, dtype=np.float64)
    # the rhythm track (chroma from the audio, beats) is made while the clip is still here: a model with rhythm
    # channels hears what it was trained on (numpy only, about a second for a 3-minute song)
    if hasattr(music, "rhythm_track"):
        if rhythm_next is not None:
            rhythm_next()
        music.rhythm_track()
    music.clip = None
    return SongBeats(beats, levels)


def stop_all() -> None:
    """The app is closing: a song being analysed fails instead of holding the worker."""
    _helper.stop()
