"""Faults while writing (issue 12): a full disk or a read-only folder during a project save, an autosave, a
checkpoint save and every core export (BVH, NPZ, MP4) leaves the previous file exactly as it was, leaves no
temporary file behind, and raises an error that names the file and says why.

A full disk is simulated three ways: the file object's ``write`` failing with ENOSPC after some bytes (the
disk fills during the write), ``fsync`` failing with ENOSPC (a delayed-allocation file system reports it
there), and, in a child process, a real file-size limit (RLIMIT_FSIZE) that the kernel enforces on our
writes and on ffmpeg's. A read-only folder is simulated by the temporary file's creation failing with EROFS
or EACCES (the suite may run as root, for whom permissions do not apply), and tested for real when not.
"""
from __future__ import annotations

import errno
import os
import subprocess
import sys
import tempfile
import textwrap
from pathlib import Path

import fuzzing as F
import numpy as np
import pytest

from core.io import atomic
from core.skeleton import SMPL22

REPO = Path(__file__).resolve().parents[2]


class _FillingFile:
    """A real file whose ``write`` fails with ENOSPC once ``budget`` bytes (or characters) were written."""

    def __init__(self, f, budget: int):
        self._f, self._left = f, budget

    def write(self, data):
        if len(data) > self._left:
            self._left = 0
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        self._left -= len(data)
        return self._f.write(data)

    def writelines(self, lines):
        for line in lines:
            self.write(line)

    def __getattr__(self, name):
        return getattr(self._f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self._f.__exit__(*exc)


@pytest.fixture(params=["write_at_start", "write_midway", "fsync", "read_only_folder", "no_permission"])
def fault(request, monkeypatch):
    """Arm one fault; ``fault()`` turns it on (so the previous version can be written first)."""
    def arm():
        kind = request.param
        if kind.startswith("write"):
            budget = 0 if kind == "write_at_start" else 700
            real_open = open
            monkeypatch.setattr(atomic, "open", lambda *a, **k: _FillingFile(real_open(*a, **k), budget),
                                raising=False)
        elif kind == "fsync":
            def fsync(fd):
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            monkeypatch.setattr(os, "fsync", fsync)
        else:
            code = errno.EROFS if kind == "read_only_folder" else errno.EACCES

            def refuse(*a, **k):
                raise OSError(code, os.strerror(code), k.get("dir") or (a[2] if len(a) > 2 else None))
            monkeypatch.setattr(tempfile, "mkstemp", refuse)
            monkeypatch.setattr(tempfile, "mkdtemp", refuse)
        return kind
    return arm


WHY = {"write_at_start": "the disk is full", "write_midway": "the disk is full", "fsync": "the disk is full",
       "read_only_folder": "read-only file system", "no_permission": "permission denied"}


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def _check(folder: Path, before: dict, err: BaseException, kind: str, name: str) -> None:
    message = str(err)
    assert name in message, message
    assert WHY[kind] in message, message
    assert "unchanged" in message, message
    assert _snapshot(folder) == before, "a previous file changed or a temporary file was left behind"


# --- the writers ----------------------------------------------------------------------------------------
def test_project_save(tmp_path, fault):
    from core.project import ProjectError, load_project, save_project
    p = F.tiny_project()
    path = tmp_path / "dance.mofusion"
    save_project(p, path)
    save_project(p, path)                       # now dance.mofusion.bak exists too
    before = _snapshot(tmp_path)
    kind = fault()
    p.text_prompt = "never saved"
    with pytest.raises(ProjectError) as e:
        save_project(p, path)
    _check(tmp_path, before, e.value, kind, "dance.mofusion")
    assert load_project(path).text_prompt == "a spin"


def test_autosave(tmp_path, fault):
    from core.project import AutosaveStore, ProjectError
    store = AutosaveStore(tmp_path / "autosave")
    p = F.tiny_project()
    store.write(p)
    before = _snapshot(tmp_path)
    kind = fault()
    p.settings = {"changed": True}
    with pytest.raises(ProjectError) as e:
        store.write(p)
    _check(tmp_path, before, e.value, kind, f"{p.id}.mofusion")
    assert store.recover(p.id).settings == {"steps": 20, "sampler": "dpmpp"}


def test_bvh_export(tmp_path, fault):
    from core.io.bvh_export import positions_to_bvh
    path = tmp_path / "dance.bvh"
    positions_to_bvh(F.tiny_motion(6), SMPL22, 30, path)
    before = _snapshot(tmp_path)
    kind = fault()
    with pytest.raises(OSError) as e:
        positions_to_bvh(F.tiny_motion(9, seed=5), SMPL22, 30, path)
    _check(tmp_path, before, e.value, kind, "dance.bvh")


def test_npz_export(tmp_path, fault):
    from core.io.npz import load_motion_npz, save_motion_npz
    path = tmp_path / "dance.npz"
    save_motion_npz(path, F.tiny_motion(6), 30, SMPL22)
    before = _snapshot(tmp_path)
    kind = fault()
    with pytest.raises(OSError) as e:
        save_motion_npz(path, F.tiny_motion(9, seed=5), 30, SMPL22)
    _check(tmp_path, before, e.value, kind, "dance.npz")
    assert load_motion_npz(path)[0].shape == (6, 22, 3)


def test_mp4_export(tmp_path, fault):
    pytest.importorskip("imageio_ffmpeg")
    from core.io.video import write_video
    path = tmp_path / "dance.mp4"
    write_video([np.zeros((16, 16, 3), np.uint8)] * 3, 30, path)
    before = _snapshot(tmp_path)
    kind = fault()
    if kind.startswith("write"):
        pytest.skip("ffmpeg writes the video itself: its full disk is the file-size-limit test below")
    with pytest.raises(OSError) as e:
        write_video([np.full((16, 16, 3), 200, np.uint8)] * 5, 30, path)
    _check(tmp_path, before, e.value, kind, "dance.mp4")


def test_checkpoint_save(tmp_path, fault):
    import torch

    from core.io.checkpoint import CheckpointError, load_checkpoint, save_checkpoint
    from core.testing import tiny_config
    _, config = tiny_config()
    folder = tmp_path / "ckpt"
    save_checkpoint(folder, {"w": torch.zeros(4)}, config, card_markdown="# v1\n")
    before = _snapshot(tmp_path)
    kind = fault()
    with pytest.raises(CheckpointError) as e:
        save_checkpoint(folder, {"w": torch.ones(4)}, config, card_markdown="# v2\n")
    _check(tmp_path, before, e.value, kind, "ckpt")
    with pytest.raises(CheckpointError) as e:               # a new folder: nothing appears
        save_checkpoint(tmp_path / "new_ckpt", {"w": torch.ones(4)}, config)
    assert WHY[kind] in str(e.value) and not (tmp_path / "new_ckpt").exists()
    assert torch.equal(load_checkpoint(folder)[0]["w"], torch.zeros(4))


def test_cli_output_on_a_full_disk(tmp_path, fault, capsys):
    """``mofusion sample`` reports a failed write in words (exit 2, no traceback), the old file kept."""
    from core.cli import main
    from core.testing import make_tiny_checkpoint
    ckpt = make_tiny_checkpoint(tmp_path / "ckpt", window=16)
    out = tmp_path / "out" / "dance.npz"
    args = ["sample", "--checkpoint", str(ckpt), "--seconds", "0.5", "--steps", "2", "--device", "cpu",
            "--out", str(out), "--quiet"]
    assert main(args) == 0
    before = _snapshot(tmp_path / "out")
    kind = fault()
    assert main(args[:-1] + ["--seed", "9", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("mofusion: error: cannot save") and WHY[kind] in err and "Traceback" not in err, err
    assert _snapshot(tmp_path / "out") == before


# --- real faults -----------------------------------------------------------------------------------------
LIMITED = textwrap.dedent("""
    import json, resource, signal, sys
    from pathlib import Path
    import numpy as np
    sys.path[:0] = [sys.argv[1]]
    import fuzzing as F
    from core.project import Project, save_project
    from core.io.bvh_export import positions_to_bvh
    from core.io.npz import save_motion_npz
    from core.io.video import write_video
    from core.skeleton import SMPL22
    folder = Path(sys.argv[2])
    big = F.tiny_motion(2000, seed=3)
    writers = {
        "dance.mofusion": lambda p, m: save_project(Project(motion=m, fps=30.0, skeleton=SMPL22), p),
        "dance.bvh": lambda p, m: positions_to_bvh(m, SMPL22, 30, p),
        "dance.npz": lambda p, m: save_motion_npz(p, m, 30, SMPL22),
        "dance.mp4": lambda p, m: write_video((np.random.default_rng(i).integers(0, 255, (240, 320, 3), np.uint8)
                                              for i in range(len(m) // 20)), 30, p),
    }
    for name, write in writers.items():
        write(folder / name, F.tiny_motion(20))          # the previous versions, small
    # from here on no file may grow past 256 KiB, for us and for ffmpeg (SIGXFSZ ignored: writes fail EFBIG)
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    resource.setrlimit(resource.RLIMIT_FSIZE, (256 << 10, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    out = {}
    for name, write in writers.items():
        try:
            write(folder / name, big)
            out[name] = None
        except Exception as e:
            out[name] = [type(e).__name__, str(e)]
    print(json.dumps(out))
""")


@pytest.mark.skipif(sys.platform == "win32", reason="RLIMIT_FSIZE is POSIX")
def test_a_real_file_size_limit_keeps_every_previous_file(tmp_path):
    pytest.importorskip("imageio_ffmpeg")
    folder = tmp_path / "out"
    folder.mkdir()
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""), MOFUSION_THREADS="1")
    done = subprocess.run([sys.executable, "-c", LIMITED, str(Path(__file__).parent), str(folder)], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    import json
    results = json.loads(done.stdout.strip().splitlines()[-1])
    for name, outcome in results.items():
        assert outcome is not None, f"{name}: a write past the file-size limit succeeded"
        kind, message = outcome
        assert kind in ("ProjectError", "WriteError", "VideoError"), outcome
        assert name in message, outcome
    # the previous, small versions are intact and readable; nothing temporary is left
    from core.io.npz import load_motion_npz
    from core.project import load_project
    assert load_project(folder / "dance.mofusion").n_frames == 20
    assert load_motion_npz(folder / "dance.npz")[0].shape == (20, 22, 3)
    assert (folder / "dance.bvh").read_text().count("\n") > 20 and (folder / "dance.bvh.json").exists()
    assert sorted(p.name for p in folder.iterdir()) == ["dance.bvh", "dance.bvh.json", "dance.mofusion", "dance.mp4",
                                                         "dance.npz"]


@pytest.mark.skipif(sys.platform == "win32" or os.geteuid() == 0,
                    reason="permissions do not stop root; the simulated read-only folder covers it")
def test_a_real_read_only_folder(tmp_path):
    from core.project import ProjectError, save_project
    path = save_project(F.tiny_project(), tmp_path / "dance.mofusion")
    before = _snapshot(tmp_path)
    os.chmod(tmp_path, 0o555)
    try:
        with pytest.raises(ProjectError, match="permission denied.*unchanged"):
            save_project(F.tiny_project(), path)
    finally:
        os.chmod(tmp_path, 0o755)
    assert _snapshot(tmp_path) == before
