"""The bundled model's corpus: real music-dance pairs (Dance with Melody) beside the project's other real mocap.

Pairs: every Dance-with-Melody folder with a song (37), its motion on SMPL-22 at 30 fps (:mod:`core.data.dance_melody`)
and the song's log-Mel from the dance's offset on. The motion is put on the song's clock: its 25 fps frames are
stretched to the span the annotation gives (``(end - start) / frames``, 1.0076 on average; with it the waltzes'
speed minima lock to the bars more often, ``docs/data/dance_pairs.md``), and the start is moved onto the mel grid
(at most half a mel frame, 16 ms, later), so that the dataset's crops line up exactly with the mel frames
(CONTRIBUTING's alignment contract). Each dance's text is its style ("a waltz", "a cha-cha", ...), so one model is
conditioned on music and text together and a style prompt can pick the dance. Dances without a song (5) are
text-only examples of their style.

Test split, by song (each dance has its own song): :data:`TEST_DANCES`, six pairs of three styles, never seen in
training. The other mocap (:mod:`core.data.corpus`): ``mocap="text"`` adds its clips as text-only examples
(captions, no music: walks, climbs, acrobatics, two short dances), ``"paired"`` also its clips retimed onto songs
by beat-synchronous warping (music relations that no dancer made), ``"none"`` leaves it out. One source is left
out of training entirely, :data:`HELD_OUT_SOURCE` (CMU subject 01), to measure whether pins carry to motion of
a kind the model never saw.
"""
from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from core.data.corpus import Corpus, CorpusError, load_corpus_cache, save_corpus_cache
from core.data.dance_melody import STYLES, dance_folders, load_dance_melody, style_texts
from core.data.dataset import PairedExample
from core.data.rotations import resample_linear
from core.features.audio import AUDIO_FPS, N_MELS, SILENCE_DB, mel_frames_for
from core.features.rhythm import TRACK_FPS, resample_track, rhythm_track

CORPUS_VERSION = 5   # 3: rhythm tracks (core.features.rhythm); 4: their onset floor 80 dB below the peak;
#                      5: beats at the style's level (core.features.tempo), a waltz's bars in 3
TEST_DANCES = ("DANCE_C_6", "DANCE_R_4", "DANCE_R_9", "DANCE_W_6", "DANCE_W_15", "DANCE_W_31")
HELD_OUT_SOURCE = "cmu_01"
MOCAP_MODES = ("text", "paired", "none")
CITATION = (
    "T. Tang, J. Jia, H. Mao. Dance with Melody: An LSTM-autoencoder Approach to Music-oriented Dance Synthesis. "
    "ACM Multimedia 2018, 1598-1606; T. Tang, H. Mao, J. Jia. AniDance: Real-Time Dance Motion Synthesize to the "
    "Song. ACM Multimedia 2018, 1237-1239")
SOURCE = {"id": "dance_with_melody", "folder": "dance/dance_with_melody", "kind": "music-dance pairs",
          "what": "Dance with Melody: ballroom dances (cha-cha, rumba, tango, waltz) motion-captured to the music "
                  "they were danced to, from the authors' repository mhy12345/Music-to-Dance-Motion-Synthesis",
          "license": "no license stated; research use", "license_file": "licenses/dance_with_melody.NOTICE.md",
          "citation": CITATION}


def _on_mel_grid(positions: np.ndarray, offset_s: float, fps: float, scale: float = 1.0) -> tuple[np.ndarray, float]:
    """The motion on the song's clock, starting at the first mel-frame time at or after ``offset_s``: frame k plays
    at song time ``start + k / fps``, where motion time m plays at ``offset_s + scale * m``."""
    start = np.ceil(offset_s * AUDIO_FPS - 1e-9) / AUDIO_FPS
    shift = start - offset_s
    if shift < 1e-9 and scale == 1.0:
        return positions, float(offset_s)
    times = np.arange(positions.shape[0]) / fps
    song_end = times[-1] * scale - shift
    t_out = (np.arange(int(np.floor(song_end * fps + 1e-6)) + 1) / fps + shift) / scale
    return resample_linear(times, positions, t_out).astype(np.float32), float(start)


def _song_span(mel: np.ndarray, start_s: float, n_frames: int, fps: float) -> np.ndarray:
    la = mel_frames_for(n_frames, fps) + 2
    m0 = int(round(start_s * AUDIO_FPS))
    out = np.full((la, N_MELS), SILENCE_DB, dtype=np.float32)
    piece = mel[m0:m0 + la]
    out[:len(piece)] = piece
    return out


def _load_pair(folder: Path, fps: float, split: str) -> tuple[PairedExample, dict]:
    from core.features.audio import load_audio, log_mel
    from core.features.beats import beat_times
    from core.features.tempo import STYLE_METER

    clip = load_dance_melody(folder, fps=fps)
    audio = load_audio(clip.music, sr=16000)
    mel = log_mel(audio.samples, audio.sr)
    song_s = len(audio.samples) / audio.sr
    scale = clip.meta.get("song_span_scale") or 1.0
    pos, start = _on_mel_grid(clip.positions, clip.meta["music_offset_s"], fps, scale)
    n = min(pos.shape[0], int(np.floor((song_s - start) * fps)))     # the dance never outlasts its song
    pos = pos[:n]
    style = clip.meta["style"]
    beats = beat_times(audio.samples, audio.sr, style=style)        # the level a dancer of the style steps to
    rel = beats[(beats >= start) & (beats < start + n / fps)] - start
    # the song's rhythm on the example's frames: row k at song time start + k / fps
    track = resample_track(rhythm_track(audio.samples, audio.sr, beats, mel, meter=STYLE_METER.get(style)), (start + np.arange(n) / fps) * TRACK_FPS)
    ex = PairedExample(positions=pos, texts=clip.texts, clip_name=folder.name, song_id=folder.name,
                       music_start_seconds=start, mel=_song_span(mel, start, n, fps), music_beats_in_span=rel,
                       fps=fps, split=split, warp_stats={"style": clip.meta["style"]}, rhythm=track)
    info = {"name": folder.name, "style": clip.meta["style"], "frames": int(n), "seconds": round(n / fps, 2),
            "offset_s": round(start, 4), "song_span_scale": round(scale, 5), "song_s": round(song_s, 2), "split": split, "n_beats": int(rel.size),
            "rig_fit_mean_cm": round(clip.meta["rig_fit_mean_cm"], 2),
            "height_drift_removed_m": round(clip.meta["height_drift_removed_m"], 3)}
    return ex, info


def _load_text_only(folder: Path, fps: float) -> tuple[PairedExample, dict]:
    clip = load_dance_melody(folder, fps=fps)
    ex = PairedExample(positions=clip.positions, texts=clip.texts, clip_name=folder.name, fps=fps, split="train",
                       warp_stats={"style": clip.meta["style"]})
    return ex, {"name": folder.name, "style": clip.meta["style"], "frames": clip.n_frames,
                "seconds": round(clip.duration, 2), "split": "train", "text_only": True}


def _mocap_examples(root: Path, fps: float, mode: str, seed: int, cache_dir) -> tuple[list[PairedExample], dict]:
    if mode == "none":
        return [], {"mode": "none"}
    from core.data.corpus import build_demo_corpus
    demo = build_demo_corpus(root, fps=fps, seed=seed, cache_dir=cache_dir, holdout_clips=())
    keep = [e for e in demo.examples if not e.clip_name.startswith(HELD_OUT_SOURCE + "/")
            and (mode == "paired" or not e.has_music)]
    for e in keep:
        e.split = "train"
    return keep, {"mode": mode, "examples": len(keep), "held_out_source": HELD_OUT_SOURCE,
                  "clips": sorted({e.clip_name for e in keep}),
                  "hours": sum(e.n_frames for e in keep) / fps / 3600.0}


def build_dance_corpus(data_root, fps: float = 30, test=TEST_DANCES, mocap: str = "text", seed: int = 0,
                       cache_dir=None, folders=None) -> Corpus:
    """The pairs, the dances without a song and the other mocap (see the module docstring) as a :class:`Corpus`.

    ``test`` names the held-out dances; ``mocap`` is one of :data:`MOCAP_MODES`; ``folders`` (names) selects a
    subset of the dances, e.g. for a quick build in tests. ``cache_dir`` caches the result as ``.npz``.
    """
    t0 = time.perf_counter()
    root = Path(data_root)
    dance_root = root / SOURCE["folder"]
    if mocap not in MOCAP_MODES:
        raise CorpusError(f"mocap must be one of {', '.join(MOCAP_MODES)}, got {mocap!r}")
    found = dance_folders(dance_root)
    if folders is not None:
        found = [f for f in found if f.name in set(folders)]
    if not found:
        raise CorpusError(f"no Dance-with-Melody folders (DANCE_<style>_<n>) under {dance_root} "
                          "(set MOFUSION_DATA to the shared data folder)")
    unknown = sorted(set(test) - {f.name for f in found})
    if unknown and folders is None:
        raise CorpusError(f"test dances not found under {dance_root}: {', '.join(unknown)}")
    params = {"version": CORPUS_VERSION, "fps": fps, "test": sorted(test), "mocap": mocap, "seed": seed,
              "folders": None if folders is None else sorted(folders)}
    cache_path = None
    if cache_dir is not None:
        h = hashlib.sha1(json.dumps(params, sort_keys=True).encode())
        for f in found:
            for p in sorted(f.iterdir()):
                st = p.stat()
                h.update(f"{p}:{st.st_size}:{int(st.st_mtime)}".encode())
        cache_path = Path(cache_dir) / f"dance_corpus_{h.hexdigest()[:16]}.npz"
        if cache_path.is_file():
            corpus = load_corpus_cache(cache_path)
            corpus.info["from_cache"] = True
            return corpus

    examples, dances, skipped = [], [], []
    for folder in found:
        split = "eval" if folder.name in test else "train"
        try:
            if (folder / "audio.mp3").is_file():
                ex, info = _load_pair(folder, fps, split)
            else:
                ex, info = _load_text_only(folder, fps)
        except (ValueError, OSError) as exc:
            skipped.append(f"{folder.name}: {exc}")
            continue
        examples.append(ex)
        dances.append(info)
    mocap_ex, mocap_info = _mocap_examples(root, fps, mocap, seed, cache_dir)
    examples += mocap_ex
    info = _card(dances, mocap_info, params, skipped, fps)
    info["build_seconds"] = time.perf_counter() - t0
    info["from_cache"] = False
    corpus = Corpus(examples, info)
    if cache_path is not None:
        save_corpus_cache(cache_path, corpus)
    return corpus


def _card(dances: list[dict], mocap: dict, params: dict, skipped: list[str], fps: float) -> dict:
    pairs = [d for d in dances if not d.get("text_only")]
    per_style = {}
    for d in dances:
        s = per_style.setdefault(d["style"], {"pairs_train": 0, "pairs_test": 0, "text_only": 0, "minutes": 0.0})
        key = "text_only" if d.get("text_only") else ("pairs_test" if d["split"] == "eval" else "pairs_train")
        s[key] += 1
        s["minutes"] = round(s["minutes"] + d["seconds"] / 60.0, 2)
    return {
        "kind": "dance", "fps": fps, "sources": [dict(SOURCE)], "dances": dances, "per_style": per_style,
        "styles": sorted({STYLES[k] for k in STYLES}),
        "prompts": {style: style_texts(style)[0] for style in sorted(STYLES.values())},
        "split": {"test": params["test"], "rule": "by song: each dance has its own song; the test dances and their "
                                                  "songs are never seen in training"},
        "pairs": {"train": sum(d["split"] == "train" for d in pairs), "eval": sum(d["split"] == "eval" for d in pairs),
                  "text_only_dances": sum(bool(d.get("text_only")) for d in dances),
                  "minutes_paired": round(sum(d["seconds"] for d in pairs) / 60.0, 2)},
        "mocap": mocap, "skipped": skipped,
        "processing": "positions on SMPL-22 refitted onto fixed bone lengths per dance, capture height drift "
                      "removed, 25 -> 30 fps on the song's clock (offset start_position / 25 s, the motion stretched "
                      "to the annotated span (end - start) / frames, 1.0076 on average), the start moved onto the "
                      "mel grid (<= 16 ms)",
    }


def style_tempi(examples) -> dict[str, float]:
    """The reference tempo of each style (median BPM over its dances, each dance's tempo from the median
    interval of its tracked beats) and the median of the styles' (``"all"``): what tempo-locked generation
    warps a song to (:mod:`core.diffusion.tempo_lock`)."""
    per: dict[str, list[float]] = {}
    for e in examples:
        b = np.asarray(e.music_beats_in_span, dtype=np.float64)
        style = e.warp_stats.get("style")
        if not e.has_music or b.size < 8 or not style:
            continue
        bpm = 60.0 / float(np.median(np.diff(b)))
        per.setdefault(style, []).append(bpm)
    out = {k: round(float(np.median(v)), 2) for k, v in sorted(per.items())}
    if out:
        # "all" is the middle of the styles' tempi, not of the dances (26 of 37 are waltzes: their 87 BPM would
        # put a cha-cha song at a rate of 1.4 for a prompt without a style)
        out["all"] = round(float(np.median(list(out.values()))), 2)
    return dict(sorted(out.items()))
