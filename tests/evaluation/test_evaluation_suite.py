"""The evaluation suite end to end: a tiny random checkpoint on two synthetic dances, and folders of NPZ files."""
from __future__ import annotations

import json

import numpy as np
import pytest

from core.evaluation import (
    FAMILIES,
    EvalItem,
    EvalSettings,
    EvaluationError,
    evaluate_checkpoint,
    evaluate_folder,
    keyframe_frames,
    shuffle_music,
    write_report,
)
from core.evaluation.cli import add_eval_parser
from core.features.audio import AUDIO_FPS, mel_frames_for
from core.io.npz import save_motion_npz
from core.metrics import bas_fact, fid_k, inbetween_error, linear_interpolation
from core.request_settings import RequestSettings
from core.skeleton import SMPL22
from core.testing import make_tiny_checkpoint, rest_pose

FPS = 30.0
BEAT_S = 0.5


def synthetic_dance(n_frames: int, seed: int) -> np.ndarray:
    """A rigid bounce whose speed stops on every beat (0.5 s), drifting forward, rest pose of SMPL22."""
    rng = np.random.default_rng(seed)
    t = np.arange(n_frames) / FPS
    amp = 0.04 + 0.03 * rng.random()
    pose = rest_pose(SMPL22).astype(np.float64)
    p = np.repeat(pose[None], n_frames, axis=0)
    p[..., 1] += (amp * np.sin(np.pi * t / BEAT_S) ** 2)[:, None]
    p[..., 2] += (0.2 * rng.random() * t)[:, None]
    # Arms swing (rigidly about the shoulders' height) so the kinetic features differ between joints and clips.
    arms = [SMPL22.index(n) for n in ("left_elbow", "right_elbow", "left_wrist", "right_wrist")]
    p[:, arms, 0] += (0.05 * rng.random() * np.sin(2 * np.pi * t / (2 * BEAT_S) + rng.random()))[:, None]
    return p.astype(np.float32)


def synthetic_mel(n_frames: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    la = mel_frames_for(n_frames, FPS)
    mel = -60.0 + 5.0 * rng.standard_normal((la, 80))
    beat_frames = np.round(np.arange(0, la / AUDIO_FPS, BEAT_S) * AUDIO_FPS).astype(int)
    mel[beat_frames[beat_frames < la]] += 40.0
    return mel.astype(np.float32)


def items(n: int = 2, n_frames: int = 64) -> list[EvalItem]:
    beats = np.arange(0, n_frames / FPS, BEAT_S)
    return [EvalItem(name=f"dance{i}", positions=synthetic_dance(n_frames, i), fps=FPS, beats=beats,
                     mel=synthetic_mel(n_frames, i), song=f"song{i % 2}") for i in range(n)]


TINY = EvalSettings(sampling=RequestSettings(steps=2, plant_feet=False), mm_samples=2, mm_inputs=1, inbetween_spacings=(15, 30), forecast_seed=40,
                    device="cpu", min_frames=8, threads=1)

METRIC_KEYS = {
    "beat_alignment": ["fact.model", "fact.ground_truth", "bailando.model", "bailando.ground_truth", "per_song"],
    "fid": ["fid_k.model", "fid_k.ground_truth", "fid_g.model", "fid_g.ground_truth"],
    "diversity": ["div_k.model", "div_k.ground_truth", "div_g.model", "div_g.ground_truth"],
    "multimodality": ["mm_k.model", "mm_g.model", "samples_per_input", "n_inputs"],
    "physical": ["pfc.model", "pfc.ground_truth", "foot_skating_ratio.model", "bone_std_cm_mean.model",
                 "bone_std_cm_max_bone.model", "bone_std_cm_worst.model", "symmetry_cm.model",
                 "per_bone_std_cm.bones"],
    "inbetweening": ["every_15.model_cm", "every_15.linear_cm", "every_30.model_cm", "every_30.linear_cm"],
    "forecasting": ["model_cm", "zero_velocity_cm", "seam_speed_mps", "seam_speed_max_mps",
                    "ground_truth_seam_speed_mps", "real_p99_mps", "fraction_within_clip_p99"],
    "music_use": ["shuffle", "bas_fact.true", "bas_fact.shuffled", "bas_bailando.true", "bas_bailando.shuffled",
                  "bas_fact.ground_truth_true", "bas_fact.ground_truth_shuffled"],
    "attention": ["levels", "curve.offsets_s", "window_s"],
}


def lookup(d: dict, dotted: str):
    for part in dotted.split("."):
        assert part in d, f"missing key {dotted!r} (at {part!r})"
        d = d[part]
    return d


@pytest.fixture(scope="module")
def tiny_ckpt(tmp_path_factory):
    return make_tiny_checkpoint(tmp_path_factory.mktemp("ckpt"), window=64)


@pytest.fixture(scope="module")
def checkpoint_run(tiny_ckpt, tmp_path_factory):
    data = items()
    results = evaluate_checkpoint(tiny_ckpt, split=data, settings=TINY)
    out = tmp_path_factory.mktemp("report")
    written = write_report(results, out)
    return data, results, out, written


def test_checkpoint_run_writes_report_json_and_plots(checkpoint_run):
    _, results, out, written = checkpoint_run
    for name in ("report.md", "results.json", "bas_per_song.png", "attention_on_beats.png",
                 "inbetween_vs_spacing.png"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    saved = json.loads((out / "results.json").read_text())
    assert saved == results
    assert set(saved["metrics"]) == set(FAMILIES) == set(METRIC_KEYS)
    for family, keys in METRIC_KEYS.items():
        for key in keys:
            lookup(saved["metrics"][family], key)
    run = saved["run"]
    assert run["checkpoint_sha256"] and len(run["checkpoint_sha256"]) == 64
    assert run["seeds"] == [0, 1] and run["torch"] and run["seconds"] > 0
    assert saved["settings"]["steps"] == 2
    report = (out / "report.md").read_text()
    for heading in ("## Quality checks", "## Beat alignment", "## FID and diversity", "## Multimodality",
                    "## Physical plausibility", "## In-betweening", "## Forecasting", "## Music use",
                    "## Attention on beats"):
        assert heading in report
    assert "FACT (over motion beats)" in report and "Bailando (over music beats)" in report


def test_checkpoint_run_numbers_are_consistent(checkpoint_run):
    data, results, _, _ = checkpoint_run
    m = results["metrics"]
    assert not results["skipped"], results["skipped"]
    # The linear baseline is the metric computed directly on the same keyframes.
    for s in (15, 30):
        direct = np.mean([inbetween_error(linear_interpolation(it.positions, keyframe_frames(it.n_frames, s)),
                                          it.positions, keyframe_frames(it.n_frames, s)) for it in data])
        assert m["inbetweening"][f"every_{s}"]["linear_cm"] == pytest.approx(100 * direct, rel=1e-9)
        assert m["inbetweening"][f"every_{s}"]["model_cm"] > 0
    # Ground-truth BAS is the real motion on its music; FID of the ground truth against itself is 0.
    assert m["beat_alignment"]["fact"]["ground_truth"] == pytest.approx(
        np.mean([bas_fact(it.positions, it.beats, FPS) for it in data]))
    assert m["fid"]["fid_k"]["ground_truth"] == pytest.approx(0.0, abs=1e-3)   # sqrtm of a rank-1 covariance
    assert m["physical"]["bone_std_cm_mean"]["ground_truth"] < 0.1      # nearly rigid (the arms swing)
    assert m["multimodality"]["n_inputs"] == 1 and m["multimodality"]["samples_per_input"] == 2
    assert m["multimodality"]["mm_k"]["model"] > 0
    fc = m["forecasting"]
    assert fc["zero_velocity_cm"] > 0 and fc["real_p99_mps"] > 0 and len(fc["per_item"]) == 2
    assert {"mid", "all"} <= set(m["attention"]["levels"])
    for v in m["attention"]["levels"].values():
        assert 0 <= v["fraction"] <= 1 and 0 < v["uniform_fraction"] <= 1
    assert m["music_use"]["shuffle"]["mode"] == "blocks"
    assert [c["passed"] for c in results["checks"]].count(None) == 0


def test_checkpoint_run_is_reproducible(tiny_ckpt, checkpoint_run):
    # Item i always uses seed + i, alone or among others: the first item alone gives the same numbers.
    data, results, _, _ = checkpoint_run
    again = evaluate_checkpoint(tiny_ckpt, split=data[:1], settings=TINY)
    for s in (15, 30):
        assert (again["metrics"]["inbetweening"][f"every_{s}"]["per_item"][0]
                == results["metrics"]["inbetweening"][f"every_{s}"]["per_item"][0])
    assert again["metrics"]["beat_alignment"]["per_item"][0] == results["metrics"]["beat_alignment"]["per_item"][0]
    assert again["run"]["seeds"] == [0]


def write_folder(folder, data, audio=None):
    folder.mkdir()
    for it in data:
        meta = {"music_start": 0.0}
        if audio is not None:
            meta["audio"] = str(audio)
        save_motion_npz(folder / f"{it.name}.npz", it.positions, FPS, SMPL22, **meta)
    return folder


def write_song(folder, seconds=2.5):
    import soundfile as sf

    sr = 16000
    y = np.zeros(int(seconds * sr), np.float32)
    for b in np.arange(0, seconds, BEAT_S):
        i = int(b * sr)
        y[i:i + 400] = 0.5 * np.sin(2 * np.pi * 1000 * np.arange(len(y[i:i + 400])) / sr)
    path = folder / "song.wav"
    sf.write(path, y, sr)
    (folder / "song.beats.json").write_text(json.dumps({"beats_seconds": list(np.arange(0, seconds, BEAT_S))}))
    return path


def test_ground_truth_against_itself(tmp_path):
    data = items(3)
    song = write_song(tmp_path)
    folder = write_folder(tmp_path / "gt", data, audio=song)
    results = evaluate_folder(folder, reference=folder, settings=EvalSettings(min_frames=8))
    m = results["metrics"]
    assert m["fid"]["fid_k"]["model"] == pytest.approx(0.0, abs=1e-3)
    assert m["fid"]["fid_g"]["model"] == pytest.approx(0.0, abs=1e-3)
    assert m["diversity"]["div_k"]["model"] == pytest.approx(m["diversity"]["div_k"]["ground_truth"])
    direct = np.mean([bas_fact(it.positions, it.beats, FPS) for it in data])
    assert m["beat_alignment"]["fact"]["model"] == pytest.approx(direct)
    assert m["beat_alignment"]["fact"]["ground_truth"] == pytest.approx(direct)
    # Files sharing audio/music_start are samples of one input.
    assert m["multimodality"]["n_inputs"] == 1 and m["multimodality"]["samples_per_input"] == 3
    assert set(results["skipped"]) == {"inbetweening", "forecasting", "music_use", "attention"}
    assert all(c["passed"] is None for c in results["checks"] if c["name"] != "bone lengths stay constant")
    written = write_report(results, tmp_path / "out")
    assert written["report"].is_file() and written["bas_per_song"].is_file()
    assert "needs a checkpoint" in written["report"].read_text()


def test_folder_with_beats_json_and_fid_against_other_set(tmp_path):
    gen = write_folder(tmp_path / "gen", items(3))
    ref_items = [EvalItem(name=f"ref{i}", positions=synthetic_dance(64, 10 + i), fps=FPS) for i in range(3)]
    ref = write_folder(tmp_path / "ref", ref_items)
    beats = tmp_path / "beats.json"
    beats.write_text(json.dumps(list(np.arange(0, 3, BEAT_S))))
    results = evaluate_folder(gen, reference=ref, beats=beats)
    direct = fid_k([it.positions for it in items(3)], [it.positions for it in ref_items], FPS)
    assert results["metrics"]["fid"]["fid_k"]["model"] == pytest.approx(direct)
    assert results["metrics"]["beat_alignment"]["fact"]["model"] is not None
    assert results["metrics"]["multimodality"]["n_inputs"] == 0     # no audio/text metadata: no groups


def test_cli_eval_on_a_folder(tmp_path, capsys):
    import argparse

    gen = write_folder(tmp_path / "gen", items(2))
    beats = tmp_path / "beats.json"
    beats.write_text(json.dumps({"dance0": [0.0, 0.5, 1.0, 1.5], "dance1": [0.25, 0.75, 1.25]}))
    parser = argparse.ArgumentParser(prog="mofusion")
    add_eval_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["eval", "--generated", str(gen), "--reference", str(gen), "--beats", str(beats),
                              "--out", str(tmp_path / "out"), "--spacings", "15,30,60"])
    assert args.func(args) == 0
    saved = json.loads((tmp_path / "out" / "results.json").read_text())
    assert saved["mode"] == "folder" and saved["settings"]["inbetween_spacings"] == [15, 30, 60]
    assert "report:" in capsys.readouterr().out


def test_shuffle_moves_the_beats_with_the_music():
    la = 200
    beats = np.arange(0.1, la / AUDIO_FPS, 0.4)
    mel = np.full((la, 80), -80.0, np.float32)
    mel[np.round(beats * AUDIO_FPS).astype(int)] = 0.0
    for mode in ("blocks", "shift"):
        out, moved, info = shuffle_music(mel, beats, mode, seed=3)
        assert out.shape == mel.shape and not np.array_equal(out, mel)
        loud = np.flatnonzero(out[:, 0] > -1) / AUDIO_FPS
        assert np.allclose(np.sort(loud), moved, atol=1.01 / AUDIO_FPS), mode
        assert info["mode"] == mode and info["description"]
    _, moved, info = shuffle_music(mel, beats, "shift", seed=3)
    phase = (info["offset_seconds"] / 0.4) % 1.0
    assert abs(phase - 0.5) < 0.1                      # half a beat off: never beat-aligned


def test_bad_settings_and_inputs_are_explained(tmp_path):
    with pytest.raises(EvaluationError, match="shuffle"):
        EvalSettings(shuffle="reverse")
    with pytest.raises(EvaluationError, match="spacings"):
        EvalSettings(inbetween_spacings=(1,))
    with pytest.raises(EvaluationError, match="no .npz"):
        evaluate_folder(tmp_path)
    with pytest.raises(EvaluationError, match="neither a folder"):
        evaluate_folder(tmp_path / "missing")


def test_cli_eval_checkpoint_on_a_folder_split(tiny_ckpt, tmp_path, capsys):
    import argparse

    song = write_song(tmp_path, seconds=2.5)
    split = write_folder(tmp_path / "real", items(2), audio=song)
    parser = argparse.ArgumentParser(prog="mofusion")
    add_eval_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["eval", "--checkpoint", str(tiny_ckpt), "--split", str(split), "--steps", "2",
                              "--mm-samples", "2", "--mm-inputs", "1", "--shuffle", "shift", "--device", "cpu",
                              "--threads", "1",
                              "--out", str(tmp_path / "out"), "--quiet"])
    assert args.func(args) == 0
    saved = json.loads((tmp_path / "out" / "results.json").read_text())
    assert saved["mode"] == "checkpoint" and saved["run"]["split"] == str(split)
    assert not saved["skipped"], saved["skipped"]
    assert saved["metrics"]["music_use"]["shuffle"]["mode"] == "shift"
    # The songs' beats came from the sidecar JSON: 0, 0.5, ... s, inside each 64-frame motion.
    assert saved["metrics"]["beat_alignment"]["fact"]["n"] == 2
    assert (tmp_path / "out" / "attention_on_beats.png").is_file()
    assert capsys.readouterr().out == ""


def test_held_out_corpus_pairs_end_to_end(shared_data, tiny_ckpt):
    from core.data.corpus import build_demo_corpus
    from core.evaluation.suite import corpus_items

    corpus = build_demo_corpus(shared_data, songs=("metal_madness", "war_of_freedom"), loops=("loop_amen",),
                               clips=("humanoid3d_dance_a", "humanoid3d_spin"), holdout_clips=("humanoid3d_spin",),
                               song_pairings=1, loop_pairings=1, clip_seconds=10.0, loop_seconds=30.0)
    held = corpus_items(corpus.eval)
    paired = [e for e in corpus.eval if e.has_music]
    assert len(held) == len(paired) and {it.song for it in held} >= {"metal_madness", "war_of_freedom"}
    for it, e in zip(held, paired, strict=True):
        assert it.mel.shape == (mel_frames_for(e.n_frames), 80)
        assert np.array_equal(it.mel, e.mel[:it.mel.shape[0]])        # on the mel grid: row 0 is frame 0
        assert np.allclose(it.beats, e.music_beats_in_span[e.music_beats_in_span < e.n_frames / FPS])
    settings = EvalSettings(sampling=RequestSettings(steps=2, plant_feet=False), max_items=3, max_frames=64, mm_inputs=0, device="cpu", threads=1)
    results = evaluate_checkpoint(tiny_ckpt, split=held, settings=settings)
    run = results["run"]
    assert run["n_items"] == 3 and set(run["frames"]) == {64}
    assert len({name.rsplit(" on ", 1)[1] for name in run["items"]}) == 3     # spread over the songs
    assert results["metrics"]["beat_alignment"]["fact"]["ground_truth"] > 0
    assert results["metrics"]["inbetweening"]["every_15"]["linear_cm"] > 0


def test_demo_split_rebuilds_the_corpus_the_checkpoint_was_trained_on():
    from core.evaluation.suite import _corpus_kw

    card = {"fps": 30, "split": {"holdout_song": "feelings", "holdout_clips": ["deepmimic/humanoid3d_walk"]},
            "pairing": {"method": "...", "song_pairings": 1, "loop_pairings": 0, "clip_seconds": 12.0, "seed": 7,
                        "min_rate": 0.8, "max_rate": 1.25, "max_skip": 2}}
    assert _corpus_kw({"data_card": card}) == {
        "holdout_song": "feelings", "holdout_clips": ("deepmimic/humanoid3d_walk",), "song_pairings": 1,
        "loop_pairings": 0, "clip_seconds": 12.0, "seed": 7, "min_rate": 0.8, "max_rate": 1.25, "max_skip": 2,
        "fps": 30}
    assert _corpus_kw({}) == {}


def test_the_music_check_needs_a_margin_that_stands_out_from_the_noise():
    """A music check passed by a hair (true 0.5548 vs shuffled 0.5544 with dance-to-dance noise 0.01) is not
    evidence of music use; the same means with consistent per-dance gains are."""
    from core.evaluation.suite import quality_checks

    def results(diffs):
        rows = [{"bas_fact": {"true": 0.55 + d, "shuffled": 0.55}, "bas_bailando": {"true": 0.24 + d, "shuffled": 0.24}}
                for d in diffs]
        mean = float(np.mean(diffs))
        mu = {"per_item": rows, "bas_fact": {"true": 0.55 + mean, "shuffled": 0.55},
              "bas_bailando": {"true": 0.24 + mean, "shuffled": 0.24}}
        empty = {"model_cm": None, "linear_cm": None}
        return {"metrics": {"music_use": mu, "inbetweening": {"every_15": empty, "every_30": empty},
                            "physical": {"bone_std_cm_max_bone": {"model": None}, "bone_std_cm_mean": {"model": None}},
                            "forecasting": {"seed_frames": 40, "seam_speed_max_mps": None, "seam_speed_mps": None,
                                            "real_p99_mps": None}}}

    def music(diffs):
        return next(c for c in quality_checks(results(diffs)) if c["name"] == "the dance follows its music")

    noisy = music([0.012, -0.011, 0.009, -0.008, 0.001, -0.002])       # mean +0.0002, se ~0.004
    assert noisy["passed"] is False and noisy["numbers"]["bas_fact"]["true"] > noisy["numbers"]["bas_fact"]["shuffled"]
    steady = music([0.010, 0.012, 0.009, 0.011, 0.010, 0.013])
    assert steady["passed"] is True
    np.testing.assert_allclose(steady["numbers"]["bas_fact"]["margin"], 0.0108333, atol=1e-6)
    assert music([0.02])["passed"] is False                              # one dance: no error bar, no verdict of use
