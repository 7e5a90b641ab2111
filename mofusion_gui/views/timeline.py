"""The timeline: the song's waveform with the beat grids, keyframes, seed, loop and re-roll window.

The waveform is reduced once, on :meth:`TimelineView.set_audio`, into a min/max pyramid
(:class:`WaveformPyramid`): level ``k`` holds the minimum and maximum of every ``2**k`` samples. Each
redraw picks the coarsest level that still gives at least one bin per pixel of the visible range,
so a draw never has more than about two points per pixel, however long the song or wide the zoom.

Mouse: a left click seeks (``seek_requested``), a left drag scrubs (``scrub``), the wheel zooms in
time, a middle or right drag pans in time, a double click shows the whole song, a right click asks for the
context menu (``context_menu_requested``: re-roll or loop the bar under the pointer). The loop and the
re-roll window change by dragging their edges, or move whole with Shift held while dragging inside.
Setters never emit the change signals; only the user's actions do.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QSize, Qt, Signal
from PySide6.QtWidgets import QLabel, QVBoxLayout, QWidget

from core.editing.display import kinematic_beats

from . import colors
from .playhead import INDICATOR_MS, PlayheadFollower

# Vertical layout of the plot, in view units (the y axis never zooms).
WAVE_LANE = (-1.0, 1.0)
KEYFRAME_Y = 1.3
KINEMATIC_LANE = (-1.6, -1.15)
Y_RANGE = (-1.75, 1.55)
MIN_VISIBLE_S = 0.05


class WaveformPyramid:
    """Min/max reductions of a mono signal by factors of two.

    ``level(k)`` returns ``(mins, maxs)`` with one entry per ``2**k`` samples; level 0 is the signal. Only the
    levels from :data:`STORED_FROM` up are kept (a quarter of a byte per sample in all); finer levels are reduced
    from the samples when drawn, which then cover at most a few thousand bins. The samples themselves are not
    copied (a mono float32 signal is shared with its owner), nor normalised: the loudest sample reaches the lane's
    edge through a scale applied to what is drawn. A 3-minute song at 44.1 kHz now keeps 2 MB of levels, 91 MB before.
    """

    STORED_FROM = 6

    def __init__(self, samples, sr: float, min_bins: int = 256):
        x = np.asarray(samples, dtype=np.float32)
        if x.ndim == 2:  # (n, channels): show the mono mix
            x = x.mean(axis=1, dtype=np.float32)
        if x.ndim != 1 or len(x) == 0:
            raise ValueError(f"audio must be a non-empty (n,) or (n, channels) array, got shape {np.shape(samples)}")
        if not np.isfinite(x).all():
            raise ValueError("audio contains NaN or infinite samples")
        if not sr > 0:
            raise ValueError(f"the sample rate must be positive, got {sr}")
        peak = float(np.abs(x).max())
        self._scale = np.float32(1.0 / peak if peak > 0 else 1.0)   # display only
        self._x = x
        self.sr = float(sr)
        self.n_samples = len(x)
        n_levels, n = 1, len(x)
        while n > min_bins:
            n = (n + 1) // 2
            n_levels += 1
        self._n_levels = n_levels
        self._stored: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        if n_levels > self.STORED_FROM:
            mins, maxs = self._reduce(self.STORED_FROM, 0, -(-len(x) // 2 ** self.STORED_FROM))
            self._stored[self.STORED_FROM] = (mins, maxs)
            for k in range(self.STORED_FROM + 1, n_levels):
                if len(mins) % 2:
                    mins = np.append(mins, mins[-1])
                    maxs = np.append(maxs, maxs[-1])
                mins = np.minimum(mins[0::2], mins[1::2])
                maxs = np.maximum(maxs[0::2], maxs[1::2])
                self._stored[k] = (mins, maxs)

    def _reduce(self, k: int, i0: int, i1: int) -> tuple[np.ndarray, np.ndarray]:
        """Bins ``i0:i1`` of level ``k`` from the samples, scaled; past the end the last sample repeats."""
        b = 2 ** k
        seg = self._x[i0 * b:i1 * b]
        if len(seg) < (i1 - i0) * b:
            seg = np.concatenate([seg, np.full((i1 - i0) * b - len(seg), self._x[-1], dtype=np.float32)])
        seg = seg.reshape(i1 - i0, b)
        return seg.min(axis=1) * self._scale, seg.max(axis=1) * self._scale

    @property
    def n_levels(self) -> int:
        return self._n_levels

    @property
    def nbytes(self) -> int:
        """Bytes of the levels kept (the samples are shared, not counted)."""
        return sum(a.nbytes + b.nbytes for a, b in self._stored.values())

    @property
    def duration(self) -> float:
        return self.n_samples / self.sr

    def _n_bins(self, k: int) -> int:
        return -(-self.n_samples // 2 ** k)

    def level(self, k: int) -> tuple[np.ndarray, np.ndarray]:
        if not 0 <= k < self._n_levels:
            raise IndexError(f"level {k} does not exist; levels run 0..{self._n_levels - 1}")
        if k in self._stored:
            return self._stored[k]
        if k == 0:
            y = self._x * self._scale
            return y, y
        return self._reduce(k, 0, self._n_bins(k))

    def level_for(self, seconds_visible: float, pixels: int) -> int:
        """The coarsest level with at least one bin per pixel over ``seconds_visible``."""
        n = max(1.0, seconds_visible * self.sr)
        k = int(np.floor(np.log2(max(1.0, n / max(1, pixels)))))
        return min(max(k, 0), self.n_levels - 1)

    def segment(self, k: int, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
        """Plot-ready ``(x_seconds, y)`` for level ``k`` over ``[t0, t1]`` (a min/max zigzag for ``k > 0``)."""
        bin_s = (2 ** k) / self.sr
        n_bins = self._n_bins(k)
        i0 = max(0, int(np.floor(t0 / bin_s)) - 1)
        i1 = min(n_bins, int(np.ceil(t1 / bin_s)) + 1)
        if i1 <= i0:
            return np.empty(0), np.empty(0)
        idx = np.arange(i0, i1)
        if k == 0:
            return idx * bin_s, self._x[i0:i1] * self._scale
        if k in self._stored:
            mins, maxs = self._stored[k]
            mins, maxs = mins[i0:i1], maxs[i0:i1]
        else:
            mins, maxs = self._reduce(k, i0, i1)
        x = np.repeat((idx + 0.5) * bin_s, 2)
        y = np.empty(2 * (i1 - i0), dtype=np.float32)
        y[0::2] = mins
        y[1::2] = maxs
        return x, y


def _pairs(times: np.ndarray, y0: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Vertical segments at ``times`` from ``y0`` to ``y1``, for one ``connect='pairs'`` curve."""
    x = np.repeat(times, 2)
    y = np.tile(np.array([y0, y1]), len(times))
    return x, y


def _times(values, what: str) -> np.ndarray:
    t = np.asarray(values if values is not None else [], dtype=np.float64).ravel()
    if not np.isfinite(t).all():
        raise ValueError(f"{what} contain NaN or infinite times")
    return np.sort(t)


def _interval(start, end, what: str) -> tuple[float, float]:
    a, b = float(start), float(end)
    if not (np.isfinite(a) and np.isfinite(b)) or b <= a:
        raise ValueError(f"the {what} must end after it starts, got {start} to {end}")
    return a, b


class _TimelineViewBox(pg.ViewBox):
    """Left click seeks, left drag scrubs, middle/right drag pans in x, wheel zooms in x."""

    sigSeek = Signal(float)
    sigScrub = Signal(float)
    sigShowAll = Signal()
    sigContext = Signal(float, object)      # time, global screen position

    def mouseClickEvent(self, ev):  # noqa: N802 (pyqtgraph naming)
        if ev.button() == Qt.MouseButton.RightButton:
            ev.accept()
            self.sigContext.emit(float(self.mapSceneToView(ev.scenePos()).x()), ev.screenPos().toPoint())
            return
        if ev.button() != Qt.MouseButton.LeftButton:
            ev.ignore()
            return
        ev.accept()
        if ev.double():
            self.sigShowAll.emit()
            return
        self.sigSeek.emit(float(self.mapSceneToView(ev.scenePos()).x()))

    def mouseDragEvent(self, ev, axis=None):  # noqa: N802
        if axis is not None:
            super().mouseDragEvent(ev, axis)
            return
        if ev.button() == Qt.MouseButton.LeftButton:
            ev.accept()
            self.sigScrub.emit(float(self.mapSceneToView(ev.scenePos()).x()))
        elif ev.button() in (Qt.MouseButton.MiddleButton, Qt.MouseButton.RightButton):
            ev.accept()
            last = self.mapSceneToView(ev.lastScenePos()).x()
            now = self.mapSceneToView(ev.scenePos()).x()
            self.translateBy(x=last - now)
        else:
            ev.ignore()


class _EdgeRegion(pg.LinearRegionItem):
    """A region whose edges drag; the body moves only with Shift, so plain drags still scrub."""

    def hoverEvent(self, ev):  # noqa: N802
        # Reserve the drag for the body only with Shift; otherwise the scene would hand plain drags
        # over the loop to it and scrubbing would stop working there.
        shift = bool(ev.modifiers() & Qt.KeyboardModifier.ShiftModifier) if not ev.isExit() else False
        if self.movable and shift and ev.acceptDrags(Qt.MouseButton.LeftButton):
            self.setMouseHover(True)
        else:
            self.setMouseHover(False)

    def mouseDragEvent(self, ev):  # noqa: N802
        if not self.moving and not (ev.modifiers() & Qt.KeyboardModifier.ShiftModifier):
            ev.ignore()
            return
        super().mouseDragEvent(ev)


def _region(color: str, alpha: int, movable: bool, z: float) -> pg.LinearRegionItem:
    brush = colors.qcolor(color, alpha)
    hover = colors.qcolor(color, min(255, alpha + 40))
    cls = _EdgeRegion if movable else pg.LinearRegionItem
    item = cls(values=(0.0, 1.0), orientation="vertical", movable=movable, brush=brush, hoverBrush=hover,
               pen=pg.mkPen(colors.qcolor(color, 200), width=1.5 if movable else 0.8))
    item.setZValue(z)
    item.setVisible(False)
    return item


class TimelineView(QWidget):
    """Waveform, beat grids, keyframes and regions over song time (seconds)."""

    seek_requested = Signal(float)
    scrub = Signal(float)
    loop_changed = Signal(float, float)
    window_changed = Signal(float, float)
    context_menu_requested = Signal(float, object)    # song time (s), global position for the menu

    def __init__(self, parent: QWidget | None = None):
        super().__init__(parent)
        self._duration = 10.0
        self._duration_explicit = False
        self._pyramid: WaveformPyramid | None = None
        self._level = -1
        self._drawn = 0
        self._updating_regions = False
        self.follow_playhead = True
        self._framed_frames: int | None = None    # the dance length the view was last framed on

        self._vb = _TimelineViewBox(enableMenu=False)
        self._plot = pg.PlotWidget(viewBox=self._vb, background=colors.PLOT_BACKGROUND)
        self._plot.setMinimumHeight(110)
        pi = self._plot.getPlotItem()
        pi.hideButtons()
        pi.hideAxis("left")
        pi.setLabel("bottom", "time", units="s")
        pi.getAxis("bottom").setPen(colors.AXIS)
        pi.getAxis("bottom").setTextPen(colors.AXIS)
        self._vb.setMouseEnabled(x=True, y=False)
        self._vb.disableAutoRange()
        self._vb.setYRange(*Y_RANGE, padding=0)

        self._wave = pg.PlotDataItem(pen=pg.mkPen(colors.WAVEFORM, width=1), skipFiniteCheck=True)
        self._wave.setZValue(0)
        self._music_beats = pg.PlotDataItem(pen=pg.mkPen(colors.qcolor(colors.MUSIC_BEAT, colors.MUSIC_BEAT_ALPHA),
                                                         width=1), connect="pairs", skipFiniteCheck=True)
        self._music_beats.setZValue(1)  # over the waveform, so the grid stays readable
        self._kin_beats = pg.PlotDataItem(pen=pg.mkPen(colors.KINEMATIC_BEAT, width=2), connect="pairs",
                                          skipFiniteCheck=True)
        self._kin_beats.setZValue(2)
        self._key_lines = pg.PlotDataItem(pen=pg.mkPen(colors.qcolor(colors.KEYFRAME, 110), width=1,
                                                       style=Qt.PenStyle.DashLine),
                                          connect="pairs", skipFiniteCheck=True)
        self._key_lines.setZValue(3)
        self._key_marks = pg.ScatterPlotItem(symbol="d", size=11, pen=pg.mkPen("#0b3d2a"),
                                             brush=pg.mkBrush(colors.KEYFRAME))
        self._key_marks.setZValue(4)
        self._seed = _region(colors.SEED_REGION, colors.SEED_REGION_ALPHA, movable=False, z=-10)
        self._loop = _region(colors.LOOP_REGION, colors.LOOP_REGION_ALPHA, movable=True, z=-6)
        self._window = _region(colors.WINDOW_REGION, colors.WINDOW_REGION_ALPHA, movable=True, z=-5)
        self._playhead = pg.InfiniteLine(pos=0.0, angle=90, movable=False, pen=pg.mkPen(colors.PLAYHEAD, width=2))
        self._playhead.setZValue(20)
        for item in (self._seed, self._loop, self._window, self._wave, self._music_beats, self._kin_beats,
                     self._key_lines, self._key_marks, self._playhead):
            self._vb.addItem(item)

        self._vb.sigSeek.connect(self._on_seek)
        self._vb.sigScrub.connect(self._on_scrub)
        self._vb.sigShowAll.connect(self.show_all)
        self._vb.sigContext.connect(lambda t, pos: self.context_menu_requested.emit(self._clamp(t), pos))
        self._vb.sigXRangeChanged.connect(self._redraw_waveform)
        self._vb.sigResized.connect(self._redraw_waveform)
        self._loop.sigRegionChangeFinished.connect(self._on_loop_moved)
        self._window.sigRegionChangeFinished.connect(self._on_window_moved)

        legend = QLabel(self._legend_html())
        legend.setWordWrap(True)      # on one unbreakable line it held the window's centre at 619 px: at 1280x720
        #                               the right-hand docks had 177 px and the Metrics' values ran off the screen
        legend.setStyleSheet(f"background: {colors.PLOT_BACKGROUND}; color: {colors.AXIS}; font-size: 11px; "
                             "padding: 2px 6px;")
        layout = QVBoxLayout(self)
        layout.setContentsMargins(0, 0, 0, 0)
        layout.setSpacing(0)
        layout.addWidget(legend)
        layout.addWidget(self._plot)
        self._apply_limits()
        self.show_all()

    @staticmethod
    def _legend_html() -> str:
        def chip(color, text, glyph="&#9632;"):
            return f'<span style="color:{color}">{glyph}</span>&nbsp;{text}'
        parts = [chip(colors.WAVEFORM, "waveform"), chip("#bbbbbb", "music beats", "&#9474;"),
                 chip(colors.KINEMATIC_BEAT, "motion beats", "&#9474;"), chip(colors.KEYFRAME, "keyframes", "&#9670;"),
                 chip(colors.SEED_REGION, "seed"), chip(colors.LOOP_REGION, "loop"),
                 chip(colors.WINDOW_REGION, "re-roll window"), chip(colors.PLAYHEAD, "playhead", "&#9474;")]
        return " &nbsp;&nbsp;".join(parts)            # a break between chips, never inside one

    # --- public items (for the app and tests) ------------------------------------------------
    @property
    def plot_widget(self) -> pg.PlotWidget:
        return self._plot

    @property
    def view_box(self) -> pg.ViewBox:
        return self._vb

    @property
    def playhead(self) -> pg.InfiniteLine:
        return self._playhead

    @property
    def loop_region(self) -> pg.LinearRegionItem:
        return self._loop

    @property
    def seed_region(self) -> pg.LinearRegionItem:
        return self._seed

    @property
    def window_region(self) -> pg.LinearRegionItem:
        return self._window

    @property
    def waveform_curve(self) -> pg.PlotDataItem:
        return self._wave

    @property
    def pyramid(self) -> WaveformPyramid | None:
        return self._pyramid

    @property
    def waveform_level(self) -> int:
        """Pyramid level drawn now (0 = raw samples; -1 = no audio)."""
        return self._level

    @property
    def drawn_points(self) -> int:
        """Number of waveform points drawn now."""
        return self._drawn

    @property
    def duration(self) -> float:
        return self._duration

    def visible_range(self) -> tuple[float, float]:
        (x0, x1), _ = self._vb.viewRange()
        return float(x0), float(x1)

    def set_visible_range(self, start: float, end: float) -> None:
        a, b = _interval(start, end, "visible range")
        self._vb.setXRange(a, b, padding=0)

    def show_all(self) -> None:
        self._vb.setXRange(0.0, self._duration, padding=0)

    # --- data ----------------------------------------------------------------------------------
    def set_audio(self, samples, sr: float) -> None:
        """The song (``(n,)`` or ``(n, channels)`` samples at ``sr`` Hz); reduced once into the pyramid."""
        self._pyramid = WaveformPyramid(samples, sr)
        if not self._duration_explicit:
            self._duration = self._pyramid.duration
            self._apply_limits()
            self.show_all()
        self._level = -1
        self._redraw_waveform()

    def clear_audio(self) -> None:
        self._pyramid = None
        self._level = -1
        self._drawn = 0
        self._wave.setData([], [])

    def set_duration(self, seconds: float) -> None:
        """The length of the timeline in seconds (the song's or the motion's)."""
        d = float(seconds)
        if not (np.isfinite(d) and d > 0):
            raise ValueError(f"the duration must be a positive number of seconds, got {seconds}")
        if self._duration_explicit and d == self._duration:
            return  # unchanged (a pin edit, a new candidate): keep the user's zoom and scroll
        self._duration = d
        self._duration_explicit = True
        self._apply_limits()
        self.show_all()

    def set_music_beats(self, times_s: Sequence[float] | None) -> None:
        t = _times(times_s, "music beats")
        self._music_beats.setData(*_pairs(t, WAVE_LANE[0] - 0.1, WAVE_LANE[1] + 0.1))

    def set_kinematic_beats(self, times_s: Sequence[float] | None) -> None:
        t = _times(times_s, "motion beats")
        self._kin_beats.setData(*_pairs(t, *KINEMATIC_LANE))

    def watch(self, model) -> None:
        """Follow ``model`` (a ``core.editing.EditorModel``): its song (the early waveform while it loads), the
        song's beats, the motion's kinematic beats, the pins (keyframes, seed range), the loop, the re-roll
        window and the playhead (:class:`~.playhead.PlayheadFollower`), whenever they change. A new dance, or a
        request to reframe (a project opened), shows the dance's span rather than the whole song."""
        def pins():
            fps, seed = model.fps, model.pins.seed_range
            self.set_keyframes([f / fps for f in model.pins.keyframes])
            self.set_seed_range(*((seed[0] / fps, seed[1] / fps) if seed else (None, None)))
        model.pins_changed.connect(pins)
        model.loop_changed.connect(lambda: self.set_loop(*(model.loop or (None, None))))
        model.window_changed.connect(lambda: self.set_window(*(model.window or (None, None))))
        model.audio_changed.connect(lambda: self._show_song(model))
        model.song_status_changed.connect(lambda: self._show_early_waveform(model))
        model.tempo_changed.connect(lambda: self.set_music_beats(model.beats))
        model.motion_changed.connect(lambda: self._show_motion(model))
        model.checkpoint_changed.connect(lambda: self._show_motion(model))     # another frame rate
        model.reframe_requested.connect(lambda: self._frame_dance(model))
        self._playhead_follower = PlayheadFollower(model, lambda: self.set_playhead(model.current_time),
                                                   INDICATOR_MS, parent=self)

    def _show_song(self, model) -> None:
        a = model.audio
        if a is None:
            self.clear_audio()
            return
        self.set_audio(a.samples, a.sr)
        self._show_duration(model)

    def _show_early_waveform(self, model) -> None:
        """A song still loading: its early waveform, until the song itself arrives."""
        st = model.song_status
        if st.loading and st.waveform is not None and model.audio is None:
            self.set_audio(st.waveform, st.waveform_rate)

    def _show_motion(self, model) -> None:
        self._show_duration(model)
        if model.motion is None or model.skeleton is None:
            self.set_kinematic_beats(None)
            self._framed_frames = None
            return
        if model.n_frames != self._framed_frames:
            self._frame_dance(model)      # a new dance (not an edit of the shown one)
        self.set_kinematic_beats(kinematic_beats(model))

    def _show_duration(self, model) -> None:
        """The song's length or the dance's, whichever is longer."""
        total = max(model.duration, model.audio.duration if model.audio is not None else 0.0)
        before = self._duration
        self.set_duration(max(total, 1.0 / model.fps))
        if self._duration != before:
            self._frame_dance(model)      # a song arriving after its dance (a project opened) keeps the dance in view

    def _frame_dance(self, model) -> None:
        """Show the dance's span rather than the whole song (the heatmap linked to it follows), where a 30 s dance
        on a 5-minute song is a sliver."""
        if model.motion is None:
            return
        self._framed_frames = model.n_frames
        self.set_visible_range(0.0, min(self._duration, model.duration * 1.05))

    def set_keyframes(self, times_s: Sequence[float] | None) -> None:
        t = _times(times_s, "keyframes")
        self._key_lines.setData(*_pairs(t, WAVE_LANE[0], KEYFRAME_Y))
        self._key_marks.setData(x=t, y=np.full(len(t), KEYFRAME_Y))

    def keyframe_times(self) -> np.ndarray:
        x, _ = self._key_marks.getData()
        return np.asarray(x if x is not None else [], dtype=np.float64)

    def set_playhead(self, t: float) -> None:
        """Move the playhead (one line, no redraw of anything else); pans if it leaves the view."""
        t = float(t)
        self._playhead.setValue(t)
        if self.follow_playhead:
            x0, x1 = self.visible_range()
            if not x0 <= t <= x1:
                width = x1 - x0
                start = min(max(0.0, t - 0.1 * width), max(0.0, self._duration - width))
                self._vb.setXRange(start, start + width, padding=0)

    def set_seed_range(self, start: float | None, end: float | None = None) -> None:
        """Shade the seed frames ``[start, end]``; ``None`` hides it. Not movable."""
        self._set_region(self._seed, start, end, "seed range")

    def set_loop(self, start: float | None, end: float | None = None) -> None:
        """Show the playback loop ``[start, end]`` (the user can drag it); ``None`` hides it."""
        self._set_region(self._loop, start, end, "loop")

    def loop(self) -> tuple[float, float] | None:
        return tuple(float(v) for v in self._loop.getRegion()) if self._loop.isVisible() else None

    def set_window(self, start: float | None, end: float | None = None) -> None:
        """Show the re-roll window ``[start, end]`` (the user can drag it); ``None`` hides it."""
        self._set_region(self._window, start, end, "re-roll window")

    def window(self) -> tuple[float, float] | None:
        return tuple(float(v) for v in self._window.getRegion()) if self._window.isVisible() else None

    def _set_region(self, item: pg.LinearRegionItem, start, end, what: str) -> None:
        if start is None:
            item.setVisible(False)
            return
        if end is None:
            raise ValueError(f"the {what} needs an end time (or None as its start to hide it)")
        a, b = _interval(start, end, what)
        self._updating_regions = True
        try:
            item.setRegion((a, b))
        finally:
            self._updating_regions = False
        item.setVisible(True)

    # --- internals -------------------------------------------------------------------------------
    def _apply_limits(self) -> None:
        self._vb.setLimits(xMin=0.0, xMax=self._duration, minXRange=min(MIN_VISIBLE_S, self._duration),
                           yMin=Y_RANGE[0], yMax=Y_RANGE[1])
        for item in (self._loop, self._window, self._seed):
            item.setBounds((0.0, self._duration))

    def _clamp(self, t: float) -> float:
        return min(max(float(t), 0.0), self._duration)

    def _on_seek(self, t: float) -> None:
        self.seek_requested.emit(self._clamp(t))

    def _on_scrub(self, t: float) -> None:
        self.scrub.emit(self._clamp(t))

    def _on_loop_moved(self, item) -> None:
        if not self._updating_regions:
            a, b = item.getRegion()
            self.loop_changed.emit(float(a), float(b))

    def _on_window_moved(self, item) -> None:
        if not self._updating_regions:
            a, b = item.getRegion()
            self.window_changed.emit(float(a), float(b))

    def _redraw_waveform(self, *_args) -> None:
        if self._pyramid is None:
            return
        x0, x1 = self.visible_range()
        pixels = max(1, int(round(self._vb.width())))
        k = self._pyramid.level_for(x1 - x0, pixels)
        x, y = self._pyramid.segment(k, x0, x1)
        self._wave.setData(x, y, connect="all")
        self._level = k
        self._drawn = len(x)

    def minimumSizeHint(self):  # noqa: N802
        return super().minimumSizeHint().expandedTo(QSize(240, 130))


__all__ = ["TimelineView", "WaveformPyramid"]
