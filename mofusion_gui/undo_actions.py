"""The Edit menu's Undo and Redo: Qt actions that follow the Qt-free ``core.editing.undo.UndoStack``."""
from __future__ import annotations

from PySide6.QtGui import QAction

from core.editing.undo import UndoStack


def undo_actions(stack: UndoStack, parent) -> tuple[QAction, QAction]:
    """``(undo, redo)``: they run the stack's step and show what it is ("Undo Pin keyframe 12"), disabled
    when there is none."""
    undo, redo = QAction("Undo", parent), QAction("Redo", parent)
    undo.triggered.connect(stack.undo)
    redo.triggered.connect(stack.redo)

    def follow():
        undo.setEnabled(stack.can_undo)
        undo.setText(f"Undo {stack.undo_text}".strip())
        redo.setEnabled(stack.can_redo)
        redo.setText(f"Redo {stack.redo_text}".strip())
    stack.changed.connect(follow)
    follow()
    return undo, redo
