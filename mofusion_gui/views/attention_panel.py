"""Cross-attention between motion and music as a heatmap: motion time across, audio time up.

The engine records, per denoising step, one array ``(H, Nq_level, La)`` per U-Net level (heads,
motion queries at that level's temporal resolution, audio keys). Levels run at strides 1, 2, 4 and
8 of the motion frame rate; every level is brought back to motion-frame resolution (each query row
covers ``stride`` motion frames) so that a mean over levels is defined and all maps share one axis.

A long dance is generated window by window: each window's maps are placed at its own motion time and
song time, so the heatmap covers the whole dance (later windows drawn over the frames they share with
earlier ones). Both axes are seconds from the start of the song, so a music-local model shows a band along
the diagonal. The time axis can be linked to the timeline (zoom and scroll one, the other follows), the
playhead is the song's, a click seeks, and the score line reads the window under the playhead.

Reading it: if the model learned the beats (the paper's Fig. 4), bright horizontal bands line up
with the beat lines drawn over the audio axis, most sharply at the bottleneck ("mid").
"""
from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pyqtgraph as pg
import pyqtgraph.exporters  # noqa: F401 (registers ImageExporter)
from PySide6.QtCore import QRectF, Qt, Signal
from PySide6.QtWidgets import QCheckBox, QComboBox, QHBoxLayout, QLabel, QSizePolicy, QSlider, QVBoxLayout, QWidget

from core.io.atomic import commit_temp, temp_path_beside

from . import colors
from .attention_maps import AttentionError, checked_maps, resample_to_motion  # noqa: F401 (re-exported)
from .playhead import ATTENTION_PLAYHEAD_MS, PlayheadFollower

MEAN = "mean"
NO_ATTENTION = "no attention recorded yet: generate with attention capture on"
# Bytes of heatmap slices kept for choices already shown (each is a window's map for one level, head and step):
# scrubbing through steps, levels and heads of a whole dance must not keep every slice it made.
SLICE_CACHE_BYTES = 32 * 2**20


class AttentionPanel(QWidget):
    """Heatmap of cross-attention for a chosen U-Net level, head and denoising step.

    ``selection_changed(level: str, head: "mean" | int, step: int)`` fires when the user (or
    :meth:`set_selection`) changes the choice; ``step`` indexes the recorded steps.
    """

    selection_changed = Signal(str, object, int)
    seek_requested = Signal(float)          # a click on the map: motion time in seconds

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self._windows: list[dict] = []      # {"start_frame", "music_start", "n_frames", "steps": [{level: map}]}
        # (id of a window's maps, level, head, step) -> (the maps, image, low, high): a whole dance's windows are
        # sliced once per choice, and an edit that adds one window slices only that one. An entry holds its maps,
        # so their id cannot be reused by new maps while the entry lives.
        self._cache: dict[tuple, tuple[object, np.ndarray, float, float]] = {}
        self._images: list[pg.ImageItem] = []
        self._playhead_s = 0.0
        self._score_window = -1
        self._strides: dict[str, int] = {}
        self._levels: list[str] = []
        self._heads = 0
        self._n_frames = 0
        self._n_audio = 0
        self._motion_fps = 30.0
        self._audio_fps = 31.25
        self._beats = np.empty(0)
        self._step_labels: list[str] | None = None
        self._score_fn: Callable[..., str] | None = None
        self._score_takes_start = False
        self._image = np.zeros((0, 0), dtype=np.float32)
        self._score_text = ""
        self._quiet = False
        self._rect = QRectF(0.0, 0.0, 1.0, 1.0)

        # controls
        self._level_box = QComboBox()
        self._level_box.setToolTip("U-Net level: down0..down2 and up2..up0 run at 1/1, 1/2, 1/4 of the motion "
                                   "frame rate, mid (the bottleneck) at 1/8; mean averages all levels")
        self._head_box = QComboBox()
        self._head_box.setToolTip("attention head, or the mean over heads")
        self._step_slider = QSlider(Qt.Orientation.Horizontal)
        self._step_slider.setMinimum(0)
        self._step_slider.setMaximum(0)
        self._step_slider.setToolTip("recorded denoising step (first = noisiest)")
        self._last_box = QCheckBox("last")
        self._last_box.setChecked(True)
        self._last_box.setToolTip("always show the latest recorded step")
        self._step_label = QLabel("")
        self._step_label.setMinimumWidth(90)
        # two rows, so the panel stays readable in a narrow dock
        controls = QVBoxLayout()
        controls.setContentsMargins(4, 2, 4, 2)
        controls.setSpacing(2)
        row = QHBoxLayout()
        for text, w in (("level", self._level_box), ("head", self._head_box)):
            row.addWidget(QLabel(text))
            row.addWidget(w, 1)
        controls.addLayout(row)
        row = QHBoxLayout()
        row.addWidget(QLabel("step"))
        row.addWidget(self._step_slider, 1)
        row.addWidget(self._last_box)
        row.addWidget(self._step_label)
        controls.addLayout(row)

        # plot
        self._plot = pg.PlotWidget(background=colors.PLOT_BACKGROUND)
        pi = self._plot.getPlotItem()
        pi.setLabel("bottom", "motion time", units="s")
        pi.setLabel("left", "audio time", units="s")
        for name in ("bottom", "left"):
            pi.getAxis(name).setPen(colors.AXIS)
            pi.getAxis(name).setTextPen(colors.AXIS)
        pi.hideButtons()
        pi.setMenuEnabled(False)
        pi.getViewBox().setAspectLocked(False)
        self._cmap = pg.colormap.get(colors.ATTENTION_CMAP)
        self._img = pg.ImageItem(axisOrder="col-major")
        self._img.setColorMap(self._cmap)
        pi.addItem(self._img)
        self._images.append(self._img)
        self._bar = pg.ColorBarItem(colorMap=self._cmap, interactive=False, label="attention", width=14)
        self._bar.setImageItem(self._img, insert_in=pi)
        self._beat_lines = pg.PlotDataItem(pen=pg.mkPen(colors.qcolor(colors.ATTENTION_BEAT, 150), width=1,
                                                        style=Qt.PenStyle.DashLine),
                                           connect="pairs", skipFiniteCheck=True)
        self._beat_lines.setZValue(5)
        pi.addItem(self._beat_lines)
        self._playhead = pg.InfiniteLine(pos=0.0, angle=90, movable=False, pen=pg.mkPen(colors.PLAYHEAD, width=2))
        self._playhead.setZValue(10)
        pi.addItem(self._playhead)
        self._plot.scene().sigMouseClicked.connect(self._on_click)
        pi.getViewBox().sigXRangeChanged.connect(self._follow_audio_axis)

        self._score_label = QLabel(NO_ATTENTION)
        self._score_label.setTextInteractionFlags(Qt.TextInteractionFlag.TextSelectableByMouse)
        self._score_label.setSizePolicy(QSizePolicy.Policy.Ignored, QSizePolicy.Policy.Preferred)
        self._score_label.setWordWrap(True)   # a narrow dock (1280x720) must not cut the sentence off

        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(2)
        layout.addLayout(controls)
        layout.addWidget(self._plot, 1)
        layout.addWidget(self._score_label)

        self._level_box.currentIndexChanged.connect(self._on_control)
        self._head_box.currentIndexChanged.connect(self._on_control)
        self._step_slider.valueChanged.connect(self._on_control)
        self._last_box.toggled.connect(self._on_last_toggled)
        self._set_controls_enabled(False)

    # --- public items ----------------------------------------------------------------------------
    @property
    def image_item(self) -> pg.ImageItem:
        return self._img

    @property
    def plot_item(self) -> pg.PlotItem:
        return self._plot.getPlotItem()

    @property
    def playhead(self) -> pg.InfiniteLine:
        return self._playhead

    @property
    def level_box(self) -> QComboBox:
        return self._level_box

    @property
    def head_box(self) -> QComboBox:
        return self._head_box

    @property
    def step_slider(self) -> QSlider:
        return self._step_slider

    @property
    def last_step_box(self) -> QCheckBox:
        return self._last_box

    @property
    def n_steps(self) -> int:
        return max((len(w["steps"]) for w in self._windows), default=0)

    @property
    def n_windows(self) -> int:
        return len(self._windows)

    def link_time_axis(self, plot_widget) -> None:
        """Zoom and scroll the motion-time axis together with ``plot_widget``'s (the timeline)."""
        self._plot.setXLink(plot_widget)

    @property
    def n_heads(self) -> int:
        return self._heads

    @property
    def levels(self) -> list[str]:
        """Selectable levels, ``"mean"`` first."""
        return [MEAN] + self._levels if self._levels else []

    def current_image(self) -> np.ndarray:
        """The displayed map ``(N_motion_frames, La)`` (a copy)."""
        return self._image.copy()

    def score_text(self) -> str:
        return self._score_label.text()

    # --- data --------------------------------------------------------------------------------------
    def set_attention(self, maps, strides: Mapping[str, int], motion_fps: float, audio_fps: float,
                      beats_s: Sequence[float] | None = None, *, n_motion_frames: int | None = None,
                      step_labels: Sequence[str | int] | None = None) -> None:
        """Show recorded attention.

        ``maps``: one dict per recorded denoising step, level name -> ``(H, Nq_level, La)`` (one window at
        the start of the song), or a list of windows ``{"start_frame", "music_start", "n_frames", "maps",
        "labels"}`` of a whole dance. ``strides``: level -> temporal stride relative to the motion frames.
        ``beats_s``: music beats in seconds of the song. ``n_motion_frames`` defaults to ``Nq * stride`` of
        the finest level (the whole dance's length with windows). ``step_labels`` name the steps.
        The current choice of level and head is kept where it still exists; with "last" ticked the
        newest step is shown, so progressive updates can call this after every step.
        """
        if maps is not None and len(maps) and isinstance(maps[0], Mapping) and "maps" in maps[0]:
            windows = [dict(w) for w in maps]
        else:
            windows = [{"start_frame": 0, "music_start": 0.0, "n_frames": n_motion_frames, "maps": maps,
                        "labels": step_labels}]
        if not (motion_fps > 0 and audio_fps > 0):
            raise AttentionError(f"frame rates must be positive, got motion {motion_fps} and audio {audio_fps}")
        if not windows:
            raise AttentionError("no attention maps: the list of windows is empty")
        checked, levels, heads, total = [], None, None, 0
        for i, w in enumerate(windows):
            steps, lv, hd, n_audio = checked_maps(w["maps"], strides)
            if levels is not None and (lv != levels or hd != heads):
                raise AttentionError(f"window {i} has levels {lv} and {hd} heads, window 0 {levels} and {heads}")
            levels, heads = lv, hd
            finest = min(lv, key=lambda n: int(strides[n]))
            n = int(w["n_frames"]) if w.get("n_frames") is not None else steps[0][finest].shape[1] * int(strides[finest])
            if n < 1:
                raise AttentionError(f"the motion must have at least one frame, got {n}")
            labels = w.get("labels")
            if labels is not None and len(labels) != len(steps):
                raise AttentionError(f"{len(labels)} step labels for {len(steps)} recorded steps")
            checked.append({"start_frame": int(w.get("start_frame", 0)), "music_start": float(w.get("music_start", 0.0)),
                            "n_frames": n, "n_audio": n_audio, "steps": steps, "source": w["maps"],
                            "labels": None if labels is None else [str(x) for x in labels]})
            total = max(total, checked[-1]["start_frame"] + n)
        if n_motion_frames is not None and len(checked) > 1:
            total = max(total, int(n_motion_frames))
        level, head, _ = self.selection()

        self._windows = checked
        alive = {id(w["source"]) for w in checked}
        self._cache = {k: v for k, v in self._cache.items() if k[0] in alive and self._strides == dict(strides)}
        self._strides = {k: int(v) for k, v in strides.items()}
        self._levels = levels
        self._heads = heads
        self._n_frames = total
        self._motion_fps = float(motion_fps)
        self._audio_fps = float(audio_fps)
        self._beats = np.sort(np.asarray(beats_s if beats_s is not None else [], dtype=np.float64).ravel())
        self._step_labels = checked[0]["labels"]
        self._score_window = -1

        self._quiet = True
        try:
            self._level_box.clear()
            self._level_box.addItems(self.levels)
            self._level_box.setCurrentIndex(max(0, self._level_box.findText(level or MEAN)))
            self._head_box.clear()
            self._head_box.addItems([MEAN] + [str(h) for h in range(heads)])
            self._head_box.setCurrentIndex(max(0, self._head_box.findText(str(head) if head is not None else MEAN)))
            self._step_slider.setMaximum(self.n_steps - 1)
            if self._last_box.isChecked():
                self._step_slider.setValue(self.n_steps - 1)
        finally:
            self._quiet = False
        self._set_controls_enabled(True)
        while len(self._images) < len(checked):
            img = pg.ImageItem(axisOrder="col-major")
            img.setColorMap(self._cmap)
            img.setZValue(len(self._images))
            self.plot_item.addItem(img)
            self._images.append(img)
        for k, img in enumerate(self._images):
            img.setVisible(k < len(checked))
        self._img = self._images[0]
        self._bar.setImageItem(self._images[:len(checked)])
        w_s = total / self._motion_fps
        top = max(wi["music_start"] + wi["n_audio"] / self._audio_fps for wi in checked)
        self._rect = QRectF(0.0, 0.0, w_s, top)
        x, y = np.tile(np.array([0.0, w_s]), len(self._beats)), np.repeat(self._beats, 2)
        self._beat_lines.setData(x, y)
        vb = self.plot_item.getViewBox()
        vb.setLimits(yMin=0.0, yMax=max(top, 1e-3))
        if len(checked) == 1 and self._plot.getViewBox().linkedView(0) is None:
            vb.setRange(xRange=(0.0, w_s), yRange=(0.0, top), padding=0)
        self._follow_audio_axis()
        self._refresh()

    def watch(self, model) -> None:
        """Show the attention maps ``model`` (a ``core.editing.EditorModel``) holds, whenever they or the song's
        beats change, and its playhead; a dance without maps says so. Maps it cannot show are reported on the
        model."""
        model.attention_changed.connect(lambda: self._show_attention_of(model))
        # the song's beats changed (a tempo correction): the beat lines and the score follow
        model.tempo_changed.connect(lambda: self._show_attention_of(model) if model.attention is not None else None)
        # the playhead, in a repaint of its own while the clock runs
        self._playhead_follower = PlayheadFollower(model, lambda: self.set_playhead(model.current_time),
                                                   ATTENTION_PLAYHEAD_MS, own_turn=True, parent=self)

    def _show_attention_of(self, model) -> None:
        from core.features.audio import AUDIO_FPS
        att = model.attention
        if att is None:
            self.clear(NO_ATTENTION)
            return
        beats = model.beats
        try:
            self.set_attention(att["windows"], att["strides"], model.fps, AUDIO_FPS, beats,
                               n_motion_frames=att["n_frames"])
        except AttentionError as e:
            model.notify(f"The attention maps cannot be shown: {e}", "warning")

    def clear(self, reason: str = NO_ATTENTION) -> None:
        self._windows = []
        self._cache = {}                  # its entries hold the maps: let them go with the windows
        self._levels = []
        self._image = np.zeros((0, 0), dtype=np.float32)
        for img in self._images:
            img.clear()
            img.setVisible(False)
        self._img.clear()
        self._beat_lines.setData([], [])
        self._quiet = True
        try:
            self._level_box.clear()
            self._head_box.clear()
            self._step_slider.setMaximum(0)
        finally:
            self._quiet = False
        self._set_controls_enabled(False)
        self._score_label.setText(reason)

    def set_score_function(self, fn: Callable[..., str] | None) -> None:
        """``fn(attn_2d (N, La)[, music_start_s]) -> str`` for the one-line score (the engine's attention-on-
        beats score) of the window under the playhead; a second parameter receives the window's song time."""
        import inspect
        self._score_fn = fn
        self._score_takes_start = False
        if fn is not None:
            try:
                self._score_takes_start = len(inspect.signature(fn).parameters) >= 2
            except (TypeError, ValueError):
                pass
        if self._windows:
            self._refresh()

    def set_playhead(self, t: float) -> None:
        """Motion time in seconds from the start of the dance; the score line follows its window."""
        self._playhead_s = float(t)
        self._playhead.setValue(self._playhead_s)
        if self._windows and self._current_window() != self._score_window:
            self._refresh()

    def _current_window(self) -> int:
        """The window under the playhead (the latest one drawn there), else the first."""
        f = self._playhead_s * self._motion_fps
        best = 0
        for k, w in enumerate(self._windows):
            if w["start_frame"] <= f < w["start_frame"] + w["n_frames"]:
                best = k
        return best

    def _follow_audio_axis(self, *_args) -> None:
        """Keep the song time that the visible motion time attends to in view (the map's diagonal band)."""
        if not self._windows:
            return
        vb = self.plot_item.getViewBox()
        (x0, x1), _ = vb.viewRange()
        spans = [(w["start_frame"] / self._motion_fps, (w["start_frame"] + w["n_frames"]) / self._motion_fps,
                  w["music_start"], w["music_start"] + w["n_audio"] / self._audio_fps) for w in self._windows]
        seen = [(a0, a1) for m0, m1, a0, a1 in spans if m1 > x0 and m0 < x1] or [(s[2], s[3]) for s in spans]
        lo, hi = min(a for a, _ in seen), max(b for _, b in seen)
        vb.setYRange(lo, hi, padding=0)

    def _on_click(self, ev) -> None:
        if ev.button() != Qt.MouseButton.LeftButton or not self._windows:
            return
        vb = self.plot_item.getViewBox()
        if vb.sceneBoundingRect().contains(ev.scenePos()):
            self.seek_requested.emit(max(0.0, float(vb.mapSceneToView(ev.scenePos()).x())))

    def selection(self) -> tuple[str | None, str | int | None, int | None]:
        """``(level, head, step)`` shown now; ``(None, None, None)`` without data."""
        if not self._windows:
            return None, None, None
        head_text = self._head_box.currentText()
        head = MEAN if head_text == MEAN else int(head_text)
        return self._level_box.currentText(), head, self._current_step()

    def set_selection(self, level: str | None = None, head: str | int | None = None,
                      step: int | str | None = None) -> None:
        """Choose what to show; ``step="last"`` follows the newest step. ``None`` keeps a choice."""
        if not self._windows:
            raise AttentionError("no attention maps have been set")
        self._quiet = True
        try:
            if level is not None:
                i = self._level_box.findText(level)
                if i < 0:
                    raise AttentionError(f"unknown level {level!r}; choose one of {', '.join(self.levels)}")
                self._level_box.setCurrentIndex(i)
            if head is not None:
                i = self._head_box.findText(str(head))
                if i < 0:
                    raise AttentionError(f"head {head!r} does not exist; there are {self._heads} heads")
                self._head_box.setCurrentIndex(i)
            if step is not None:
                if step == "last":
                    self._last_box.setChecked(True)
                    self._step_slider.setValue(self.n_steps - 1)
                else:
                    s = int(step)
                    if not 0 <= s < self.n_steps:
                        raise AttentionError(f"step {s} was not recorded; steps run 0..{self.n_steps - 1}")
                    self._last_box.setChecked(False)
                    self._step_slider.setValue(s)
        finally:
            self._quiet = False
        self._on_control()

    def slice(self, level: str, head: str | int, step: int, window: int | None = None) -> np.ndarray:
        """The ``(N_motion_frames, La)`` map of one window (the one under the playhead when None) for one
        choice, at motion-frame resolution; a window with fewer recorded steps shows its last."""
        w = self._windows[self._current_window() if window is None else window]
        maps = w["steps"][min(step, len(w["steps"]) - 1)]
        names = self._levels if level == MEAN else [level]
        acc = None
        for name in names:
            a = resample_to_motion(maps[name], self._strides[name], w["n_frames"]).astype(np.float32, copy=False)
            a = a.mean(axis=0) if head == MEAN else a[int(head)]
            acc = a.astype(np.float64) if acc is None else acc + a
        return (acc / len(names)).astype(np.float32)

    def export_png(self, path: str | Path, width: int = 1200) -> Path:
        """Write the heatmap with its axes, beats and colour bar to ``path`` (PNG)."""
        if not self._windows:
            raise AttentionError("there is no attention map to export yet")
        path = Path(path)
        if not path.parent.is_dir():
            raise FileNotFoundError(f"cannot save {path}: the folder {path.parent} does not exist")
        exporter = pg.exporters.ImageExporter(self.plot_item)
        exporter.parameters()["width"] = int(width)
        temp = temp_path_beside(path)          # written beside, then renamed: an old file survives a failure
        try:
            if exporter.export(str(temp)) is False or temp.stat().st_size == 0:
                raise OSError(f"could not write the attention image to {path}")
            commit_temp(temp, path)
        except BaseException:
            temp.unlink(missing_ok=True)
            raise
        return path

    # --- internals -------------------------------------------------------------------------------
    def _current_step(self) -> int:
        if self._last_box.isChecked():
            return self.n_steps - 1
        return int(self._step_slider.value())

    def _set_controls_enabled(self, on: bool) -> None:
        for w in (self._level_box, self._head_box, self._last_box):
            w.setEnabled(on)
        self._step_slider.setEnabled(on and not self._last_box.isChecked())

    def _on_last_toggled(self, checked: bool) -> None:
        self._step_slider.setEnabled(bool(self._windows) and not checked)
        if checked and self._windows:
            self._quiet = True
            try:
                self._step_slider.setValue(self.n_steps - 1)
            finally:
                self._quiet = False
        self._on_control()

    def _on_control(self, *_args) -> None:
        if self._quiet or not self._windows:
            return
        self._refresh()
        level, head, step = self.selection()
        self.selection_changed.emit(level, head, step)

    @property
    def cache_bytes(self) -> int:
        """Bytes of the slices kept for choices already shown (at most :data:`SLICE_CACHE_BYTES` beyond the
        ones on screen)."""
        return sum(v[1].nbytes for v in self._cache.values())

    def _refresh(self) -> None:
        level, head, step = self.selection()
        images, lows, highs, shown = [], [], [], set()
        for k, w in enumerate(self._windows):
            key = (id(w["source"]), level, head, min(step, len(w["steps"]) - 1))
            if key not in self._cache:
                img = self.slice(level, head, step, k)
                self._cache[key] = (w["source"], img, float(img.min()), float(np.percentile(img, 99.5)))
            shown.add(key)
            _, img, low, high = self._cache[key]
            images.append(img)
            lows.append(low)
            highs.append(high)
        total = self.cache_bytes
        for key in [k for k in self._cache if k not in shown]:     # the oldest choices go first
            if total <= SLICE_CACHE_BYTES:
                break
            total -= self._cache.pop(key)[1].nbytes
        lo, hi = min(lows), max(highs)
        if hi <= lo:
            hi = lo + 1e-6
        for w, img, item in zip(self._windows, images, self._images, strict=False):
            rect = QRectF(w["start_frame"] / self._motion_fps, w["music_start"], w["n_frames"] / self._motion_fps,
                          w["n_audio"] / self._audio_fps)
            item.setImage(img, autoLevels=False, levels=(lo, hi), rect=rect)
        self._bar.setLevels((lo, hi))
        k = self._current_window()
        self._score_window = k
        self._image = images[k]
        labels = self._windows[k]["labels"]
        label = labels[min(step, len(labels) - 1)] if labels else None
        self._step_label.setText(f"{step + 1}/{self.n_steps}" + (f" (t={label})" if label else ""))
        where = f" · window {k + 1}/{len(self._windows)}" if len(self._windows) > 1 else ""
        text = f"{level} · head {head} · step {step + 1}/{self.n_steps}{where}"
        if self._score_fn is not None:
            try:
                args = (self._image, self._windows[k]["music_start"]) if self._score_takes_start else (self._image,)
                text += f"   {self._score_fn(*args)}"
            except Exception as e:  # the score is advisory: show why it failed, keep the map
                text += f"   score unavailable: {e}"
        self._score_label.setText(text)
        self._score_label.setToolTip(text)


__all__ = ["AttentionPanel", "AttentionError", "resample_to_motion"]
