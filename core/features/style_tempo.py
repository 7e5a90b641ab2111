"""The dance styles' tempi: the one table the song's tempo, the live tempo and the pair check read.

Competition tempi (WDSF/DanceSport strict-tempo rules, e.g. the Polish PTT's): bars per minute times the beats
a dancer counts in a bar. Slow waltz 28-30 MPM in 3/4, cha-cha 30-32 MPM, rumba 25-27 MPM, tango 31-33 MPM,
the last three counted in 4/4 quarters.
"""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class StyleTempo:
    """A style's strict-tempo range (BPM at the level its dancers step to) and its beats per bar."""

    bpm_range: tuple[float, float]
    beats_per_bar: int

    @property
    def reference_bpm(self) -> float:
        """The middle of the range: the level the tempo is read nearest to when the prompt names the style."""
        return 0.5 * (self.bpm_range[0] + self.bpm_range[1])


STYLE_TEMPO = {
    "waltz": StyleTempo((84.0, 90.0), 3),
    "cha-cha": StyleTempo((120.0, 128.0), 4),
    "rumba": StyleTempo((100.0, 108.0), 4),
    "tango": StyleTempo((124.0, 132.0), 4),
}
# the two views of it the rest of the code reads: a style's reference tempo, and its beats per bar
STYLE_TEMPO_PRIOR = {name: s.reference_bpm for name, s in STYLE_TEMPO.items()}
STYLE_METER = {name: s.beats_per_bar for name, s in STYLE_TEMPO.items()}
