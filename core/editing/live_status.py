"""Where the live input stands, as the Live panel shows it: the inputs offered and the one chosen, the session's
state, its latency line, the last message and the take kept.

The editor's model holds one :class:`LiveStatus` (``EditorModel.live_status``); the live controller replaces it
as the session goes (``replaced``), and the panel shows each one it is told of. The take's frames are not here:
they are the model's ``live_pose``, stepped by the display controller's clock.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

LIVE_STATES = ("idle", "starting", "live", "finishing")
LEVELS = ("info", "warning", "error")


@dataclass(frozen=True)
class LiveStatus:
    """``state`` one of :data:`LIVE_STATES`; ``line`` the state in words ("Live: listening to ...", "" for
    "Live" or "Stopped"); ``stats`` the latency line; ``message`` the last word to the user at ``level`` (one of
    :data:`LEVELS`); ``take`` the project the last take was kept as; ``inputs`` the ``(label, name)`` pairs
    offered (devices, then files played in real time); ``input`` the name chosen (None: the first offered)."""

    state: str = "idle"
    line: str = ""
    stats: str = "latency —"
    level: str = "info"
    message: str = ""
    take: str | None = None
    inputs: tuple[tuple[str, str], ...] = ()
    input: str | None = None

    def __post_init__(self):
        if self.state not in LIVE_STATES:
            raise ValueError(f"a live session is {', '.join(LIVE_STATES)}, not {self.state!r}")
        if self.level not in LEVELS:
            raise ValueError(f"a message's level is {', '.join(LEVELS)}, not {self.level!r}")
        pairs = tuple((str(label), str(name)) for label, name in self.inputs)
        if len({name for _, name in pairs}) != len(pairs):
            raise ValueError("an input is offered once: two inputs share a name")
        object.__setattr__(self, "inputs", pairs)
        if self.take is not None:
            object.__setattr__(self, "take", str(self.take))

    @property
    def running(self) -> bool:
        """A session is starting, live or being kept (Start is off, Stop is on)."""
        return self.state != "idle"

    def replaced(self, **changes) -> LiveStatus:
        """This status with ``changes`` (checked again); an unknown name is a ``TypeError``."""
        return dataclasses.replace(self, **changes)

    def offering(self, label: str, name: str) -> LiveStatus:
        """``name`` offered (after the others, unless it is offered already) and chosen."""
        inputs = self.inputs if any(n == name for _, n in self.inputs) else self.inputs + ((label, name),)
        return self.replaced(inputs=inputs, input=name)
