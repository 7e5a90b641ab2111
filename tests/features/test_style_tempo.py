"""Each style's tempo and each level rule have one home that the song, live and pair-check tempi read."""
from __future__ import annotations

import numpy as np

from core.features import style_tempo, tempo


def test_the_style_tempo_table_has_one_home():
    from core.data import pair_check

    assert pair_check.STYLE_TEMPO is style_tempo.STYLE_TEMPO
    assert tempo.STYLE_TEMPO_PRIOR is style_tempo.STYLE_TEMPO_PRIOR and tempo.STYLE_METER is style_tempo.STYLE_METER
    for name, s in style_tempo.STYLE_TEMPO.items():
        lo, hi = s.bpm_range
        assert lo < tempo.STYLE_TEMPO_PRIOR[name] < hi and tempo.STYLE_METER[name] == s.beats_per_bar
    assert tempo.STYLE_TEMPO_PRIOR["waltz"] == 87.0 and tempo.STYLE_METER["waltz"] == 3


def test_the_live_tempo_keeps_no_level_rule_of_its_own():
    from core.live import tempo as live

    own = {n for n in vars(live) if n.isupper() or n.startswith("_comb")}
    assert not own & {"DOUBLE_SHARE", "PHASE_STEP", "_comb"}, own


def test_the_double_wins_on_a_comb_where_its_beats_carry_as_much_sound():
    fps = 62.5
    env = np.zeros(int(4 * fps))
    env[:: int(fps * 60 / 150)] = 1.0             # a 150 BPM click heard as 75: its comb at 150 holds all of it
    assert tempo.double_on_a_comb(env, fps, 75.0) == 150.0
    env[int(fps * 60 / 150)::2 * int(fps * 60 / 150)] = 0.2   # every other click faint: 75 it is
    assert tempo.double_on_a_comb(env, fps, 75.0) == 75.0
    assert tempo.double_on_a_comb(np.ones(250), fps, 150.0, top=240.0) == 150.0   # the double would pass the top
