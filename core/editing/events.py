"""A small evented base for the Qt-free editing model: an :class:`Event` holds plain callbacks.

The GUI's views and controllers subscribe with ``event.connect(callback)``, the same spelling as a Qt
signal, so a view cannot tell the two apart; tests and scripts subscribe the same way without a Qt event
loop. Callbacks run at once, in the order they were connected, on the thread that emitted (the editing
model is only changed on the GUI thread; the worker thread never sees it).
"""
from __future__ import annotations

from collections.abc import Callable


class Event:
    """One kind of change; ``emit(*args)`` calls every subscriber with ``args``.

    Every subscriber hears every emission: one that raises does not keep the others from being told; the
    first error is raised again once all have run, so a broken view is still reported where it broke."""

    __slots__ = ("name", "_callbacks", "_blocked")

    def __init__(self, name: str = ""):
        self.name = name
        self._callbacks: list[Callable] = []
        self._blocked = 0

    def connect(self, callback: Callable) -> Callable:
        if not callable(callback):
            raise TypeError(f"a subscriber of {self.name or 'an event'} must be callable, got {callback!r}")
        self._callbacks.append(callback)
        return callback

    def disconnect(self, callback: Callable) -> None:
        """Stop calling ``callback``; a callback that was never connected is a ``ValueError``."""
        try:
            self._callbacks.remove(callback)
        except ValueError:
            raise ValueError(f"{callback!r} is not subscribed to {self.name or 'this event'}") from None

    @property
    def n_subscribers(self) -> int:
        return len(self._callbacks)

    def emit(self, *args) -> None:
        if self._blocked:
            return
        error = None
        for callback in tuple(self._callbacks):     # a subscriber may connect or disconnect others
            try:
                callback(*args)
            except Exception as e:   # noqa: BLE001 - re-raised below, after every subscriber has run
                error = error or e
        if error is not None:
            raise error
