"""The dance corpus on the real data: pairs on the mel grid, style texts, the test split by song, the card."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.corpus import CorpusError
from core.data.dance_corpus import TEST_DANCES, _on_mel_grid, build_dance_corpus
from core.features.audio import AUDIO_FPS


def test_motion_is_moved_onto_the_mel_grid():
    pos = np.zeros((61, 22, 3), np.float32)
    pos[:, 0, 0] = np.arange(61) / 30.0                 # root x = its time
    out, start = _on_mel_grid(pos, 0.5 + 0.2 / AUDIO_FPS, 30.0)
    assert start * AUDIO_FPS == pytest.approx(round(start * AUDIO_FPS)) and start > 0.5
    shift = start - (0.5 + 0.2 / AUDIO_FPS)
    np.testing.assert_allclose(out[:, 0, 0], np.arange(out.shape[0]) / 30.0 + shift, atol=1e-6)
    same, s0 = _on_mel_grid(pos, 0.64, 30.0)            # already on the grid (mel frame 20): untouched
    assert same is pos and s0 == 0.64
    slow, s1 = _on_mel_grid(pos, 0.64, 30.0, scale=1.02)  # the motion stretched onto the song's clock
    assert s1 == 0.64 and slow.shape[0] == int(np.floor(2.0 * 1.02 * 30 + 1e-6)) + 1
    np.testing.assert_allclose(slow[:, 0, 0], np.arange(slow.shape[0]) / 30.0 / 1.02, atol=1e-6)


def test_dance_corpus_on_real_pairs(shared_data, tmp_path):
    if not (shared_data / "dance" / "dance_with_melody" / "DANCE_C_6").is_dir():
        pytest.skip("the Dance-with-Melody data is not in the shared data folder")
    c = build_dance_corpus(shared_data, folders=["DANCE_C_6", "DANCE_W_1", "DANCE_W_2"], mocap="none",
                           cache_dir=tmp_path)
    names = {e.clip_name: e for e in c.examples}
    assert set(names) == {"DANCE_C_6", "DANCE_W_1", "DANCE_W_2"}
    test, train, text_only = names["DANCE_C_6"], names["DANCE_W_1"], names["DANCE_W_2"]
    assert test.split == "eval" and train.split == "train" and text_only.split == "train"
    assert test.texts[0] == "a cha-cha" and train.texts[0] == "a waltz"
    assert text_only.mel is None and train.mel is not None            # W_2 has no song: text only
    assert c.info["dances"][0]["song_span_scale"] > 1.0   # the annotated span is longer than the motion
    for ex in (test, train):
        assert ex.music_start_seconds * AUDIO_FPS == pytest.approx(round(ex.music_start_seconds * AUDIO_FPS))
        assert ex.mel.shape[0] >= np.ceil(ex.n_frames * AUDIO_FPS / 30)
        assert ex.music_beats_in_span.size > 10
    card = c.card()
    assert card["pairs"] == {"train": 1, "eval": 1, "text_only_dances": 1, "minutes_paired": card["pairs"]["minutes_paired"]}
    assert card["prompts"]["waltz"] == "a waltz" and "research use" in c.card_markdown()
    again = build_dance_corpus(shared_data, folders=["DANCE_C_6", "DANCE_W_1", "DANCE_W_2"], mocap="none",
                               cache_dir=tmp_path)
    assert again.info["from_cache"] and [e.clip_name for e in again.examples] == [e.clip_name for e in c.examples]
    np.testing.assert_array_equal(again.examples[0].positions, c.examples[0].positions)


def test_the_test_split_has_six_pairs_of_three_styles():
    styles = {n.split("_")[1] for n in TEST_DANCES}
    assert len(TEST_DANCES) >= 6 and styles == {"C", "R", "W"}


def test_bad_corpus_requests(tmp_path):
    with pytest.raises(CorpusError, match="no Dance-with-Melody folders"):
        build_dance_corpus(tmp_path)
    with pytest.raises(CorpusError, match="mocap must be one of"):
        build_dance_corpus(tmp_path, mocap="all")

