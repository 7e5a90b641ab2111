"""A loaded checkpoint with its conditioning: the one object the CLI and the GUI talk to."""
from __future__ import annotations

from collections.abc import Generator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from core.device import configure_threads, resolve_device
from core.diffusion import NoiseSchedule
from core.diffusion.long import generate_long
from core.diffusion.sampler import SampleRequest, SampleResult, check_precision, sample_stream
from core.features import AudioClip, load_audio, log_mel, mel_frames_for, mel_window, tempo_map_beats
from core.io.checkpoint import CheckpointConfig, build_model_checked, load_checkpoint
from core.model import MoFusionUNet, UNetConfig
from core.motion_repr import Normalizer
from core.paths import demo_checkpoint, demo_song  # noqa: F401  (also the pipeline's API)
from core.request_settings import RequestSettings
from core.skeleton import Skeleton


class _Beats:
    """``MusicCondition.beats``: given, or found from the clip on first read (the tracker imports librosa,
    scipy and numba, seconds that a generation does not need: the beats are for display and metrics)."""

    def __get__(self, obj, objtype=None):
        if obj is None:
            return self
        beats = obj.__dict__["_beats"]
        if beats is None:
            if obj.clip is None:
                raise ValueError("this MusicCondition has neither beats nor the audio clip to find them in")
            beats = song_beats(obj.clip, obj.style)
            obj.__dict__["_beats"] = beats
        return beats

    def __set__(self, obj, value):
        obj.__dict__["_beats"] = None if value is None else np.asarray(value, dtype=np.float64)


@dataclass
class MusicCondition:
    """A song prepared for conditioning: its log-Mel frames and, for display and metrics only, its beats.

    ``beats=None`` with a ``clip`` finds them when they are first read."""

    mel: np.ndarray            # (T, 80) at AUDIO_FPS
    beats: np.ndarray = field(repr=False)       # seconds (not in the repr: printing must not track beats)
    duration: float
    path: str | None = None
    clip: AudioClip | None = field(default=None, repr=False)

    track: np.ndarray | None = field(default=None, repr=False)   # the rhythm track, made on first use
    # the style (core.features.tempo.STYLE_TEMPO_PRIOR's keys) whose level beats found from the clip are at
    style: str | None = field(default=None, repr=False)

    def window(self, start_seconds: float, n_frames: int, fps: float) -> np.ndarray:
        return mel_window(self.mel, start_seconds, n_frames, fps)

    def rhythm_track(self) -> np.ndarray:
        """The song's rhythm track (:mod:`core.features.rhythm`), made once: from the audio, or, for a condition
        without its clip, from the mel and the beats (no chroma)."""
        if self.track is None:
            from core.features.rhythm import rhythm_track, track_from_mel
            if self.clip is not None:
                self.track = rhythm_track(self.clip.samples, self.clip.sr, self.beats, self.mel)
            else:
                self.track = track_from_mel(self.mel, self.beats, self.duration)
        return self.track

    def rhythm(self, start_seconds: float, n_frames: int, fps: float, rate: float = 1.0) -> np.ndarray:
        """The model's rhythm channels ``(n_frames, RHYTHM_DIM)`` for a motion window from ``start_seconds``."""
        from core.features.rhythm import rhythm_window
        return rhythm_window(self.rhythm_track(), start_seconds, n_frames, fps, rate)


MusicCondition.beats = _Beats()     # set after the dataclass is made, so the field stays required and lazy


def song_beats(clip: AudioClip, style: str | None = None) -> np.ndarray:
    """The song's beats: an exact tempo map when the song has one beside it (``<name>.beats.json`` or a
    ``notes.mid`` in its folder), else the tracker (:mod:`core.features.tempo`), at ``style``'s level if given."""
    if clip.path:
        p = Path(clip.path)
        sidecar = p.with_name(p.stem + ".beats.json")
        if sidecar.exists():
            from core.features.beats import read_beats_json
            try:
                return read_beats_json(sidecar)     # bounded and checked (AudioError names the problem)
            except ValueError:
                pass  # a broken sidecar falls back to tracking
        midi = p.with_name("notes.mid")
        if midi.exists():
            try:
                return tempo_map_beats(midi, duration=clip.duration)
            except (ValueError, OSError):
                pass
    # the clip's own analysis: the beats at another style's level (a second condition of the same clip, a prompt
    # naming a style) reuse its onset envelope and tempo salience instead of analysing the audio again
    from core.features.beats import clip_analysis
    return clip_analysis(clip).beats(style)




def _later_candidates(constraint):
    """A constraint with a candidates axis without its first candidate (that one is the estimate itself)."""
    from core.constraints import Constraint
    v = np.asarray(constraint.values)
    return constraint if v.ndim == 3 else Constraint(constraint.mask.copy(), v[1:].copy())


# A request up to this many training windows long runs as one pass (the U-Net is convolutional in time): a 10 s
# dance tempo-locked to a song up to 1.6x its style's tempo is 480 frames at reference time, and as two windows
# it took two network calls a step instead of one (bench/sampler.py)
ONE_PASS_WINDOWS = 2.0


class Pipeline:
    def __init__(self, model: MoFusionUNet, config: dict, device: torch.device, card: str | None = None,
                 path: str | None = None, precision: str = "fp32"):
        self.model = model.eval()
        self.precision = check_precision(precision)   # of the network's forward pass: "fp32" or "bf16"
        self.config = config
        self.checkpoint_config = CheckpointConfig.from_dict(config)    # what its conditioning says, typed
        self.device = device
        self.card = card
        self.path = path
        self.schedule = NoiseSchedule.from_dict(config["schedule"])
        self.normalizer = Normalizer.from_dict(config["normalization"])
        self.skeleton = Skeleton.from_dict(config["skeleton"])
        self.fps = float(config["fps"])
        from core.character import Character
        # the dancer every request is put on (core.character): the bones of its keys or of the dance's first window
        self.character = Character.for_skeleton(self.skeleton, self.fps)
        self._text_encoder = None
        self.inbetween_choice: list[str] = []     # what made the last most_likely_inbetween, per candidate

    @classmethod
    def from_checkpoint(cls, path: str | Path | None = None, device: str = "auto", threads: int | None = None,
                        precision: str = "fp32"):
        """Open a safetensors checkpoint (default: the bundled demo model) on ``device``. ``precision="bf16"``
        runs the network under bfloat16 autocast, an explicit option (see ``sample_stream``)."""
        check_precision(precision)
        path = Path(path) if path is not None else demo_checkpoint()
        dev = resolve_device(device)
        if dev.type == "cpu":
            configure_threads(threads)
        state, config, card = load_checkpoint(path)
        # a config declaring a larger model than its weights is refused before the excess is allocated
        model = build_model_checked(lambda: MoFusionUNet(UNetConfig.from_dict(config["model"])), state, str(path))
        return cls(model.to(dev), config, dev, card, str(path), precision)

    # --- facts -----------------------------------------------------------------------------------
    @property
    def ucfg(self) -> UNetConfig:
        return self.model.cfg

    @property
    def has_music(self) -> bool:
        return bool(self.model.cfg.music_dim)

    @property
    def has_text(self) -> bool:
        return bool(self.model.cfg.text_dim)

    @property
    def window(self) -> int:
        """Training crop length: longer requests are generated in overlapping windows."""
        return self.checkpoint_config.window

    # --- conditions ------------------------------------------------------------------------------
    def music_condition(self, audio: str | Path | AudioClip, style: str | None = None) -> MusicCondition:
        """The song as the model hears it; its beats are found when first read, at ``style``'s level (e.g. the
        prompt's, :meth:`style_of`) when given."""
        clip = audio if isinstance(audio, AudioClip) else load_audio(audio)
        return MusicCondition(mel=log_mel(clip.samples, clip.sr), beats=None,      # found when first read
                              duration=clip.duration, path=clip.path, clip=clip, style=style)

    def encode_text(self, text: str) -> tuple[np.ndarray, np.ndarray]:
        if self._text_encoder is None:
            from core.features.text import make_text_encoder
            self._text_encoder = make_text_encoder(self.checkpoint_config.text_encoder)
        emb, mask = self._text_encoder.encode([text])
        return emb[0], mask[0]

    @property
    def style_tempi(self) -> dict[str, float]:
        """Each training style's median tempo (BPM) and ``"all"``; empty for a model trained without them."""
        return dict(self.checkpoint_config.style_tempo)

    def style_of(self, text: str | None) -> str | None:
        """The training style a prompt names (the style menu's prompts, e.g. "a waltz"), or None."""
        return self.checkpoint_config.style_of(text)

    def reference_tempo(self, text: str | None = None) -> float:
        """The tempo a tempo-locked dance is generated at: that of the style the prompt names (the style
        menu's prompts, e.g. "a waltz"), else of all the training dances."""
        tempi = self.style_tempi
        if "all" not in tempi:
            raise ValueError(f"this model ({self.path}) was trained without style tempi: tempo lock needs a model "
                             "trained on music-dance pairs by this version")
        style = self.style_of(text)
        return float(tempi[style] if style else tempi["all"])

    def request(self, n_frames: int, music: MusicCondition | None = None, music_start: float = 0.0,
                text: str | None = None, settings: RequestSettings | None = None, **options) -> SampleRequest:
        """A sampler request for ``n_frames`` at the model fps, music sliced from ``music_start`` seconds.

        ``settings`` (default :class:`RequestSettings`'s defaults) says how it is sampled; ``options`` of the
        same names override them one by one (``steps=4``), the rest go to :class:`SampleRequest` as they are
        (``constraint``, ``warm_start``, ``capture_attention``). ``rigid`` rebuilds the motion on the model's
        skeleton with one length per bone; ``plant_feet`` holds the feet during their contacts
        (:mod:`core.foot_cleanup`); ``tempo_lock`` generates the dance at its style's reference tempo and warps
        it onto the song (:mod:`core.diffusion.tempo_lock`; where there is music and the model knows its styles'
        tempi, ``checkpoint_config.tempo_lock_available``)."""
        from core.limits import REQUEST_FRAMES, TEXT_CHARS
        changes, extra = RequestSettings.split(options)
        s = (settings or RequestSettings()).replaced(**changes)
        # checked before the music window or the text encoder allocate anything for them
        if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or \
                not 1 <= n_frames <= REQUEST_FRAMES:
            raise ValueError(f"a request is 1 to {REQUEST_FRAMES} frames long, got {n_frames!r}")
        if text and len(text) > TEXT_CHARS:
            raise ValueError(f"the text prompt is {len(text):,} characters long; the limit is {TEXT_CHARS:,}")
        mel = None
        if music is not None and self.has_music:
            mel = music.window(music_start, n_frames, self.fps)
            if self.model.cfg.rhythm_dim:
                extra["rhythm"] = music.rhythm(music_start, n_frames, self.fps)
        emb = None
        if text and self.has_text:
            emb = self.encode_text(text)
        if s.rigid:
            extra["rigid_parents"] = tuple(self.skeleton.parents)
        extra.setdefault("character", self.character)
        if s.plant_feet:
            from core.foot_cleanup import FootPlanting
            extra["plant_feet"] = FootPlanting.for_skeleton(self.skeleton, self.fps)
        constraint = extra.get("constraint")
        if constraint is not None and extra.get("warm_start") is None and s.inbetween_strength < 1.0:
            estimate = self.most_likely_inbetween(constraint)
            if estimate is not None:                # the diffusion adds the dance's texture to it (stream)
                extra["inbetween"], extra["inbetween_by"] = estimate, self.inbetween_choice[0]
        if s.tempo_lock and mel is not None and self.checkpoint_config.tempo_lock_available:     # else on the song's own clock
            extra["tempo_lock"] = self._tempo_lock(music, music_start, int(n_frames), text)
        return SampleRequest(n_frames=int(n_frames), music=mel, text=emb, settings=s, **extra)

    # --- the in-betweener (a model folder's inbetweener.safetensors; core.model.inbetweener) ------------
    @property
    def inbetweener(self):
        """``(Inbetweener, Normalizer, config)`` from the model's folder (or :meth:`use_inbetweener`), None
        where the folder has none."""
        if not hasattr(self, "_inbetweener"):
            from core.io.inbetweener_file import has_inbetweener
            folder = Path(self.path) if self.path else None
            self._inbetweener = None
            if folder is not None and has_inbetweener(folder):
                self.use_inbetweener(folder)
        return self._inbetweener

    def use_inbetweener(self, folder: str | Path | None) -> None:
        """Join keys with the in-betweener in ``folder`` (None: without one, the diffusion alone)."""
        if folder is None:
            self._inbetweener = None
            return
        from core.io.inbetweener_file import load_inbetweener
        net, norm, config = load_inbetweener(folder)
        if norm.n_features != self.normalizer.n_features or float(config.get("fps", self.fps)) != self.fps:
            raise ValueError(f"the in-betweener in {folder} is for {norm.n_features // 3} joints at "
                             f"{config.get('fps')} fps; this model has {self.normalizer.n_features // 3} at {self.fps:g}")
        self._inbetweener = (net.to(self.device), norm, config)

    def most_likely_inbetween(self, constraint) -> np.ndarray | None:
        """The most likely in-between of the keys, world positions ``(N, J, 3)`` (or ``(K, N, J, 3)`` for a
        constraint with candidates), NaN before the first and after the last key: the in-betweener's estimate, or
        an interpolation where the keys themselves say it is the better guess (:mod:`core.inbetweening`; which one
        is in :attr:`inbetween_choice`). It applies where every frame is a whole-pose key or free and some free
        frame lies between two keys; None elsewhere, or without an in-betweener."""
        from core.inbetweening import solve
        ib = self.inbetweener
        if ib is None or constraint is None or not constraint.any:
            return None
        m = constraint.mask
        whole, free = m.all(axis=1), ~m.any(axis=1)
        keys = np.flatnonzero(whole)
        if not (whole | free).all() or keys.size < 2 or not free[keys[0]:keys[-1]].any():
            return None
        a, b = int(keys[0]), int(keys[-1]) + 1            # the span it was trained on: a key at each end
        net, norm, _ = ib
        values = np.asarray(constraint.values, np.float64)
        flat = (values if values.ndim == 4 else values[None])[:, a:b]
        pos, self.inbetween_choice = solve(net, norm, flat, whole[a:b], self.device)
        full = np.full((pos.shape[0], m.shape[0], *pos.shape[2:]), np.nan)
        full[:, a:b] = pos
        return full if values.ndim == 4 else full[0]

    def _tempo_lock(self, music: MusicCondition, start: float, n_frames: int, text: str | None):
        from core.diffusion.tempo_lock import TempoLock, reference_music, time_map
        from core.features.audio import AUDIO_FPS
        ref = self.reference_tempo(text)
        tm = time_map(music.beats, start, n_frames, self.fps, ref)
        mel = reference_music(music.mel, start, tm, AUDIO_FPS, mel_frames_for(tm.n_ref, self.fps))
        rhythm = None
        if self.model.cfg.rhythm_dim:
            from core.features.rhythm import rhythm_at
            rhythm = rhythm_at(music.rhythm_track(), start + tm.song_times, tm.rates)
        return TempoLock(tm, mel, rhythm, ref)

    # --- sampling --------------------------------------------------------------------------------
    def stream(self, request: SampleRequest) -> Generator:
        """Yields progress per step; returns a :class:`SampleResult`. Long requests go window by window; a
        tempo-locked one is generated at its reference tempo and warped back (its steps then carry the whole
        dance's preview). With an in-betweener's estimate (``request.inbetween``) see :meth:`_inbetween`."""
        if request.inbetween is not None:
            return self._inbetween(request)
        return self._one_pass(request)

    def _inbetween(self, request: SampleRequest) -> Generator:
        """Keys joined from the in-betweener's estimate. Keys at both ends: the first candidate is the estimate
        itself (the most likely in-between; feet planted, keys exact), the others the estimate re-noised to
        ``inbetween_strength`` and denoised, the dance's texture around it. Free frames beyond the keys: the
        diffusion makes the whole dance first, then every candidate runs again from that dance with the estimate
        between the keys, re-noised to ``inbetween_strength``."""
        import dataclasses
        est = np.asarray(request.inbetween, np.float64)
        s = request.settings
        plain = dataclasses.replace(request, inbetween=None)
        if np.isnan(est).any():
            first = yield from self._one_pass(plain)
            warm = np.where(np.isnan(est), first.positions, est)   # (K, N, J, 3): the dance, the estimate between
            result = yield from self._one_pass(dataclasses.replace(
                plain, warm_start=warm, settings=s.replaced(warm_strength=s.inbetween_strength)))
            return dataclasses.replace(result, n_steps=first.n_steps + result.n_steps)
        likely = (est[None] if est.ndim == 3 else est[:1]).astype(np.float32)
        # the in-betweener predicts each joint on its own (a forearm measured 8 cm short between two keys) and an
        # interpolation of positions shortens a turning limb: the in-between goes on the keys' bones, feet kept
        if request.character is not None:
            from core.diffusion.sampler import on_character
            likely = on_character(likely, request.character, request.constraint)
        if request.plant_feet is not None:
            from core.diffusion.sampler import planted
            likely = planted(likely, request.plant_feet, request.constraint)
        n_steps, positions = 0, [likely]
        if s.candidates > 1:
            rest = est if est.ndim == 3 else est[1:]
            textured = yield from self._one_pass(dataclasses.replace(
                plain, warm_start=rest, constraint=_later_candidates(request.constraint),
                settings=s.replaced(warm_strength=s.inbetween_strength, candidates=s.candidates - 1)))
            positions.append(textured.positions)
            n_steps = textured.n_steps
        from core.motion_repr import positions_to_features
        out = np.concatenate(positions).astype(np.float32)
        return SampleResult(positions=out, features=positions_to_features(out).astype(np.float32),
                            n_steps=n_steps, seed=int(s.seed), inbetween_by=request.inbetween_by)

    def _one_pass(self, request: SampleRequest) -> Generator:
        if request.tempo_lock is not None:
            from core.diffusion.tempo_lock import locked_stream
            return locked_stream(self.stream, request)
        if request.n_frames > self.window * ONE_PASS_WINDOWS:
            overlap = max(8, self.window // 4)
            return generate_long(self.model, self.schedule, self.normalizer, request,
                                 window=self.window, overlap=overlap, device=self.device, precision=self.precision)
        return sample_stream(self.model, self.schedule, self.normalizer, request, device=self.device,
                             precision=self.precision)

    def sample(self, request: SampleRequest, progress=None) -> SampleResult:
        gen = self.stream(request)
        while True:
            try:
                step = next(gen)
            except StopIteration as stop:
                return stop.value
            if progress is not None:
                progress(step)
