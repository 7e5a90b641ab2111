"""The corpus of every motion source: each source gives crops of a person's size, and what is held out stays out
of training."""
from __future__ import annotations

import numpy as np
import pytest

from core.data.body_checks import BodyScaleError, body_measures, check_body_scale
from core.data.corpus import CorpusError
from core.data.dataset import MotionMusicDataset
from core.data.motion_corpus import HOLDOUT, SOURCE_IDS, build_motion_corpus, eval_examples, styled_motion_examples
from core.motion_repr import features_to_positions
from core.testing import rest_pose


@pytest.fixture(scope="module")
def corpus(shared_data):
    return build_motion_corpus(shared_data, limit=1)       # the held-out clips and one more of each source


def test_the_dataset_yields_crops_of_every_source_each_of_a_persons_size(corpus):
    ds = MotionMusicDataset(corpus.train, window=120, rng_seed=0, samples_per_epoch=120, sampling="frames",
                            style_balance=0.5, balance_by="source")
    seen = {}
    for i in range(len(ds)):
        item = ds[i]
        source = corpus.train[item["example"]].warp_stats["source"]
        seen.setdefault(source, features_to_positions(item["motion"].numpy().astype(np.float64)))
    assert set(seen) == set(SOURCE_IDS)
    for source, crop in seen.items():
        m = body_measures(crop)
        assert 1.55 < m["height_m"] < 1.9 and 0.7 < m["leg_m"] < 0.95, (source, m)


def test_held_out_clips_never_reach_training(corpus):
    train = {e.clip_name for e in corpus.train}
    held = {e.clip_name for e in corpus.eval}
    assert not train & held
    assert set(eval_examples(corpus)) == set(SOURCE_IDS)              # every source holds some out
    for source, names in HOLDOUT.items():
        for name in names:
            assert f"{source}/{name}" in held and f"{source}/{name}" not in train
    # CMU 01 is one take: its held-out part follows its training part, no frame in both
    part = {e.clip_name.split(":")[1]: e.n_frames for e in corpus.examples if e.clip_name.startswith("cmu_01/")}
    assert part["held_out_part"] >= 240 and part["train_part"] > part["held_out_part"]


def test_a_body_of_the_wrong_scale_is_refused_by_name():
    small = np.repeat(rest_pose()[None], 4, axis=0) * 0.8       # a 1.37 m body: the salsa files as read
    with pytest.raises(BodyScaleError, match="salsa/60_01: the body measures 1.3"):
        check_body_scale("salsa/60_01", small)


def test_a_training_config_of_kind_motion_builds_its_augmented_dataset(shared_data, tmp_path):
    from core.train.config import TrainConfig
    from core.train.run import build_training_data
    cfg = TrainConfig.from_dict({
        "objective": "inbetween", "model": {"width": 16, "dilations": [1, 2]},
        "data": {"kind": "motion", "root": str(shared_data), "sources": ["cmu_01"], "window": 120,
                 "tempo_p": 1.0, "tempo_without_music": True, "rotate_p": 1.0, "body_p": 1.0,
                 "sampling": "frames", "style_balance": 0.5, "balance_by": "source"},
        "optim": {"batch_size": 2}})
    data = build_training_data(cfg, tmp_path)
    assert [e.clip_name for e in data.dataset.items] == ["cmu_01/01_playground:train_part"]
    assert data.card["kind"] == "motion" and "held_out_part" in data.card["sources"]["cmu_01"]["eval_clips"][0]
    item = data.dataset[0]
    assert item["tempo"] != 1.0 and item["motion"].shape == (120, 66)


def test_salsa_joins_the_dances_as_a_style_of_its_own_without_its_held_out_dance(shared_data):
    examples, info = styled_motion_examples(shared_data, ["cmu_salsa"], limit=2)
    assert len(examples) == 2 and info["cmu_salsa"]["clips"] == 2
    for e in examples:
        assert e.texts[0] == "a salsa" and e.warp_stats["style"] == "salsa" and not e.has_music
        assert e.split == "train" and e.clip_name.split("/")[1] not in HOLDOUT["cmu_salsa"]
        head_over_floor = np.median(e.positions[:, :, 1].max(axis=1) - e.positions[:, :, 1].min(axis=1))
        assert 1.3 < head_over_floor < 1.9, head_over_floor            # scaled to a person, not left at 1.37 m
    with pytest.raises(CorpusError, match="deepmimic is not a dance style's source"):
        styled_motion_examples(shared_data, ["deepmimic"])
