"""The quality checks of a music-to-dance model on the dance corpus's test songs (``bench/quality.py``).

Every number is reported beside its anchor (the real test dances, linear interpolation):

- **tempo**: each test window's song played 0.8x and 1.25x as fast (librosa's time stretch; its beats tracked
  again, as for any song), same seed, no prompt (the bar), and again with a prompt naming the song's style (the
  beats tracked at that style's level, as the app does for such a prompt); the ratios fast / slow of three pace
  measures (:mod:`core.evaluation.tempo`: speed minima per second, mean joint speed, speed centroid), averaged
  per song, beside the same measures of the real test windows played at the same rates (the anchors, about
  1.08 / 1.56 / 1.34). A model that ignores the music gives 1.0. Bars: mean joint speed ratio >= 1.30 and
  speed-centroid ratio >= 1.15, each > 3 standard errors above 1. Click tracks at 60, 120 and 180 BPM are
  reported beside.
- **style from the music**: no prompt; the style classifier (:mod:`core.evaluation.style`, fitted on the
  real training dances; its accuracy on the real test windows is reported beside) labels the dance with its
  song's style in >= 60 % of the windows.
- **beat alignment**: BAS (FACT and Bailando) for the true song and for the song shuffled in 0.5 s blocks, same
  seed, against the true beats; beside the real dances' own margin (true beats vs beats shifted by a random part
  of a beat). Not a bar: the real dances' own margin is near zero (see ``docs/data/dance_pairs.md``).
- **in-betweening**: whole poses every 15 / 30 frames on the test windows (with their music): the mean joint
  error on the free frames <= 0.8x / 0.9x linear interpolation's; and on :data:`HELD_OUT_SOURCE` clips the model
  never saw (no music) <= 1.0x at 30-frame gaps.
- **bones**: per-bone length std over a dance, mean over bones <= 1 cm, worst bone <= 2 cm (no Rigid bones).
- **feet and root**: foot skating ratio <= the real test dances' + 0.05; root jitter (mean norm of the root's
  second difference, cm per frame^2) <= 1.5x the real dances'.
- **feet on songs outside ballroom**: rock songs and drum loops (:mod:`core.evaluation.feet`): the mean skating of
  the app's dances <= the real test dances played at each song's lock rate + 0.05 (the songs within it beside).
- **style prompt**: each of the model's style prompts on every test song: the classifier labels >= 70 % of the
  dances generated with it as that style.
- **forecasting**: 40 seed frames from a real window; the speed at the seam <= the real test dances' 99th
  percentile of frame-to-frame joint speed.
"""
from __future__ import annotations

import functools
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from core.evaluation.style import StyleClassifier, windows
from core.request_settings import RequestSettings

TEMPO_FACTORS = (0.8, 1.25)
TEMPO_BARS = {"mean_speed": 1.30, "speed_centroid": 1.15}
INBETWEEN_BARS = {15: 0.8, 30: 0.9}     # keyframe spacing: the most of linear interpolation's error allowed
CLICK_BPMS = (60, 120, 180)
HELD_OUT_SOURCE = "cmu_01"
UNSEEN_DANCE_SOURCE = "cmu_salsa"           # another studio's capture of another dance: its held-out dance 05
UNSEEN_DANCE_BARS = {15: 0.85, 30: 0.9}
UNSEEN_NAMES = {HELD_OUT_SOURCE: "motion never trained on (cmu_01's held-out part of its playground take)",
                UNSEEN_DANCE_SOURCE: "dance never trained on (cmu_salsa's held-out dance 05, another studio)"}


@dataclass
class DanceCheckSettings:
    # how every dance is sampled (dance k of a check is drawn with seed ``sampling.seed + k``); its
    # ``plant_feet`` is the app's foot cleanup, which the checks run themselves so that they measure the dance
    # both as sampled and cleaned
    sampling: RequestSettings = field(default_factory=RequestSettings)
    seconds: float = 10.0              # length of each generated dance
    windows_per_song: int = 3          # test windows per test song
    tempo: bool = True
    style_prompts: bool = True
    oos_items: int = 8                 # held-out-source clips for in-betweening
    click_seeds: int = 3               # dances per click track (tempo check)
    # the tempo check's tracked beats: from the whole stretched song, as the app tracks a song a user opens
    # (False: from CONTEXT_S of song on each side of the window, the check's former reading)
    tempo_whole_song: bool = True
    feet_outside: bool = True          # the feet on rock songs and drum loops (core.evaluation.feet)

    def __post_init__(self):
        if not isinstance(self.sampling, RequestSettings):
            raise TypeError(f"sampling must be RequestSettings, got {type(self.sampling).__name__}")

    @property
    def seed(self) -> int:
        return self.sampling.seed

    @property
    def plant_feet(self) -> bool:
        return self.sampling.plant_feet

    @property
    def tempo_lock(self) -> bool:
        return self.sampling.tempo_lock

    def request(self, seed: int | None = None, tempo_lock: bool | None = None) -> RequestSettings:
        """The sampling settings of one dance. The feet are planted by the checks themselves (they measure the
        dance both as sampled and cleaned), so the request leaves them as sampled."""
        return self.sampling.replaced(plant_feet=False, seed=int(self.seed if seed is None else seed),
                                      tempo_lock=bool(self.tempo_lock if tempo_lock is None else tempo_lock))

    def to_dict(self) -> dict:
        """Flat: the sampling fields beside the checks' own."""
        d = {k: v for k, v in asdict(self).items() if k != "sampling"}
        return {**self.sampling.to_dict(), **d}


@dataclass
class TestWindow:
    song: str
    style: str
    start_frame: int                   # in the dance
    positions: np.ndarray              # (N, 22, 3) real dance
    mel: np.ndarray                    # (La, 80) aligned with frame 0
    beats: np.ndarray                  # music beats, seconds from frame 0
    audio: str                         # the song file
    song_start_s: float                # song time of frame 0
    source: np.ndarray | None = None   # the whole real dance (for the tempo anchors)
    music: object | None = None        # the dance's MusicCondition (its song from the dance's frame 0)
    fps: float = 30.0

    @property
    def start_s(self) -> float:
        """The window's start on its MusicCondition's clock."""
        return self.start_frame / self.fps

    def song_beats(self) -> np.ndarray:
        """All the dance's beats, in seconds from the window's start (past its end too)."""
        return np.asarray(self.music.beats, dtype=np.float64) - self.start_s


# --- data ---------------------------------------------------------------------------------------------------
def _corpus(data_root=None, cache_dir=None, test=None):
    from core.data.dance_corpus import TEST_DANCES, build_dance_corpus
    from core.paths import data_root as default_root
    root = Path(data_root) if data_root is not None else default_root()
    return build_dance_corpus(root, test=tuple(test or TEST_DANCES), mocap="none", cache_dir=cache_dir)


def test_windows(corpus, n_frames: int, per_song: int) -> list[TestWindow]:
    """``per_song`` windows of ``n_frames`` spread over each test dance (with the music)."""
    from core.data.dance_melody import dance_folders  # noqa: F401  (the folder scheme; songs live beside)
    from core.data.dataset import crop_mel

    out, conditions = [], {}
    for e in corpus.eval:
        if not e.has_music or e.n_frames < n_frames:
            continue
        starts = np.linspace(0, e.n_frames - n_frames, per_song).round().astype(int) if per_song > 1 else [0]
        for s in sorted(set(int(v) for v in starts)):
            b = e.music_beats_in_span - s / e.fps
            out.append(TestWindow(song=e.clip_name, style=e.warp_stats["style"], start_frame=s,
                                  positions=e.positions[s:s + n_frames],
                                  mel=crop_mel(e.mel, s, n_frames, e.fps, e.music_start_seconds),
                                  beats=b[(b >= 0) & (b < n_frames / e.fps)],
                                  audio=str(Path(_song_path(e.clip_name))),
                                  song_start_s=e.music_start_seconds + s / e.fps, source=e.positions,
                                  music=conditions.setdefault(e.clip_name, example_music(e)), fps=e.fps))
    return out


def example_music(e):
    """A corpus example's song as a :class:`core.pipeline.MusicCondition` on the example's clock (its frame 0 at
    0 s): the example's mel, beats and rhythm track, no audio needed."""
    from core.pipeline import MusicCondition
    return MusicCondition(mel=e.mel, beats=e.music_beats_in_span, duration=e.n_frames / e.fps, track=e.rhythm)


def _song_path(name: str) -> Path:
    from core.paths import data_root
    return data_root() / "dance" / "dance_with_melody" / name / "audio.mp3"


def style_training_windows(corpus, n_frames: int) -> tuple[list[np.ndarray], list[str], list[np.ndarray], list[str]]:
    """Real windows of the training dances (every half window) and of the test dances (back to back)."""
    tr_x, tr_y, te_x, te_y = [], [], [], []
    for e in corpus.examples:
        style = e.warp_stats.get("style")
        if not style or not e.clip_name.startswith("DANCE_"):
            continue
        if e.split == "eval":
            ws = windows(e.positions, n_frames, n_frames)
            te_x += ws
            te_y += [style] * len(ws)
        else:
            ws = windows(e.positions, n_frames, n_frames // 2)
            tr_x += ws
            tr_y += [style] * len(ws)
    return tr_x, tr_y, te_x, te_y


def held_out_motion(source: str, data_root=None, n_frames: int = 240, max_items: int = 8) -> list[np.ndarray]:
    """Crops of ``n_frames`` from the clips of a motion source that no model of this project trains on: the
    in-betweener's held-out clips (:data:`core.data.motion_corpus.HOLDOUT`; CMU 01: the last part of its one
    take), which the diffusion model never sees either. Consecutive crops, none overlapping, spread over the clips."""
    from core.data.motion_corpus import held_out_positions
    from core.paths import data_root as default_root
    root = Path(data_root) if data_root is not None else default_root()
    crops = []
    for pos in held_out_positions(root, source, 30.0):
        crops += [pos[s:s + n_frames] for s in range(0, pos.shape[0] - n_frames + 1, n_frames)]
    if len(crops) > max_items:
        crops = [crops[i] for i in np.linspace(0, len(crops) - 1, max_items).round().astype(int)]
    return crops


def oos_clips(data_root=None, n_frames: int = 240, max_items: int = 8) -> list[np.ndarray]:
    """Crops of CMU subject 01 that no model trains on (the in-betweener trains on the first part of its take)."""
    return held_out_motion(HELD_OUT_SOURCE, data_root, n_frames, max_items)


CONTEXT_S = 30.0          # song seconds around a stretched window that its beats are tracked on (whole_song=False)


@functools.lru_cache(maxsize=4)
def _stretched_song_analysis(audio_path: str, factor: float):
    """The whole song played ``factor`` times as fast and its :class:`core.features.beats.BeatAnalysis`, the
    samples let go once analysed (each style's beats come from the one envelope and salience)."""
    import librosa

    from core.features.audio import load_audio
    from core.features.beats import BeatAnalysis
    clip = load_audio(audio_path, sr=16000)
    wide = librosa.effects.time_stretch(np.asarray(clip.samples, np.float32), rate=factor)
    analysis = BeatAnalysis(wide, clip.sr)
    _ = analysis.levels                          # analysed now, so that the samples can go
    analysis.samples = None
    return analysis


def stretched_music(audio_path: str, song_start_s: float, n_frames: int, factor: float, fps: float = 30.0,
                    beats=None, style: str | None = None, whole_song: bool = True):
    """The song from ``song_start_s`` played ``factor`` times as fast (librosa's phase-vocoder time stretch,
    pitch kept), long enough for ``n_frames`` motion frames, as a MusicCondition from 0 s with its rhythm made
    from the stretched audio. ``beats`` (seconds from ``song_start_s`` on the original song's clock): its beats,
    moved by the stretch, as a tempo map would give them; None: tracked again, as the app does for a song
    without one, on the whole stretched song (``whole_song``: the app analyses the whole song a user opens; else
    on the stretched song around the window, :data:`CONTEXT_S` each side), at ``style``'s level when given
    (as the app tracks them for a prompt that names the style)."""
    import librosa

    from core.features.audio import AudioClip, load_audio
    from core.features.beats import beat_times
    clip = load_audio(audio_path, sr=16000)
    dur = n_frames / fps + 1.0
    a = int(round(song_start_s * clip.sr))
    piece = clip.samples[a:a + int(round(dur * factor * clip.sr)) + 2048]
    y = librosa.effects.time_stretch(np.asarray(piece, np.float32), rate=factor)
    if beats is not None:
        b = np.asarray(beats, dtype=np.float64) / factor
        beats = b[(b >= 0) & (b <= len(y) / clip.sr)]
    elif whole_song:
        b = _stretched_song_analysis(str(audio_path), float(factor)).beats(style) - song_start_s / factor
        beats = b[(b >= 0) & (b <= len(y) / clip.sr)]
    else:
        c = int(round(min(CONTEXT_S, song_start_s) * clip.sr))
        around = clip.samples[a - c:a + len(piece) + int(CONTEXT_S * clip.sr)]
        wide = librosa.effects.time_stretch(np.asarray(around, np.float32), rate=factor)
        b = beat_times(wide, clip.sr, style=style) - c / clip.sr / factor
        beats = b[(b >= 0) & (b <= len(y) / clip.sr)]
    return _condition(AudioClip(y, clip.sr), beats)


def click_music(bpm: float, n_frames: int, fps: float = 30.0, sr: int = 16000):
    """A click track at ``bpm`` (10 ms 1 kHz bursts) as a MusicCondition whose beats are the clicks."""
    from core.features.audio import AudioClip
    dur = n_frames / fps + 1.0
    y = np.zeros(int(dur * sr), np.float32)
    beats = np.arange(0.0, dur, 60.0 / bpm)
    burst = (0.5 * np.sin(2 * np.pi * 1000 * np.arange(int(0.01 * sr)) / sr)).astype(np.float32)
    for b in beats:
        i = int(b * sr)
        y[i:i + burst.size] += burst[:max(0, y.size - i)]
    return _condition(AudioClip(y, sr), beats)


def _condition(clip, beats=None):
    from core.features.audio import log_mel
    from core.pipeline import MusicCondition
    return MusicCondition(mel=log_mel(clip.samples, clip.sr), beats=beats, duration=clip.duration, clip=clip)


def shuffled_music(w: TestWindow, seed: int, block_s: float = 0.5):
    """The window's music with its mel shuffled in blocks (``shuffle_music(..., "blocks", seed, block_s)``), as a
    MusicCondition from 0 s: its beats moved with their blocks and its rhythm track rows moved the same way
    (each frame hears the rhythm of the song time its mel frame came from)."""
    from core.evaluation.suite import shuffle_music
    from core.features.audio import AUDIO_FPS
    from core.features.rhythm import TRACK_FPS, resample_track
    from core.pipeline import MusicCondition
    mel_s, beats_s, _ = shuffle_music(w.mel, w.beats, "blocks", seed, block_s)
    la = w.mel.shape[0]
    ramp = np.repeat(np.arange(la, dtype=np.float32)[:, None], w.mel.shape[1], axis=1)
    src, _, _ = shuffle_music(ramp, w.beats, "blocks", seed, block_s)
    n = w.positions.shape[0]
    m = np.arange(n) / TRACK_FPS * AUDIO_FPS
    k = np.clip(np.round(m).astype(np.int64), 0, la - 1)
    src_s = (src[k, 0] + (m - k)) / AUDIO_FPS                       # window seconds each row came from
    track = None
    if w.music is not None and w.music.track is not None:
        track = resample_track(w.music.track, (w.start_s + src_s) * TRACK_FPS)
    return MusicCondition(mel=mel_s, beats=np.sort(beats_s), duration=n / w.fps, track=track)


# --- measurements ---------------------------------------------------------------------------------------------
def root_jitter_cm(positions: np.ndarray) -> float:
    """Mean norm of the root's second difference, centimetres per frame^2."""
    r = np.asarray(positions, np.float64)[:, 0]
    return float(np.linalg.norm(r[2:] - 2 * r[1:-1] + r[:-2], axis=-1).mean() * 100)


def _mean_se(values) -> tuple[float, float]:
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], np.float64)
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")


def _style_prompt(pipe, style: str) -> str:
    """The prompt a user names ``style`` with: the model's own for it (the style menu's, "a waltz"), else the
    dataset's first caption for it."""
    from core.data.dance_melody import style_texts
    prompt = pipe.checkpoint_config.prompt_of(style)
    return prompt if prompt is not None else style_texts(style)[0]


def _check(name: str, rule: str, passed, numbers: dict, person: dict | None = None) -> dict:
    """A check's row. ``person`` (:meth:`_Generator.plausibility` of the dances it measured): a ratio on a motion
    that is not a person's fails, whatever the ratio says, and the judgement goes with the numbers."""
    if person is not None:
        numbers = numbers | {"plausible": person}
        if passed is not None:
            passed = bool(passed) and person["plausible"]
    return {"name": name, "rule": rule + ("; every dance a person's (core.plausibility)" if person else ""),
            "passed": None if passed is None else bool(passed), "numbers": numbers}


class _Generator:
    """Dances of one pipeline with fixed settings, each through :meth:`Pipeline.request` (the request path of
    the app and the CLI): ``gen(n, music, start, prompt, seed, constraint)``."""

    def __init__(self, pipe, settings: DanceCheckSettings):
        self.pipe, self.s = pipe, settings
        self.count = 0
        self.judged: list = []       # core.plausibility's judgement of every dance made, in order

    def plausibility(self, since: int = 0) -> dict:
        """The judgement of the dances made since the ``since``-th: all a person's, how many not, the worst."""
        js = self.judged[since:]
        bad = [j for j in js if not j.plausible]
        return {"plausible": not bad, "implausible": len(bad), "of": len(js),
                "worst": (bad[0] if bad else js[0]).line() if js else "no dance"}

    def __call__(self, n_frames, music=None, start: float = 0.0, prompt=None, seed=0, constraint=None,
                 raw: bool = False):
        """The dance (with the settings' foot cleanup); with ``raw`` the pair (cleaned, as sampled)."""
        pipe = self.pipe
        music = music if pipe.has_music else None
        req = pipe.request(int(n_frames), music=music, music_start=float(start), text=prompt or None,
                           settings=self.s.request(seed, tempo_lock=self.s.tempo_lock and music is not None),
                           constraint=constraint)
        self.count += 1
        sampled = pipe.sample(req).positions[0]
        out = sampled
        if self.s.plant_feet:
            from core.diffusion.sampler import planted
            from core.foot_cleanup import FootPlanting
            out = planted(sampled, FootPlanting.for_skeleton(pipe.skeleton, pipe.fps), constraint)
        from core.plausibility import judge
        self.judged.append(judge(out, pipe.skeleton, pipe.fps))
        return (out, sampled) if raw else out


def report_markdown(results: dict, title: str = "Quality of the model on the dance test songs") -> str:
    """The results as a Markdown report: the checks with their numbers, then every metric."""
    import json
    lines = [f"# {title}", ""]
    r = results["run"]
    lines += [f"Checkpoint `{r.get('checkpoint')}`; {r['samples']} dances generated in {r['seconds']:.0f} s; "
              f"settings `{json.dumps(r['settings'])}`.", "", f"Test windows: {', '.join(r['windows'])}.", "",
              "| check | rule | result | numbers |", "|---|---|---|---|"]
    for c in results["checks"]:
        verdict = "–" if c["passed"] is None else ("**PASS**" if c["passed"] else "**FAIL**")
        lines.append(f"| {c['name']} | {c['rule']} | {verdict} | `{json.dumps(_rounded(c['numbers']))}` |")
    lines += ["", "## Metrics", "", "```json", json.dumps(_rounded(results["metrics"]), indent=1), "```", ""]
    return "\n".join(lines)


def _rounded(obj):
    if isinstance(obj, float):
        return round(obj, 4)
    if isinstance(obj, dict):
        return {k: _rounded(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_rounded(v) for v in obj]
    return obj


def run_dance_checks(pipe, settings: DanceCheckSettings | None = None, data_root=None, cache_dir=None,
                     log=print) -> dict:
    """Generate and measure (module docstring); returns ``{"checks": [...], "metrics": {...}, "run": {...}}``."""
    from core.constraints import Constraint
    from core.evaluation.suite import keyframe_frames
    from core.metrics import bas_bailando, bas_fact
    from core.metrics.editing import inbetween_error, linear_interpolation
    from core.metrics.physical import bone_length_consistency, foot_skating_ratio

    s = settings or DanceCheckSettings()
    t0 = time.perf_counter()
    gen = _Generator(pipe, s)
    fps = pipe.fps
    n = int(round(s.seconds * fps))
    corpus = _corpus(data_root, cache_dir)
    wins = test_windows(corpus, n, s.windows_per_song)
    if not wins:
        raise ValueError("no test window is long enough: the dance corpus's test split is empty or too short")
    sk = pipe.skeleton
    metrics: dict = {}
    checks: list[dict] = []
    rng = np.random.default_rng(s.seed)

    # style classifier on the real dances
    tr_x, tr_y, te_x, te_y = style_training_windows(corpus, n)
    clf = StyleClassifier.fit(tr_x, tr_y, fps)
    real_acc = float(np.mean(np.array(clf.predict(te_x, fps)) == np.array(te_y)))
    metrics["style_classifier"] = {"classes": list(clf.classes), "train_windows": len(tr_x),
                                   "real_test_windows": len(te_x), "real_test_accuracy": real_acc}
    log(f"style classifier: {len(tr_x)} training windows, accuracy on {len(te_x)} real test windows {real_acc:.3f}")

    # the dances with their true music, no prompt
    true, true_raw = [], []
    for i, w in enumerate(wins):
        cleaned, sampled = gen(n, w.music, w.start_s, seed=s.seed + i, raw=True)
        true.append(cleaned)
        true_raw.append(sampled)
    true_person = gen.plausibility(0)
    log(f"{len(true)} dances to the test songs ({time.perf_counter() - t0:.0f} s); {true_person['worst']}")

    # tempo: three pace measures of dances to the song played slow and fast, beside the real windows played alike;
    # the stretched songs' beats tracked again as the app tracks a user's song, without a prompt (the bar) and with
    # a prompt that names the song's style (its beats tracked at that style's level, as the app and the CLI track
    # them for such a prompt), and as a tempo map gives them (the original beats moved by the stretch: the reference)
    if s.tempo:
        mark = gen.count
        from core.evaluation.tempo import pace, played_at, ratio_summary
        lo, hi = TEMPO_FACTORS
        runs = {"beats": ([], []), "tracked": ([], []), "styled": ([], [])}
        found_bpm: dict[str, dict] = {}       # the tempo of the beats found in each stretched window
        real_slow, real_fast = [], []
        for i, w in enumerate(wins):
            prompt = _style_prompt(pipe, w.style)
            for k, f in enumerate((lo, hi)):
                for how, lists in runs.items():
                    styled = how == "styled"
                    cond = stretched_music(w.audio, w.song_start_s, n, f, fps,
                                           beats=w.song_beats() if how == "beats" else None,
                                           style=pipe.style_of(prompt) if styled else None,
                                           whole_song=s.tempo_whole_song)
                    if how != "beats" and np.size(cond.beats) > 1:
                        found_bpm.setdefault(f"{w.song}@{w.start_frame}", {}).setdefault(f"{f:g}", {})[how] = \
                            float(60.0 / np.median(np.diff(cond.beats)))
                    lists[k].append(pace(gen(n, cond, prompt=prompt if styled else None, seed=s.seed + i), fps))
                (real_slow, real_fast)[k].append(pace(played_at(w.source, w.start_frame, n, f), fps))
        songs = [w.song for w in wins]
        model_r = ratio_summary(*runs["beats"], songs)
        tracked_r = ratio_summary(*runs["tracked"], songs)
        styled_r = ratio_summary(*runs["styled"], songs)
        real_r = ratio_summary(real_slow, real_fast, songs)
        clicks = {}
        for bpm in CLICK_BPMS:
            click = click_music(bpm, n, fps)
            got = [pace(gen(n, click, seed=s.seed + k), fps) for k in range(s.click_seeds)]
            clicks[str(bpm)] = {m: float(np.nanmean([g[m] for g in got])) for m in got[0]}
        slow, fast = runs["beats"]
        metrics["tempo"] = {"model": model_r, "model_beats_tracked": tracked_r,
                            "model_beats_tracked_style_prompt": styled_r, "real": real_r, "tempo_ratio": hi / lo,
                            "click_tracks": clicks, "found_bpm": found_bpm,
                            "mean_slow": {m: float(np.nanmean([d[m] for d in slow])) for m in slow[0]},
                            "mean_fast": {m: float(np.nanmean([d[m] for d in fast])) for m in fast[0]}}

        def _passes(m, bar, summary=tracked_r):
            r = summary[m]              # the bar is on what a user gets: beats found in the stretched audio
            return bool(np.isfinite(r["se"]) and r["ratio"] >= bar and (r["ratio"] - 1) > 3 * r["se"])
        numbers = {m: {"model": tracked_r[m]["ratio"], "se": tracked_r[m]["se"], "real": real_r[m]["ratio"],
                       "style_prompt": styled_r[m]["ratio"], "style_prompt_se": styled_r[m]["se"],
                       "beats_moved": model_r[m]["ratio"], "beats_moved_se": model_r[m]["se"]} for m in model_r} | {
            "songs": model_r["mean_speed"]["groups"],
            "style_prompt_meets_bars": all(_passes(m, b, styled_r) for m, b in TEMPO_BARS.items())}
        checks.append(_check("music use, tempo: the dance speeds up with the song",
                             f"song 1.25x vs 0.8x, its beats found in the stretched audio as the app finds them: mean "
                             f"joint speed ratio >= {TEMPO_BARS['mean_speed']} and speed centroid ratio >= "
                             f"{TEMPO_BARS['speed_centroid']}, each > 3 s.e. above 1 (real dances played alike, and "
                             "the original beats moved by the stretch, beside)",
                             all(_passes(m, b) for m, b in TEMPO_BARS.items()), numbers, gen.plausibility(mark)))
        log("tempo ratios " + ", ".join(f"{m} {model_r[m]['ratio']:.3f} +- {model_r[m]['se']:.3f} "
                                        f"(tracked {tracked_r[m]['ratio']:.3f}, with the style's prompt "
                                        f"{styled_r[m]['ratio']:.3f}, real {real_r[m]['ratio']:.3f})"
                                        for m in model_r) + f" ({time.perf_counter() - t0:.0f} s)")

    # style from the music
    labels = clf.predict(true, fps)
    share = float(np.mean([lab == w.style for lab, w in zip(labels, wins, strict=True)]))
    metrics["style_from_music"] = {"share": share, "labels": labels, "truth": [w.style for w in wins],
                                   "real_test_accuracy": real_acc}
    checks.append(_check("music use, style: no prompt, the song's style", ">= 60 % labelled with the song's style",
                         share >= 0.6, {"share": share, "windows": len(wins), "classifier_real_accuracy": real_acc},
                         true_person))

    # beat alignment, true vs shuffled
    rows = []
    for i, (w, p) in enumerate(zip(wins, true, strict=True)):
        if w.beats.size < 2:
            continue
        ps = gen(n, shuffled_music(w, s.seed + i, 0.5), seed=s.seed + i)
        period = float(np.median(np.diff(w.beats)))
        shifted = w.beats + rng.uniform(0.2, 0.8) * period
        rows.append({"fact_true": bas_fact(p, w.beats, fps), "fact_shuffled": bas_fact(ps, w.beats, fps),
                     "bailando_true": bas_bailando(p, w.beats, fps), "bailando_shuffled": bas_bailando(ps, w.beats, fps),
                     "real_fact": bas_fact(w.positions, w.beats, fps),
                     "real_fact_shifted": bas_fact(w.positions, shifted[shifted < n / fps], fps),
                     "real_bailando": bas_bailando(w.positions, w.beats, fps),
                     "real_bailando_shifted": bas_bailando(w.positions, shifted[shifted < n / fps], fps)})
    ba = {}
    for d in ("fact", "bailando"):
        mm, mse = _mean_se([r[f"{d}_true"] - r[f"{d}_shuffled"] for r in rows])
        rm, rse = _mean_se([r[f"real_{d}"] - r[f"real_{d}_shifted"] for r in rows])
        ba[d] = {"model_true": float(np.mean([r[f"{d}_true"] for r in rows])),
                 "model_shuffled": float(np.mean([r[f"{d}_shuffled"] for r in rows])),
                 "model_margin": mm, "model_margin_se": mse, "real": float(np.mean([r[f"real_{d}"] for r in rows])),
                 "real_margin": rm, "real_margin_se": rse}
    metrics["beat_alignment"] = ba
    checks.append(_check("beat alignment, true vs shuffled song (not a bar)", "reported beside the real dances' margin",
                         None, {d: {"model": ba[d]["model_margin"], "se": ba[d]["model_margin_se"],
                                    "real": ba[d]["real_margin"], "real_se": ba[d]["real_margin_se"]} for d in ba}))
    log(f"beat alignment done ({time.perf_counter() - t0:.0f} s)")

    # in-betweening: test windows with music, and the held-out source without
    ib = {}
    for spacing, bar in INBETWEEN_BARS.items():
        model_e, lin_e, mark = [], [], gen.count
        for i, w in enumerate(wins):
            keys = keyframe_frames(n, spacing)
            p = gen(n, w.music, w.start_s, seed=s.seed + i, constraint=Constraint.keyframes(w.positions, keys))
            model_e.append(inbetween_error(p, w.positions, keys))
            lin_e.append(inbetween_error(linear_interpolation(w.positions, keys), w.positions, keys))
        ratio = float(np.mean(model_e) / np.mean(lin_e))
        ib[f"every_{spacing}"] = {"model_cm": 100 * float(np.mean(model_e)), "linear_cm": 100 * float(np.mean(lin_e)),
                                  "ratio": ratio, "bar": bar}
        checks.append(_check(f"in-betweening every {spacing} frames, test dances",
                             f"<= {bar}x linear interpolation's mean joint error", ratio <= bar, ib[f"every_{spacing}"],
                             gen.plausibility(mark)))
    # motion no model here trains on: CMU 01's held-out part, and a whole salsa dance of another studio's capture
    for source, bars in ((HELD_OUT_SOURCE, {30: 1.0}), (UNSEEN_DANCE_SOURCE, UNSEEN_DANCE_BARS)):
        crops = held_out_motion(source, data_root, n_frames=240, max_items=s.oos_items) if s.oos_items else []
        if not crops:
            continue
        mark = gen.count
        for spacing in (15, 30):
            model_e, lin_e = [], []
            for i, c in enumerate(crops):
                keys = keyframe_frames(c.shape[0], spacing)
                p = gen(c.shape[0], None, seed=s.seed + i, constraint=Constraint.keyframes(c, keys))
                model_e.append(inbetween_error(p, c, keys))
                lin_e.append(inbetween_error(linear_interpolation(c, keys), c, keys))
            ib[f"{source}_every_{spacing}"] = {"model_cm": 100 * float(np.mean(model_e)),
                                               "linear_cm": 100 * float(np.mean(lin_e)),
                                               "ratio": float(np.mean(model_e) / np.mean(lin_e))}
        judged = gen.plausibility(mark)
        for spacing, bar in bars.items():
            r = ib[f"{source}_every_{spacing}"] | {"bar": bar, "clips": len(crops)}
            checks.append(_check(f"in-betweening on {UNSEEN_NAMES[source]}, every {spacing} frames",
                                 f"<= {bar}x linear interpolation", r["ratio"] <= bar, r, judged))
    metrics["inbetweening"] = ib
    log(f"in-betweening done ({time.perf_counter() - t0:.0f} s)")

    # distribution: FID_k and Div_k of the dances against the real test dances
    from core.metrics import div_k, fid_k
    try:
        metrics["fid_div"] = {"fid_k": float(fid_k(true, [w.positions for w in wins], fps)),
                              "div_k_model": float(div_k(true, fps)), "div_k_real": float(div_k([w.positions for w in wins], fps))}
    except ValueError as e:               # too few windows for a covariance: reported, not fatal
        metrics["fid_div"] = {"skipped": str(e)}

    # bones, feet, root
    bones = [bone_length_consistency(p, sk) for p in true]
    bmean, bworst = 100 * float(np.mean([b["mean"] for b in bones])), 100 * float(np.mean([b["max"] for b in bones]))
    metrics["bones"] = {"mean_cm": bmean, "worst_bone_cm": bworst,
                        "real_mean_cm": 100 * float(np.mean([bone_length_consistency(w.positions, sk)["mean"] for w in wins]))}
    checks.append(_check("bones without Rigid bones", "per-bone length std: mean <= 1 cm, worst bone <= 2 cm",
                         bmean <= 1.0 and bworst <= 2.0, metrics["bones"], true_person))
    sk_model = float(np.mean([foot_skating_ratio(p, sk, fps) for p in true]))
    sk_raw = float(np.mean([foot_skating_ratio(p, sk, fps) for p in true_raw]))
    sk_real = float(np.mean([foot_skating_ratio(w.positions, sk, fps) for w in wins]))
    j_model = float(np.mean([root_jitter_cm(p) for p in true]))
    j_real = float(np.mean([root_jitter_cm(w.positions) for w in wins]))
    metrics["feet_root"] = {"skating_model": sk_model, "skating_model_without_cleanup": sk_raw,
                            "skating_real": sk_real, "jitter_model_cm": j_model, "jitter_real_cm": j_real,
                            "foot_cleanup": bool(s.plant_feet)}
    checks.append(_check("feet and root", "foot skating (with the foot cleanup) <= real + 0.05; root jitter <= 1.5x real",
                         sk_model <= sk_real + 0.05 and j_model <= 1.5 * j_real, metrics["feet_root"], true_person))

    # feet on songs outside ballroom (rock songs, drum loops), the rule read at the rate the lock plays each dance
    if s.feet_outside:
        from core.evaluation.feet import SKATING_MARGIN, feet_outside_ballroom
        mark = gen.count
        out = feet_outside_ballroom(pipe, gen, wins, data_root)
        if out["of"]:
            metrics["feet_outside_ballroom"] = out
            checks.append(_check(
                "feet on songs outside ballroom", "foot skating as the app cleans it, mean over rock songs and drum "
                f"loops <= the real test dances played at each song's lock rate + {SKATING_MARGIN} (songs within "
                "it beside)", out["skating_mean"] <= out["real_at_rate_mean"] + SKATING_MARGIN,
                {k: out[k] for k in ("skating_mean", "real_at_rate_mean", "within", "of")}, gen.plausibility(mark)))
            log(f"feet outside ballroom: skating {out['skating_mean']:.3f} (real at the songs' rates "
                f"{out['real_at_rate_mean']:.3f}), {out['within']} of {out['of']} songs within "
                f"({time.perf_counter() - t0:.0f} s)")

    # style prompts
    prompts = pipe.checkpoint_config.prompts
    if s.style_prompts and prompts and pipe.has_text:
        songs = {}
        for w in wins:
            songs.setdefault(w.song, w)
        per_prompt, mark = {}, gen.count
        for style, prompt in sorted(prompts.items()):
            if style not in clf.classes:
                per_prompt[style] = {"share": None, "note": "no real dance of this style to train the classifier on"}
                continue
            got = [clf.predict([gen(n, w.music, w.start_s, prompt=prompt, seed=s.seed + k)], fps)[0]
                   for k, w in enumerate(songs.values())]
            per_prompt[style] = {"share": float(np.mean([g == style for g in got])), "labels": got, "prompt": prompt}
        metrics["style_prompt"] = per_prompt
        shares = [v["share"] for v in per_prompt.values() if v["share"] is not None]
        checks.append(_check("style prompt picks the style", ">= 70 % of the dances generated with each prompt",
                             bool(shares) and min(shares) >= 0.7,
                             {k: v["share"] for k, v in per_prompt.items()} | {"classifier_real_accuracy": real_acc},
                             gen.plausibility(mark)))
        log(f"style prompts done ({time.perf_counter() - t0:.0f} s)")

    # forecasting seam
    from core.metrics.editing import seam_velocity
    real_speed = np.concatenate([np.linalg.norm(np.diff(w.positions, axis=0), axis=-1).reshape(-1) * fps for w in wins])
    p99 = float(np.percentile(real_speed, 99))
    seams, mark = [], gen.count
    for i, w in enumerate(wins):
        p = gen(n, w.music, w.start_s, seed=s.seed + i, constraint=Constraint.seed_frames(w.positions, 40))
        seams.append(seam_velocity(p, 40, fps).seam_speed)
    metrics["forecasting"] = {"max_seam_speed_mps": float(np.max(seams)), "mean_seam_speed_mps": float(np.mean(seams)),
                              "real_p99_mps": p99}
    checks.append(_check("forecasts continue their seed without a jump", "seam speed <= the real dances' p99",
                         float(np.max(seams)) <= p99, metrics["forecasting"], gen.plausibility(mark)))

    return {"checks": checks, "metrics": metrics,
            "run": {"settings": s.to_dict(), "windows": [f"{w.song}@{w.start_frame}" for w in wins],
                    "samples": gen.count, "seconds": time.perf_counter() - t0, "checkpoint": pipe.path}}
