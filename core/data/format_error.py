"""The error every motion-file loader raises for a malformed file (a ``ValueError``), naming the file and line."""
from __future__ import annotations

from pathlib import Path


class MotionFormatError(ValueError):
    """A motion file is malformed: the message names the file, the line where known, and what is wrong."""

    def __init__(self, message: str, path: str | Path | None = None, line: int | None = None):
        self.path = None if path is None else Path(path)
        self.line = line
        self.reason = message
        where = ""
        if self.path is not None:
            where = self.path.name
            if line is not None:
                where += f", line {line}"
            where += ": "
        super().__init__(where + message)
