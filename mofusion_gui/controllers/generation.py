"""Generation: user requests become worker jobs; results become undoable motion changes.

Every job is built from the model's settings (the one copy). A pin edit with *Resample live* on redraws only
the windows the edit touches (``core.diffusion.local_edit``), unless *Regenerate everything* is on; edits in
one burst (the debounce) are redrawn together.
"""
from __future__ import annotations

import random
from collections.abc import Callable

import numpy as np
from PySide6.QtCore import QObject, QTimer, Signal

from core.editing.commands import MotionCommand
from core.editing.events import Event
from core.editing.history import HistoryEntry
from core.editing.model import EditorModel, MotionState, Progress
from core.editing.settings import MAX_SEED
from core.editing.song import NO_BEAT, NO_BEAT_UNLOCKED
from core.editing.undo import UndoStack

from ..jobs import LocalEdit, SampleJob
from ..worker import InferenceService
from .song_loading import SongLoading

MAX_EDIT_WINDOWS = 16        # edit windows the whole-dance heatmap keeps over the generation's own
RESAMPLE_DEBOUNCE_MS = 60    # edits this close together are one burst: the first resamples at once, the rest once


class GenerationController(QObject):
    applied = Signal(object)             # the GenerationResult that became the motion

    def __init__(self, model: EditorModel, service: InferenceService, undo: UndoStack,
                 capture_attention: Callable[[], bool], parent: QObject | None = None):
        super().__init__(parent)
        self.model = model
        self.service = service
        self.undo = undo
        self.capture_attention = capture_attention    # whether the heatmap is on screen (maps cost memory)
        self.model_loaded = Event("model_loaded")     # a checkpoint became the model (a waiting project applies)
        self.card_requested = Event("card_requested")  # show the model card of the checkpoint just opened
        self.preview_count = 0
        self.results_applied = 0
        self._audio_jobs: set[int] = set()       # songs being decoded: a generation waits for them
        self._latest_audio_job: int | None = None
        self._generate_when_loaded = False
        self._show_card_on_load = False
        self._loading_model = True          # the window opens a model as soon as it has drawn its first frame
        self._pending_changed: np.ndarray | None = None   # frames pin edits changed since the last resample
        self.resample_timer = QTimer(self)
        self.resample_timer.setSingleShot(True)
        self.resample_timer.setInterval(RESAMPLE_DEBOUNCE_MS)
        self.resample_timer.timeout.connect(self._end_of_burst)
        self._burst = False
        self._inflight_changed: np.ndarray | None = None
        s = self.service
        self.songs = SongLoading(model, service, self)     # the song's loading state, its early waveform
        model.song_status_changed.connect(self._say_what_generate_waits_for)    # each stage it reaches
        s.checkpoint_loaded.connect(self._on_checkpoint_loaded)
        s.audio_loaded.connect(self._on_audio_loaded)
        s.started.connect(self._on_started)
        s.preview.connect(self._on_preview)
        s.progress.connect(self._on_progress)
        s.finished.connect(self._on_result)
        s.failed.connect(self._on_failed)
        s.busy_changed.connect(self._on_busy)
        s.cancelled.connect(lambda _id: None if self.service.busy else self.model.set_progress(None))

    @property
    def checkpoint_info(self):
        return self.model.checkpoint

    # --- loading --------------------------------------------------------------------------------
    def open_checkpoint(self, path=None, show_card: bool = True) -> int:
        self._show_card_on_load = show_card
        self.model.show_status(f"Loading model {path or 'demo model'}…", 0)
        job = self.service.load_checkpoint(path)
        self._loading_model = True
        self.show_skeleton_early(path)
        return job

    def show_skeleton_early(self, path) -> None:
        """The rest pose from the checkpoint's config.json at once, while the worker still loads torch and the
        weights (seconds): the window shows the dancer from its first frame (``EditorModel.announce_skeleton``)."""
        from pathlib import Path

        from core.paths import demo_checkpoint
        from core.regular_files import read_json
        from core.skeleton import Skeleton
        if self.model.skeleton is not None:
            return
        p = Path(path) if path is not None else demo_checkpoint()
        config = p / "config.json" if p.is_dir() else p.with_name("config.json")
        try:        # bounded, and a FIFO in its place is refused rather than waited on by the GUI thread
            skeleton = Skeleton.from_dict(read_json(config, "config.json", ValueError)["skeleton"])
        except (OSError, ValueError, KeyError, TypeError, AttributeError):
            return                      # the worker reads it properly and reports what is wrong
        self.model.announce_skeleton(skeleton)

    def load_audio(self, path) -> int:
        """Decode a song on the worker; the last song asked for wins (an earlier one still loading is dropped)."""
        job = self.service.load_audio(str(path))
        self._audio_jobs.add(job)
        self._latest_audio_job = job
        self.songs.started(job, path)
        return job

    def drop_audio_loads(self) -> None:
        """Songs still decoding are not applied when they arrive (a project opened brings its own)."""
        self._latest_audio_job = None
        self.songs.dropped()

    # --- jobs -----------------------------------------------------------------------------------
    def job(self, n_frames: int, purpose: str, label: str, constraint=None, seed: int | None = None,
            warm: bool = False, edit: LocalEdit | None = None) -> SampleJob:
        """A job from the model's settings; ``warm`` starts from the motion shown (same length only), an
        ``edit`` redraws windows of it. Either way the job carries that motion as its ``base``."""
        s = self.model.settings
        settings = s.sampling if seed is None else s.sampling.replaced(seed=int(seed))
        audio, info = self.model.audio, self.checkpoint_info
        has_music = audio is not None and info is not None and info.has_music
        shown = self.model.motion
        warm = bool(warm) and shown is not None and self.model.n_frames == n_frames
        base = np.array(shown, dtype=np.float32, copy=True) if (warm or edit is not None) else None
        return SampleJob(n_frames=int(n_frames), settings=settings, music=self.model.music if has_music else None,
                         text=s.prompt if (info is not None and info.has_text) else "",
                         constraint=constraint, purpose=purpose, label=label,
                         capture_attention=bool(self.capture_attention()) and has_music,
                         rig_offsets=self.model.rig_offsets, edit=edit, base=base, warm_start=warm)

    def submit(self, job: SampleJob) -> int | None:
        if self.checkpoint_info is None:
            self.model.notify("The model is still loading (or failed to load): open a checkpoint first", "warning")
            return None
        self.preview_count = 0
        return self.service.submit(job)

    def generate(self) -> int | None:
        """Draw a new motion of the requested length; pins are honoured when they fit it.

        While a song is still being decoded the generation waits for it (it is conditioned on it)."""
        if self._audio_jobs or (self._loading_model and self.checkpoint_info is None):
            self._generate_when_loaded = True
            self._say_what_generate_waits_for()
            return None
        s = self.model.settings
        n = max(1, int(round(s.length_s * self.model.fps)))
        constraint = None
        if self.model.pins and self.model.motion is not None and self.model.n_frames == n:
            constraint = self.model.constraint()
        self._pending_changed = None
        return self.submit(self.job(n, "generate", f"Generate (seed {s.sampling.seed})", constraint))

    def _say_what_generate_waits_for(self) -> None:
        if self._generate_when_loaded:
            what = (self.model.song_status.waiting_for() or "the song") if self._audio_jobs else "the model to load"
            self.model.show_status(f"Generate is waiting for {what}: it starts as soon as that is ready…", 0)

    def cancel(self) -> None:
        if self.service.busy:
            self.service.cancel()
            self.model.set_preview(None)
            self.model.show_status("Generation cancelled", 4000)

    def pins_edited(self, changed: np.ndarray | None) -> None:
        """A pin edit happened: remember its frames and (debounced) resample when live resampling is on."""
        if changed is not None and self.model.motion is not None:
            prev = self._pending_changed
            self._pending_changed = changed.copy() if prev is None or prev.shape != changed.shape else prev | changed
        if not self.model.settings.live_resample:
            return
        if self.resample_timer.isActive():
            # more edits within the debounce: the running resample is out of date; one more at the burst's end
            self._burst = True
            self.service.cancel()
            redo, self._inflight_changed = self._inflight_changed, None
            if redo is not None and self._pending_changed is not None and redo.shape == self._pending_changed.shape:
                self._pending_changed |= redo      # what the cancelled resample was redrawing
            self.resample_timer.start()
            return
        # the first edit of a burst resamples at once (no added latency); the timer gathers what follows
        self._burst = False
        self.resample_timer.start()
        self.resample()

    def _end_of_burst(self) -> None:
        if self._burst:
            self._burst = False
            self.resample()

    def resample(self) -> int | None:
        """Redraw around the pins; the pinned frames stay exactly where they are.

        After pin edits only the windows they touched are redrawn; *Resample now* (nothing pending) or
        *Regenerate everything* redraws every unpinned frame."""
        md = self.model
        if md.motion is None:
            return None
        changed, self._pending_changed = self._pending_changed, None
        constraint = md.constraint()
        local = (changed is not None and changed.shape == (md.n_frames,) and changed.any()
                 and not md.settings.regenerate_all)
        if constraint is None and not local:
            self.model.show_status("Nothing is pinned: Generate draws a whole new motion", 4000)
            return None
        self._inflight_changed = changed if local else None
        if local:
            return self.redraw_frames(changed, constraint, "Resample around the edit")
        return self.submit(self.job(md.n_frames, "resample", "Resample around pins", constraint,
                                    warm=md.settings.warm_start))

    def redraw_frames(self, changed: np.ndarray, constraint, label: str, purpose: str = "resample",
                      seed: int | None = None) -> int | None:
        """Redraw the windows around ``changed`` frames, the rest of the motion untouched bit for bit."""
        from core.diffusion.local_edit import CONTEXT_S, SEAM_FRAMES, plan_windows
        md = self.model
        info = self.checkpoint_info
        window = int(info.window) if info is not None else 240
        windows = plan_windows(changed, context=int(round(CONTEXT_S * md.fps)), seam=SEAM_FRAMES,
                               max_frames=max(4 * SEAM_FRAMES + 2, int(1.5 * window)))
        return self.submit(self.job(md.n_frames, purpose, label, constraint, seed=seed, edit=LocalEdit(windows),
                                    warm=md.settings.warm_start))

    def reroll(self, region: tuple[float, float] | None = None) -> int | None:
        """Redraw only ``region`` (seconds; else the re-roll window, else the loop, else 2 s around the
        playhead) with a new seed; everything else stays as it is."""
        md = self.model
        if md.motion is None:
            md.notify("Generate a motion first, then re-roll a window of it")
            return None
        region = region or md.window or md.loop
        if region is None:
            t = md.current_time
            region = (max(0.0, t - 1.0), t + 1.0)
        md.set_window(*region)
        frames = md.frames_of(region)
        if frames is None:
            md.notify("The re-roll window lies outside the motion", "warning")
            return None
        a, b = frames
        changed = np.zeros(md.n_frames, dtype=bool)
        changed[a:b] = True
        seed = random.randint(0, MAX_SEED)
        from core.diffusion.local_edit import SEAM_FRAMES, plan_windows
        edit = LocalEdit(plan_windows(changed, context=0, seam=SEAM_FRAMES,
                                      max_frames=max(4 * SEAM_FRAMES + 2, b - a + 2 * SEAM_FRAMES)))
        return self.submit(self.job(md.n_frames, "reroll", f"Re-roll {a / md.fps:.2f}-{b / md.fps:.2f} s "
                                    f"(seed {seed})", md.constraint(), seed=seed, edit=edit,
                                    warm=md.settings.warm_start))

    # --- worker -> model ------------------------------------------------------------------------
    def _on_started(self, job_id: int, total: int) -> None:
        self.model.set_progress(Progress(0, total))

    def _on_preview(self, job_id: int, preview, index: int, total: int) -> None:
        self.preview_count += 1
        self.model.set_preview(preview)

    def _on_progress(self, job_id: int, index: int, total: int, ms: float) -> None:
        self.model.set_progress(Progress(index + 1, total, ms))

    def _on_busy(self, busy: bool) -> None:
        self.model.set_generating(busy)
        if not busy:
            self.model.set_progress(None)

    def _on_result(self, result) -> None:
        md = self.model
        pos = result.positions
        pos.setflags(write=False)   # the model keeps this array itself (no copy), shared with the undo states
        cands = tuple(pos) if len(pos) > 1 else ()
        after = MotionState(pos[0], cands, 0)
        md.set_sampling_ms(result.ms_per_step)
        md.set_generation_fit(result.fit)
        if result.rig_offsets is not None:
            md.set_rig_offsets(result.rig_offsets)
        # the push changes the motion, whose handler recomputes the metrics (once) on the GUI thread
        self.undo.push(MotionCommand(md, md.motion_state(), after, result.job.label,
                                     resample=result.job.purpose == "resample"))
        md.add_history(HistoryEntry(motion=md.motion, settings=result.job.settings.to_dict(), note=result.job.label,
                                    seed=result.seed, ms_per_step=result.ms_per_step))
        if result.attention is not None:
            md.set_attention(_merged_attention(md.attention, result.attention, result.job.edit is not None))
        md.show_status(_status(result), 6000)
        self.results_applied += 1
        self.applied.emit(result)

    def _on_failed(self, job_id: int, kind: str, message: str) -> None:
        if kind == "checkpoint":
            self._loading_model = False
            self._generate_when_loaded = False
        if kind == "audio":
            self._audio_jobs.discard(job_id)
            self._maybe_generate_now()
        what = {"checkpoint": "The model could not be loaded", "audio": "The song could not be opened",
                "sample": "Generation failed"}.get(kind, "A background job failed")
        self.model.set_preview(None)
        self.model.notify(f"{what}: {message}", "error")

    def _on_checkpoint_loaded(self, info) -> None:
        self._loading_model = False
        self.model.set_checkpoint(info)
        self.model_loaded.emit()
        if self._show_card_on_load:
            self.card_requested.emit()
        self._maybe_generate_now()

    def _on_audio_loaded(self, job_id: int, audio) -> None:
        self._audio_jobs.discard(job_id)
        if job_id != self._latest_audio_job:
            self._maybe_generate_now()      # superseded (e.g. the demo song, then a restored project's own)
            return
        self.model.set_audio(audio)
        if self.model.motion is None:
            self.model.update_settings(length_s=round(min(audio.duration, 30.0), 1))
        if self.model.tempo.bpm is None:          # silence, a clip too short to track: named, not refused
            info = self.checkpoint_info
            locked = self.model.settings.sampling.tempo_lock and (info is None or info.config.tempo_lock_available)
            self.model.notify(NO_BEAT if locked else NO_BEAT_UNLOCKED, "warning")
        self._maybe_generate_now()

    def _maybe_generate_now(self) -> None:
        if self._generate_when_loaded and not self._audio_jobs and self.checkpoint_info is not None:
            self._generate_when_loaded = False
            self.generate()


def _merged_attention(old: dict | None, new: dict, edit: bool) -> dict:
    """An edit's attention replaces the windows it redrew in the whole-dance heatmap; others keep theirs."""
    if not edit or old is None or old.get("n_frames") != new.get("n_frames") or old.get("strides") != new.get("strides"):
        return new
    # an edit's windows keep their final step only, and replace earlier edit windows they cover: a long
    # session of edits must not pile up maps (each is megabytes)
    fresh = [{**w, "maps": w["maps"][-1:], "labels": w["labels"][-1:], "edit": True} for w in new["windows"]]
    spans = [(w["start_frame"], w["start_frame"] + w["n_frames"]) for w in fresh]
    keep = [w for w in old["windows"]
            if not any(a <= w["start_frame"] and w["start_frame"] + w["n_frames"] <= b for a, b in spans)]
    edits = [w for w in keep if w.get("edit")]
    if len(edits) > MAX_EDIT_WINDOWS:
        drop = {id(w) for w in edits[:len(edits) - MAX_EDIT_WINDOWS]}
        keep = [w for w in keep if id(w) not in drop]
    return {**new, "windows": keep + fresh}


def _status(result) -> str:
    """The status line after a result: its steps, and how its keys were joined where an in-betweener did it."""
    from core.names import JOINED_BY
    steps = f"{result.n_steps} steps, {result.ms_per_step:.0f} ms/step" if result.n_steps else "no diffusion step"
    if not result.inbetween_by:
        return f"{result.job.label}: {steps}"
    others = len(result.positions) - 1
    texture = f"; {others} more with the dance's texture" if others else ""
    return f"{result.job.label}: keys joined by {JOINED_BY[result.inbetween_by]}{texture} ({steps})"
