"""Every motion source in ``../shared/data`` as one corpus of motion without music: what the in-betweener learns
motion in general from (issue 32), not these dances alone.

Sources (:data:`SOURCES`), each through its loader's retargeting to SMPL22 at the corpus rate, each clip's body
checked to be a person's size (:func:`core.data.body_checks.check_body_scale`; a source that is not fails the
build, naming it):

- ``ballroom``: the Dance-with-Melody motion, the 37 pairs' and the 5 motion-only folders' (no audio is read);
- ``cmu_salsa``: the 26 salsa takes (:mod:`core.data.cmu_salsa`: T-pose dropped, scaled, played at 60 fps);
- ``deepmimic``: the 15 humanoid clips and the 5 walker clips, loops tiled;
- ``cmu_01``: CMU subject 01's playground session, one long take;
- ``holosoma_climb``: the 5 climbing sequences.

Held out (:data:`HOLDOUT`), never in training: the ballroom test dances of the diffusion model's split (so its
test dances stay unseen by both networks), one whole salsa dance (lead and follow), the DeepMimic spin, the
fifth climb, and the last :data:`CMU01_HOLDOUT_SHARE` of CMU 01's take (a part: the take is the source's
only clip). Each example's source is ``warp_stats["source"]``, which the dataset can balance on.

The corpus is a :class:`core.data.corpus.Corpus` of music-free examples; with ``cache_dir`` it is kept as one
``.npz`` (the Dance-with-Melody motion has no license: keep the cache in an ignored folder, never in the repo).
"""
from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from core.data.augment import is_cyclic, tile_loop
from core.data.body_checks import check_body_scale
from core.data.corpus import Corpus, CorpusError, load_corpus_cache, save_corpus_cache
from core.data.dance_corpus import TEST_DANCES
from core.data.dance_melody import style_texts
from core.data.dataset import PairedExample

CORPUS_VERSION = 1
SOURCE_IDS = ("ballroom", "cmu_salsa", "deepmimic", "cmu_01", "holosoma_climb")
HOLDOUT = {
    "ballroom": TEST_DANCES,
    "cmu_salsa": ("60_05", "61_05"),              # dance 05, both partners
    "deepmimic": ("humanoid3d_spin",),
    "cmu_01": (),                                 # a part of its one take instead: CMU01_HOLDOUT_SHARE
    "holosoma_climb": ("mocap_climb_seq_4",),
}
CMU01_HOLDOUT_SHARE = 0.36     # 248 of its 688 frames at 30 fps: one 8 s crop
# Takes left out of training altogether, with the reason (the source's own list of faults, and a measurement).
SKIP = {"60_10": "trembles at the start (the source's note; its feet reach 22 m/s there)"}
LOOP_SECONDS = 16.0          # looping clips are tiled to this, as the demo corpus does


@dataclass
class SourceClip:
    """One loaded clip of a source, before the split."""

    source: str
    name: str
    positions: np.ndarray
    loopable: bool = False


def _source_files(root: Path) -> dict[str, list[Path]]:
    from core.data.cmu_salsa import salsa_files
    from core.data.dance_melody import dance_folders
    motion = root / "motion"
    files = {
        "ballroom": dance_folders(root / "dance" / "dance_with_melody"),
        "cmu_salsa": salsa_files(motion / "cmu_salsa") if (motion / "cmu_salsa").is_dir() else [],
        "deepmimic": sorted((motion / "deepmimic").glob("humanoid3d_*.txt"))
        + sorted((motion / "deepmimic" / "walker").glob("*.txt")),
        "cmu_01": sorted((motion / "cmu_01").glob("*.amc")),
        "holosoma_climb": sorted((motion / "holosoma_climb").glob("*.npy")),
    }
    return files


def clip_name(source: str, path: Path) -> str:
    """The clip's name within its source: the folder or file stem, the climbs without their frame range, the
    salsa takes without ``_scaled``."""
    stem = path.name if path.is_dir() else path.stem
    if source == "holosoma_climb":
        stem = stem.split("_joint_positions")[0]
    if source == "cmu_salsa":
        stem = stem.removesuffix("_scaled")
    if source == "deepmimic" and path.parent.name == "walker":
        stem = "walker_" + stem
    return stem


def load_source_clip(source: str, path: Path, fps: float) -> SourceClip:
    """One clip of ``source`` at ``fps`` through its loader; looping clips tiled to :data:`LOOP_SECONDS`."""
    from core.data.loaders import load_motion
    if source == "cmu_salsa":
        from core.data.cmu_salsa import load_cmu_salsa
        clip = load_cmu_salsa(path, fps=fps)
    else:
        clip = load_motion(path, fps=fps)     # a Dance-with-Melody folder: its motion only, the song is not read
    pos = clip.positions
    loopable = clip.meta.get("loop") == "wrap" and is_cyclic(pos, clip.skeleton, tolerance=0.12)
    if loopable and pos.shape[0] < LOOP_SECONDS * fps:
        pos = tile_loop(pos, int(math.ceil(LOOP_SECONDS * fps)), clip.skeleton)
    return SourceClip(source, clip_name(source, path), pos, loopable)


def _split(clip: SourceClip, fps: float) -> list[PairedExample]:
    """The clip as training and/or held-out examples."""
    def example(pos, split, suffix=""):
        return PairedExample(positions=pos, texts=[], clip_name=f"{clip.source}/{clip.name}{suffix}", fps=fps,
                             loopable=clip.loopable and split == "train" and not suffix, split=split,
                             warp_stats={"source": clip.source})
    if clip.source == "cmu_01":
        cut = int(round(clip.positions.shape[0] * (1.0 - CMU01_HOLDOUT_SHARE)))
        return [example(clip.positions[:cut], "train", ":train_part"), example(clip.positions[cut:], "eval", ":held_out_part")]
    return [example(clip.positions, "eval" if clip.name in HOLDOUT[clip.source] else "train")]


def _cache_path(cache_dir, params: dict, files: dict[str, list[Path]]) -> Path:
    h = hashlib.sha1(json.dumps(params, sort_keys=True).encode())
    for paths in files.values():
        for p in paths:
            for f in sorted(p.iterdir()) if p.is_dir() else [p]:
                st = f.stat()
                h.update(f"{f}:{st.st_size}:{int(st.st_mtime)}".encode())
    return Path(cache_dir) / f"motion_corpus_{h.hexdigest()[:16]}.npz"


def build_motion_corpus(data_root, fps: float = 30, sources=SOURCE_IDS, cache_dir=None, limit: int | None = None,
                        progress=None) -> Corpus:
    """The multi-source motion corpus (see the module docstring) as a :class:`Corpus`.

    ``sources`` selects some of :data:`SOURCE_IDS`; ``limit`` keeps the first ``limit`` training clips of each
    source besides its held-out ones (a quick build for tests); ``progress`` is called with each clip's name.
    """
    t0 = time.perf_counter()
    root = Path(data_root)
    unknown = sorted(set(sources) - set(SOURCE_IDS))
    if unknown:
        raise CorpusError(f"unknown motion source(s) {', '.join(unknown)}; known: {', '.join(SOURCE_IDS)}")
    all_files = _source_files(root)
    files = {}
    for s in sources:
        found = all_files[s]
        if not found:
            raise CorpusError(f"the motion source {s!r} has no files under {root} (set MOFUSION_DATA to the shared "
                              "data folder)")
        held = [p for p in found if clip_name(s, p) in HOLDOUT[s]]
        rest = [p for p in found if p not in held and clip_name(s, p) not in SKIP]
        files[s] = held + (rest[:limit] if limit is not None else rest)
    params = {"version": CORPUS_VERSION, "fps": fps, "sources": list(sources), "limit": limit,
              "holdout": {s: list(HOLDOUT[s]) for s in sources}, "cmu01_holdout": CMU01_HOLDOUT_SHARE,
              "skip": sorted(SKIP)}
    cache = _cache_path(cache_dir, params, files) if cache_dir is not None else None
    if cache is not None and cache.is_file():
        corpus = load_corpus_cache(cache)
        corpus.info["from_cache"] = True
        return corpus
    examples, measures = [], {}
    for s, paths in files.items():
        for p in paths:
            if progress is not None:
                progress(f"{s}/{clip_name(s, p)}")
            clip = load_source_clip(s, p, fps)
            measures.setdefault(s, []).append(check_body_scale(f"{s}/{clip.name}", clip.positions))
            examples += _split(clip, fps)
    info = _card(examples, measures, params, fps)
    info["build_seconds"] = round(time.perf_counter() - t0, 1)
    corpus = Corpus(examples, info)
    if cache is not None:
        save_corpus_cache(cache, corpus)
    info["from_cache"] = False
    return corpus


def _card(examples: list[PairedExample], measures: dict, params: dict, fps: float) -> dict:
    per = {}
    for e in examples:
        s = per.setdefault(e.warp_stats["source"], {"train_clips": [], "eval_clips": [], "train_minutes": 0.0,
                                                    "eval_minutes": 0.0})
        s[f"{e.split}_clips"].append(e.clip_name.split("/", 1)[1])
        s[f"{e.split}_minutes"] = round(s[f"{e.split}_minutes"] + e.n_frames / fps / 60.0, 2)
    for s, ms in measures.items():
        per[s]["height_m"] = [round(min(m["height_m"] for m in ms), 3), round(max(m["height_m"] for m in ms), 3)]
        per[s]["leg_m"] = [round(min(m["leg_m"] for m in ms), 3), round(max(m["leg_m"] for m in ms), 3)]
    return {"kind": "motion", "fps": fps, "sources": per, "params": params, "skipped": dict(SKIP),
            "rule": "held out by whole clip (CMU 01: by part of its one take); the ballroom test dances are the "
                    "diffusion model's; no audio is read"}


def held_out_positions(data_root, source: str, fps: float = 30.0) -> list[np.ndarray]:
    """World positions of ``source``'s held-out clips (:data:`HOLDOUT`; CMU 01: the last part of its take) at
    ``fps``, loaded without building the corpus."""
    out = []
    for path in _source_files(Path(data_root))[source]:
        if source != "cmu_01" and clip_name(source, path) not in HOLDOUT[source]:
            continue
        out += [e.positions for e in _split(load_source_clip(source, path, fps), fps) if e.split == "eval"]
    return out


def eval_examples(corpus: Corpus) -> dict[str, list[PairedExample]]:
    """The held-out examples per source, in :data:`SOURCE_IDS` order."""
    out: dict[str, list[PairedExample]] = {}
    for s in SOURCE_IDS:
        ex = [e for e in corpus.eval if e.warp_stats.get("source") == s]
        if ex:
            out[s] = ex
    return out


# The motion sources that are one dance style, by the style the diffusion model learns them as (issue 32: salsa as
# a style of its own; the other sources already come in as the demo corpus's captioned mocap, data.mocap "text").
MOTION_SOURCE_STYLES = {"cmu_salsa": "salsa"}


def styled_motion_examples(data_root, sources, fps: float = 30, cache_dir=None,
                           limit: int | None = None) -> tuple[list[PairedExample], dict]:
    """The training clips of ``sources`` (:mod:`core.data.motion_corpus`, its held-out clips left out) as
    music-free examples under their style's captions (:func:`style_texts`), with the style in ``warp_stats`` for
    the dataset's style balance; and a card entry per source. ``limit``: the first clips of each (a quick build)."""
    unknown = sorted(set(sources) - set(MOTION_SOURCE_STYLES))
    if unknown:
        raise CorpusError(f"data.motion_sources: {', '.join(unknown)} is not a dance style's source; choose from "
                          f"{', '.join(MOTION_SOURCE_STYLES)}")
    corpus = build_motion_corpus(data_root, fps=fps, sources=tuple(sources), cache_dir=cache_dir, limit=limit)
    out, info = [], {}
    for e in corpus.train:
        source = e.warp_stats["source"]
        style = MOTION_SOURCE_STYLES[source]
        out.append(PairedExample(positions=e.positions, texts=style_texts(style), clip_name=e.clip_name, fps=e.fps,
                                 split="train", warp_stats={"style": style, "source": source}))
        i = info.setdefault(source, {"style": style, "captions": style_texts(style), "clips": 0, "minutes": 0.0})
        i["clips"] += 1
        i["minutes"] = round(i["minutes"] + e.n_frames / e.fps / 60.0, 2)
    return out, info
