"""The demo corpus on the real data: a small selection (2 songs, 1 loop, 4 clips) to stay fast."""
from __future__ import annotations

import math

import numpy as np
import pytest

from core.data.corpus import CorpusError, build_demo_corpus
from core.data.dataset import MotionMusicDataset, crop_mel, mel_frames_for
from core.features.audio import load_audio, log_mel, mel_window

CLIPS = ("humanoid3d_dance_a", "humanoid3d_spin", "walker/turn_left1", "humanoid3d_kick")
HOLDOUT = ("humanoid3d_spin",)


@pytest.fixture(scope="module")
def corpus_and_cache(shared_data, tmp_path_factory):
    cache = tmp_path_factory.mktemp("corpus_cache")
    kw = dict(songs=("metal_madness", "war_of_freedom"), loops=("loop_amen",), clips=CLIPS,
              holdout_clips=HOLDOUT, song_pairings=1, loop_pairings=1, clip_seconds=10.0, loop_seconds=30.0)
    corpus = build_demo_corpus(shared_data, cache_dir=cache, **kw)
    again = build_demo_corpus(shared_data, cache_dir=cache, **kw)
    return corpus, again, kw


def test_split_holds_out_the_song_and_the_clips(corpus_and_cache):
    corpus, _, _ = corpus_and_cache
    assert corpus.train and corpus.eval
    assert all(e.song_id != "metal_madness" for e in corpus.train)
    assert all(e.split == "eval" for e in corpus.examples if e.clip_name.endswith("humanoid3d_spin"))
    # Per clip and mirror side: a text-only example, one training song, one loop, the held-out song.
    assert len(corpus.examples) == len(CLIPS) * 2 * 4
    text_only = [e for e in corpus.examples if not e.has_music]
    assert len(text_only) == len(CLIPS) * 2 and all(e.texts for e in text_only)
    assert {e.mirrored for e in corpus.examples} == {False, True}
    turns = [e for e in corpus.examples if e.clip_name.endswith("turn_left1")]
    assert all(("right" in e.texts[0]) == e.mirrored for e in turns)


def test_pairs_are_aligned_with_their_music(corpus_and_cache, shared_data):
    corpus, _, _ = corpus_and_cache
    song = load_audio(shared_data / "music" / "sectoid" / "metal_madness" / "mix.ogg", sr=16000)
    song_mel = log_mel(song.samples, song.sr)
    held = [e for e in corpus.pairs if e.song_id == "metal_madness"]
    assert held
    for e in corpus.pairs:
        assert e.positions.shape[1:] == (22, 3) and e.positions.dtype == np.float32
        assert e.mel.shape == (mel_frames_for(e.n_frames) + 2, 80)
        assert abs(e.music_start_seconds * 31.25 - round(e.music_start_seconds * 31.25)) < 1e-6
        assert np.all(e.music_beats_in_span >= 0) and np.all(e.music_beats_in_span < e.duration)
        s = e.warp_stats
        assert 0.75 - 1e-6 <= s["min_rate_used"] <= s["max_rate_used"] <= 1.33 + 1e-6
    e = held[0]
    w = min(120, e.n_frames)
    frames = [f for f in (0, 13, 180, e.n_frames - w) if f <= e.n_frames - w]  # 180: a tie (187.5 mel frames)
    for f in frames:
        assert np.array_equal(crop_mel(e.mel, f, w, 30, e.music_start_seconds),
                              mel_window(song_mel, e.music_start_seconds + f / 30, w))


def test_warping_raises_beat_alignment(corpus_and_cache):
    corpus, _, _ = corpus_and_cache
    card = corpus.card()
    bas = card["bas"]
    assert bas["n_pairs"] == len(corpus.pairs)
    assert bas["warped_fact"] > bas["unwarped_fact"]
    assert 0.0 < bas["match_fraction"] <= 1.0
    dance = [e for e in corpus.pairs if "dance_a" in e.clip_name]
    assert np.mean([e.warp_stats["match_fraction"] for e in dance]) > 0.5


def test_card_and_cache(corpus_and_cache):
    corpus, again, _ = corpus_and_cache
    card = corpus.card()
    assert {s["id"] for s in card["sources"]} >= {"deepmimic", "cmu_01", "holosoma_climb", "sectoid", "loops_cc0"}
    assert card["split"]["holdout_song"] == "metal_madness"
    assert card["motion"]["n_clips"] == len(CLIPS) and card["motion"]["hours_source"] > 0
    assert card["pairs"]["train"] + card["pairs"]["eval"] == len(corpus.pairs)
    md = corpus.card_markdown()
    assert "Beat Alignment Score" in md and "CC0" in md and "metal_madness" in md
    assert not corpus.info["from_cache"] and again.info["from_cache"]
    assert len(again.examples) == len(corpus.examples)
    for a, b in zip(corpus.examples, again.examples, strict=True):
        assert np.array_equal(a.positions, b.positions) and a.texts == b.texts and a.split == b.split
        assert (a.mel is None) == (b.mel is None) and (a.mel is None or np.array_equal(a.mel, b.mel))
        assert np.array_equal(a.music_beats_in_span, b.music_beats_in_span)
    assert again.card()["bas"] == pytest.approx(card["bas"], nan_ok=True)


def test_corpus_feeds_the_dataset(corpus_and_cache):
    corpus, _, _ = corpus_and_cache
    ds = MotionMusicDataset(corpus.train, window=240)
    item = ds[0]
    assert item["motion"].shape == (240, 66) and item["music"].shape == (math.ceil(240 * 31.25 / 30), 80)
    # The kick does not loop and is shorter than the window: left out, and said so.
    assert any("kick" in s for s in ds.skipped)


def test_missing_data_and_unknown_song(tmp_path, shared_data):
    with pytest.raises(CorpusError, match="motion/ and music/"):
        build_demo_corpus(tmp_path)
    with pytest.raises(CorpusError, match="held-out song 'nope'"):
        build_demo_corpus(shared_data, holdout_song="nope")


def test_build_is_deterministic_for_a_seed(shared_data):
    kw = dict(songs=("metal_madness",), loops=(), clips=("humanoid3d_dance_b",), clip_seconds=9.0)
    a = build_demo_corpus(shared_data, seed=5, **kw)
    b = build_demo_corpus(shared_data, seed=5, **kw)
    c = build_demo_corpus(shared_data, seed=6, **kw)
    assert [e.music_start_seconds for e in a.examples] == [e.music_start_seconds for e in b.examples]
    assert all(np.array_equal(x.positions, y.positions) for x, y in zip(a.examples, b.examples, strict=True))
    assert [e.music_start_seconds for e in a.pairs] != [e.music_start_seconds for e in c.pairs]
