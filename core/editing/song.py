"""Where the song stands while it loads: what the song field says and what Generate waits for.

A song loads in stages (the worker decodes it, finds its beats, reads its rhythm, decodes it for playback), and
a cheap waveform is drawn before all of them. The editor's model holds one :class:`SongStatus`; the controls
show :meth:`SongStatus.label`, and a generation asked for meanwhile says what it waits for
(:meth:`SongStatus.waiting_for`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SONG_STATES = ("none", "loading", "ready", "failed")
# stage -> (what the song field says, what a generation waits for)
STAGES = {
    "decode": ("decoding", "the song to be decoded"),
    "beats": ("finding the beats", "the song's beats"),
    "rhythm": ("reading the rhythm", "the song's rhythm"),
    "playback": ("preparing playback", "the song's playback audio"),
}
NO_BEAT = "the song has no beat: the dance follows the style's tempo"
NO_BEAT_UNLOCKED = "the song has no beat: the dance is not timed to any music"


@dataclass(frozen=True, eq=False)
class SongStatus:
    """``state`` one of :data:`SONG_STATES`; ``name`` the song's file name; ``stage`` one of :data:`STAGES`
    while loading; ``error`` why it failed; ``waveform`` a cheap envelope to draw while loading, at
    ``waveform_rate`` values a second."""

    state: str = "none"
    name: str = ""
    stage: str = ""
    error: str = ""
    waveform: np.ndarray | None = field(default=None, repr=False)
    waveform_rate: float = 0.0

    def __post_init__(self):
        if self.state not in SONG_STATES:
            raise ValueError(f"a song is {', '.join(SONG_STATES)}, not {self.state!r}")
        if self.stage and self.stage not in STAGES:
            raise ValueError(f"a song loads in the stages {', '.join(STAGES)}, not {self.stage!r}")

    @property
    def loading(self) -> bool:
        return self.state == "loading"

    def label(self) -> str:
        """The song field: "song.mp3 (loading: finding the beats…)", "song.mp3", "no song"."""
        if self.state == "none":
            return "no song"
        if self.state == "loading":
            what = STAGES[self.stage][0] if self.stage else "opening"
            return f"{self.name} (loading: {what}…)"
        if self.state == "failed":
            return f"{self.name} ({self.error or 'could not be opened'})"
        return self.name

    def waiting_for(self) -> str:
        """What a generation asked for now waits for ("the song's beats"), or "" when it waits for nothing."""
        if self.state != "loading":
            return ""
        return STAGES[self.stage][1] if self.stage else "the song to be decoded"


def music_gap_s(dance_s: float, song_s: float | None, fps: float) -> float:
    """Seconds of the dance past the song's end (0 within a frame of it, or without a song)."""
    if song_s is None:
        return 0.0
    gap = float(dance_s) - float(song_s)
    return gap if gap >= 1.0 / fps else 0.0


def music_gap_note(dance_s: float, song_s: float | None, fps: float) -> str:
    """"7.5 s of the dance has no music" when the dance outlasts its song, else ""."""
    gap = music_gap_s(dance_s, song_s, fps)
    return f"{gap:.1f} s of the dance has no music" if gap > 0 else ""
