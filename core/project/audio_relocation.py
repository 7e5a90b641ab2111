"""Pointing a project at its song again when the file moved or was re-encoded."""
from __future__ import annotations

import os
import warnings
from pathlib import Path

from core.limits import check_regular_file
from core.project.data import AudioMismatchWarning, AudioRef, Project, ProjectError, file_sha256


def relocate_audio(project: Project, new_path: str | os.PathLike) -> bool:
    """Point the project at ``new_path``; True if it is the file the project was made with.

    A different file is accepted (the user may have re-encoded the song) but raises an
    :class:`AudioMismatchWarning`, and its hash replaces the stored one.
    """
    new_path = Path(new_path)
    check_regular_file(new_path, f"the audio file {new_path}", ProjectError)
    digest = file_sha256(new_path)
    old = project.audio
    matches = old is None or old.sha256 is None or old.sha256 == digest
    if not matches:
        warnings.warn(AudioMismatchWarning(
            f"{new_path.name} is not the audio this project was made with (its contents differ): "
            "beats and timing may not line up"), stacklevel=2)
    project.audio = AudioRef(path=str(new_path), sha256=digest,
                             duration=old.duration if (old is not None and matches) else None)
    project.missing_audio = None
    return matches
