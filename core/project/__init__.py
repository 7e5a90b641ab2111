"""Project files (``.mofusion``) that never lose work, and crash-recovery autosaves.

A ``.mofusion`` file is a zip archive (chosen over a folder so that a project is one file to mail,
back up or attach) holding:

* ``project.json``: everything small: schema version, audio reference, model reference, seed, settings,
  pins, text prompt, fps, skeleton, history settings and timestamps, and the *names* of the arrays;
* ``arrays.npz``: the motion, every pin's values, the candidates, the history motions and the rig's bone
  offsets (the motion is that rig's forward kinematics: stored, it reopens to the bit), as plain ``.npy``
  members. Nothing is ever pickled, and arrays are read with their headers checked first.

Saving is atomic: the new file is written beside the old one under a temporary name, fsynced and
renamed over it, and the previous version is kept as ``<file>.bak``. A crash or an error while saving
leaves the previous file untouched. Loading never raises anything but :class:`ProjectError` for a bad
file, whatever its bytes. A referenced audio file that is missing does not stop loading: the project
opens with ``missing_audio`` set so the app can offer to locate it (:func:`relocate_audio`).

Autosaves (:class:`AutosaveStore`) live in ``~/.local/state/mofusion/autosave`` (or
``$XDG_STATE_HOME/mofusion/autosave``, or ``$MOFUSION_AUTOSAVE_DIR``, or the folder given): one
``<id>.mofusion`` per open project and a ``<id>.lock`` naming the process that owns it. An autosave whose
owner is no longer running (killed, crashed, power cut) is offered back by :meth:`AutosaveStore.pending`.
"""
from __future__ import annotations

# The public API of project files, whose code lives by role: the data model (data), the zip format (archive),
# audio relocation and autosaves with their pid locks; callers import every name from here. The editor's model to
# and from a project is core.project.mapping. This package sits above core.io and core.editing: a file stores the
# editor's Pin and HistoryEntry as they are and is written through core.io's atomic and bounded helpers.
from core.editing.pins import Pin  # the editor's one Pin type is what the file stores
from core.project.archive import load_project, save_project
from core.project.audio_relocation import relocate_audio
from core.project.autosave import AutosaveEntry, AutosaveStore, default_autosave_dir
from core.project.data import (
    FORMAT_NAME,
    PROJECT_SUFFIX,
    SCHEMA_VERSION,
    AudioMismatchWarning,
    AudioRef,
    HistoryEntry,
    ModelRef,
    Project,
    ProjectError,
    file_sha256,
)

__all__ = ["Pin", "relocate_audio", "AutosaveEntry", "AutosaveStore", "default_autosave_dir", "FORMAT_NAME",
           "PROJECT_SUFFIX", "SCHEMA_VERSION", "AudioMismatchWarning", "AudioRef", "HistoryEntry", "ModelRef",
           "Project", "ProjectError", "file_sha256", "load_project", "save_project"]
