"""Every keyboard shortcut in one table: the main window binds them, Help > Keyboard shortcuts lists them."""
from __future__ import annotations

from PySide6.QtGui import QKeySequence

# action name -> (key sequence, what it does)
SHORTCUTS: dict[str, tuple[str, str]] = {
    "play": ("Space", "Play / pause with the music"),
    "pin_keyframe": ("K", "Pin the current pose as a keyframe"),
    "unpin": ("Shift+K", "Remove the pins covering the current frame"),
    "generate": ("Ctrl+Return", "Generate with the current settings"),
    "cancel": ("Escape", "Cancel the running generation"),
    "new_seed": ("Ctrl+R", "Pick a new random seed"),
    "reroll": ("Ctrl+Shift+R", "Re-roll the selected window, its surroundings pinned"),
    "prev_frame": ("Left", "One frame back"),
    "next_frame": ("Right", "One frame forward"),
    "prev_second": ("Shift+Left", "One second back"),
    "next_second": ("Shift+Right", "One second forward"),
    "home": ("Home", "Go to the first frame"),
    "end": ("End", "Go to the last frame"),
    "prev_candidate": ("[", "Show the previous candidate"),
    "next_candidate": ("]", "Show the next candidate"),
    "tap_tempo": ("T", "Tap the song's tempo (tap along with the beat)"),
    "undo": ("Ctrl+Z", "Undo"),
    "redo": ("Ctrl+Shift+Z", "Redo"),
    "open_audio": ("Ctrl+O", "Open a song"),
    "open_project": ("Ctrl+Shift+O", "Open a project"),
    "save": ("Ctrl+S", "Save the project"),
    "save_as": ("Ctrl+Shift+S", "Save the project as"),
    "quit": ("Ctrl+Q", "Quit"),
}


def key(name: str) -> QKeySequence:
    return QKeySequence(SHORTCUTS[name][0])


def shortcuts_html() -> str:
    rows = "".join(f"<tr><td><b>{QKeySequence(k).toString(QKeySequence.SequenceFormat.NativeText)}</b>"
                   f"&nbsp;&nbsp;</td><td>{what}</td></tr>" for k, what in SHORTCUTS.values())
    return f"<table cellspacing='4'>{rows}</table>"
