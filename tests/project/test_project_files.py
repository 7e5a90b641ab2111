"""Project files: exact round trip, backups, crash safety, damaged files, missing audio, autosave recovery."""
from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import core.project.archive as project_zip
from core.project import (
    AudioMismatchWarning,
    AudioRef,
    AutosaveStore,
    HistoryEntry,
    ModelRef,
    Pin,
    Project,
    ProjectError,
    file_sha256,
    load_project,
    relocate_audio,
    save_project,
)
from core.skeleton import SMPL22

REPO = Path(__file__).resolve().parents[2]


def make_project(tmp_path, n=300, audio=True):
    rng = np.random.default_rng(1)
    motion = rng.normal(size=(n, 22, 3)).astype(np.float32)
    song = tmp_path / "song.wav"
    if audio:
        song.write_bytes(b"RIFF fake wav bytes " + bytes(range(256)))
    return Project(
        motion=motion, fps=30.0, skeleton=SMPL22,
        audio=AudioRef(str(song), file_sha256(song) if audio else None, 10.0),
        model=ModelRef("/models/mofusion-aist", "ab" * 32), seed=1234,
        settings={"sampler": "ddim", "steps": 50, "guidance": 2.5, "length": n, "candidates": 4,
                  "enforcement": "replace", "nested": {"a": [1, 2.5, None]}},
        pins=[pin for pin in (Pin("keyframe", 10, 11, list(range(22)), motion[10:11].copy()),
                              Pin("joints", 100, 160, [7, 8], motion[100:160, [7, 8]].copy()),
                              Pin("seed", 0, 40, list(range(22)), motion[:40].copy())) if pin.end <= n],
        candidates=[rng.normal(size=(n, 22, 3)).astype(np.float32) for _ in range(2)],
        history=[HistoryEntry(motion.copy(), {"steps": 50, "seed": 1}, 1700000000.5, "first roll")],
        text_prompt="a joyful spin", rig_offsets=rng.normal(size=(22, 3)))


def assert_same(a: Project, b: Project):
    assert np.array_equal(a.motion, b.motion) and a.motion.dtype == b.motion.dtype
    assert (a.fps, a.skeleton, a.seed, a.settings, a.text_prompt, a.id) == (b.fps, b.skeleton, b.seed, b.settings,
                                                                          b.text_prompt, b.id)
    assert a.audio == b.audio and a.model == b.model
    assert len(a.pins) == len(b.pins)
    for p, q in zip(a.pins, b.pins, strict=True):
        assert (p.kind, p.start, p.end, p.joints) == (q.kind, q.start, q.end, q.joints)
        assert np.array_equal(p.values, q.values)
    assert len(a.candidates) == len(b.candidates)
    assert all(np.array_equal(x, y) for x, y in zip(a.candidates, b.candidates, strict=True))
    assert [(h.settings, h.timestamp, h.note) for h in a.history] == [(h.settings, h.timestamp, h.note)
                                                                      for h in b.history]
    assert all(np.array_equal(x.motion, y.motion) for x, y in zip(a.history, b.history, strict=True))
    assert (a.rig_offsets is None) == (b.rig_offsets is None)
    if a.rig_offsets is not None:
        assert np.array_equal(a.rig_offsets, b.rig_offsets) and b.rig_offsets.dtype == np.float64


def rezip(path, out, replace: dict):
    with zipfile.ZipFile(path) as z:
        members = {n: z.read(n) for n in z.namelist()}
    members.update(replace)
    with zipfile.ZipFile(out, "w") as z:
        for n, data in members.items():
            if data is not None:
                z.writestr(n, data)
    return out


def test_round_trip_exact(tmp_path):
    p = make_project(tmp_path)
    path = save_project(p, tmp_path / "dance.mofusion")
    q = load_project(path)
    assert_same(p, q)
    assert q.missing_audio is None and q.schema_version == 1
    with zipfile.ZipFile(path) as z:
        assert sorted(z.namelist()) == ["arrays.npz", "project.json"]


def test_backup_keeps_previous_version(tmp_path):
    p = make_project(tmp_path)
    path = tmp_path / "dance.mofusion"
    save_project(p, path)
    assert not Path(str(path) + ".bak").exists()
    first = load_project(path)
    p.motion = p.motion + 1.0
    p.text_prompt = "second"
    save_project(p, path)
    assert_same(load_project(Path(str(path) + ".bak")), first)
    assert load_project(path).text_prompt == "second"


def test_crash_mid_write_leaves_original_intact(tmp_path, monkeypatch):
    p = make_project(tmp_path)
    path = tmp_path / "dance.mofusion"
    save_project(p, path)
    original = path.read_bytes()
    p.text_prompt = "changed"
    save_project(p, path)                       # now a .bak exists too
    backup = Path(str(path) + ".bak").read_bytes()
    current = path.read_bytes()
    seen = {}

    def crash(arrays):
        temps = [f for f in tmp_path.iterdir() if f.name.startswith(".dance.mofusion")]
        seen["partial"] = [f.stat().st_size for f in temps]
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(project_zip, "_arrays_blob", crash)
    p.text_prompt = "never saved"
    with pytest.raises(ProjectError, match="No space left"):
        save_project(p, path)
    assert seen["partial"] and seen["partial"][0] > 0          # the temp file was partly written
    assert path.read_bytes() == current and Path(str(path) + ".bak").read_bytes() == backup
    assert load_project(path).text_prompt == "changed"
    assert not [f for f in tmp_path.iterdir() if f.name.startswith(".")]
    assert original != current


def test_invalid_projects_are_refused_before_saving(tmp_path):
    p = make_project(tmp_path)
    p.pins[1] = Pin("joints", 290, 320, [7], np.zeros((30, 1, 3), np.float32))
    with pytest.raises(ProjectError, match="pin 2 covers frames 290-320 but the motion has 300 frames"):
        save_project(p, tmp_path / "x.mofusion")
    assert not (tmp_path / "x.mofusion").exists()


def test_damaged_files_get_named_errors(tmp_path):
    p = make_project(tmp_path)
    good = save_project(p, tmp_path / "good.mofusion")
    (tmp_path / "text.mofusion").write_text("hello")
    with pytest.raises(ProjectError, match="not a zip archive"):
        load_project(tmp_path / "text.mofusion")
    bad_json = rezip(good, tmp_path / "j.mofusion", {"project.json": b'{\n "format": 1,\n    x\n}'})
    with pytest.raises(ProjectError, match="project.json is not valid JSON: line 3 column 5"):
        load_project(bad_json)
    doc = json.loads(zipfile.ZipFile(good).read("project.json"))
    newer = rezip(good, tmp_path / "v.mofusion", {"project.json": json.dumps(dict(doc, schema_version=2)).encode()})
    with pytest.raises(ProjectError, match="newer MoFusion \\(schema 2\\)"):
        load_project(newer)
    # A missing array is named.
    buf = io.BytesIO()
    with np.load(io.BytesIO(zipfile.ZipFile(good).read("arrays.npz"))) as z:
        arrays = {k: z[k] for k in z.files if k != "candidate_1"}
    np.savez(buf, **arrays)
    lacking = rezip(good, tmp_path / "a.mofusion", {"arrays.npz": buf.getvalue()})
    with pytest.raises(ProjectError, match="arrays.npz lacks the array 'candidate_1' \\(candidate 2\\)"):
        load_project(lacking)
    # A pin outside the motion.
    doc2 = json.loads(json.dumps(doc))
    doc2["pins"][1]["frames"] = [290, 320]
    outside = rezip(good, tmp_path / "p.mofusion", {"project.json": json.dumps(doc2).encode()})
    with pytest.raises(ProjectError, match="pin 2 covers frames 290-320 but the motion has 300 frames"):
        load_project(outside)
    no_json = rezip(good, tmp_path / "n.mofusion", {"project.json": None})
    with pytest.raises(ProjectError, match="no project.json"):
        load_project(no_json)
    with pytest.raises(ProjectError, match="does not exist"):
        load_project(tmp_path / "absent.mofusion")


def test_the_rig_is_optional_and_checked(tmp_path):
    p = make_project(tmp_path, n=20)
    p.rig_offsets = None                            # a project of an older version, or without a rig
    assert load_project(save_project(p, tmp_path / "plain.mofusion")).rig_offsets is None
    p.rig_offsets = np.zeros((21, 3))
    with pytest.raises(ProjectError, match=r"the rig offsets have shape \(21, 3\); expected \(22, 3\)"):
        save_project(p, tmp_path / "bad.mofusion")
    p.rig_offsets = np.zeros((22, 3))
    good = save_project(p, tmp_path / "good.mofusion")
    with zipfile.ZipFile(good) as z:
        arrays = dict(np.load(io.BytesIO(z.read("arrays.npz"))))
    arrays["rig_offsets"] = np.zeros((22, 2))
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    wrong = rezip(good, tmp_path / "wrong.mofusion", {"arrays.npz": buf.getvalue()})
    with pytest.raises(ProjectError, match=r"cannot open wrong.mofusion: the rig offsets have shape \(22, 2\)"):
        load_project(wrong)


def test_missing_audio_opens_and_can_be_relocated(tmp_path):
    p = make_project(tmp_path)
    path = save_project(p, tmp_path / "dance.mofusion")
    song = Path(p.audio.path)
    moved = tmp_path / "elsewhere.wav"
    song.rename(moved)
    q = load_project(path)
    assert q.missing_audio == str(song)
    assert relocate_audio(q, moved) is True and q.missing_audio is None and q.audio.path == str(moved)
    other = tmp_path / "other.wav"
    other.write_bytes(b"a different song")
    with pytest.warns(AudioMismatchWarning, match="not the audio this project was made with"):
        assert relocate_audio(q, other) is False
    assert q.audio.sha256 == file_sha256(other)
    with pytest.raises(ProjectError, match="does not exist"):
        relocate_audio(q, tmp_path / "none.wav")


def test_audio_found_relative_to_a_moved_project(tmp_path):
    a = tmp_path / "a"
    a.mkdir()
    p = make_project(a)
    save_project(p, a / "dance.mofusion")
    b = tmp_path / "b"
    a.rename(b)                                   # the whole folder moved (another disk, another user)
    q = load_project(b / "dance.mofusion")
    assert q.missing_audio is None and Path(q.audio.path) == b / "song.wav"


# --- fuzzing: whatever the bytes, only ProjectError ---------------------------------------------

@pytest.fixture(scope="module")
def valid_bytes(tmp_path_factory):
    d = tmp_path_factory.mktemp("valid")
    p = make_project(d, n=20)
    p.pins = [Pin("keyframe", 2, 4, [0, 5], np.zeros((2, 2, 3), np.float32))]
    p.candidates = p.candidates[:1]
    path = save_project(p, d / "v.mofusion")
    with zipfile.ZipFile(path) as z:
        return path.read_bytes(), z.read("project.json"), z.read("arrays.npz")


def _load_bytes(folder: Path, data: bytes):
    f = folder / "fuzz.mofusion"
    f.write_bytes(data)
    try:
        load_project(f)
    except ProjectError:
        pass


def _zip_of(project_json: bytes, arrays: bytes) -> bytes:
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        z.writestr("project.json", project_json, compress_type=zipfile.ZIP_DEFLATED)
        z.writestr("arrays.npz", arrays)
    return buf.getvalue()


def _mutate(data: bytes, edits) -> bytes:
    b = bytearray(data)
    for pos, value, op in edits:
        if not b:
            break
        i = pos % len(b)
        if op == 0:
            b[i] = value
        elif op == 1:
            del b[i:i + value % 16 + 1]
        else:
            b[i:i] = bytes([value]) * (value % 8 + 1)
    return bytes(b)


edits = st.lists(st.tuples(st.integers(0, 1 << 30), st.integers(0, 255), st.integers(0, 2)), min_size=1, max_size=8)
FUZZ = settings(max_examples=120, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@FUZZ
@given(data=st.binary(max_size=3000))
def test_fuzz_random_bytes(tmp_path, data):
    _load_bytes(tmp_path, data)
    _load_bytes(tmp_path, b"PK\x03\x04" + data)


@FUZZ
@given(e=edits, cut=st.integers(0, 1 << 30))
def test_fuzz_mutated_archive(tmp_path, valid_bytes, e, cut):
    whole = valid_bytes[0]
    _load_bytes(tmp_path, _mutate(whole, e))
    _load_bytes(tmp_path, whole[: cut % len(whole)])


json_values = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=5),
                           lambda kids: st.lists(kids, max_size=3) | st.dictionaries(st.text(max_size=5), kids,
                                                                                     max_size=3), max_leaves=8)


@FUZZ
@given(e=edits, key=st.sampled_from(["fps", "skeleton", "motion", "pins", "candidates", "history", "audio",
                                     "model", "seed", "settings", "schema_version", "format", "text_prompt", "id"]),
       value=json_values, sub=st.integers(0, 5))
def test_fuzz_mutated_json_and_arrays(tmp_path, valid_bytes, e, key, value, sub):
    _, pj, arrays = valid_bytes
    _load_bytes(tmp_path, _zip_of(_mutate(pj, e), arrays))
    doc = json.loads(pj)
    doc[key] = value
    _load_bytes(tmp_path, _zip_of(json.dumps(doc).encode(), arrays))
    doc = json.loads(pj)
    target = [doc["pins"][0], doc["audio"], doc["history"][0], doc["skeleton"], doc["model"], doc][sub]
    target[sorted(target)[e[0][0] % len(target)]] = value      # replace one field of a nested object
    _load_bytes(tmp_path, _zip_of(json.dumps(doc).encode(), arrays))
    _load_bytes(tmp_path, _zip_of(pj, _mutate(arrays, e)))


# --- autosave -------------------------------------------------------------------------------------

def test_autosave_live_session_is_not_pending(tmp_path):
    store = AutosaveStore(tmp_path / "auto")
    p = make_project(tmp_path, n=30)
    store.write(p)
    assert store.pending() == []                  # our own session is alive
    assert AutosaveStore(tmp_path / "auto").pending() == []
    store.close(discard=False)                    # clean exit keeping the file: now offered back
    [entry] = AutosaveStore(tmp_path / "auto").pending()
    assert entry.id == p.id
    store2 = AutosaveStore(tmp_path / "auto")
    assert_same(store2.recover(p.id), p)
    store2.discard(p.id)
    assert store2.pending() == [] and not list((tmp_path / "auto").iterdir())


def test_autosave_stale_lock_of_dead_pid(tmp_path):
    store = AutosaveStore(tmp_path / "auto")
    p = make_project(tmp_path, n=30)
    store.write(p)
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait()
    (tmp_path / "auto" / f"{p.id}.lock").write_text(json.dumps({"pid": child.pid, "host": None}))
    assert [e.id for e in AutosaveStore(tmp_path / "auto").pending()] == [p.id]


CHILD = textwrap.dedent("""
    import os, sys
    import numpy as np
    from core.project import AutosaveStore, Project
    from core.skeleton import SMPL22
    folder = sys.argv[1]
    store = AutosaveStore(folder)
    project = Project(motion=np.zeros((60, 22, 3), np.float32), fps=30, skeleton=SMPL22, id="session1")
    i = 0
    while True:
        i += 1
        project.motion = np.full((60, 22, 3), i, np.float32)
        project.settings = {"counter": i}
        store.write(project)
        with open(os.path.join(folder, "progress.tmp"), "w") as f:
            f.write(str(i))
        os.replace(os.path.join(folder, "progress.tmp"), os.path.join(folder, "progress"))
""")


@pytest.mark.skipif(sys.platform == "win32", reason="SIGKILL is POSIX")
def test_sigkilled_session_is_recovered(tmp_path):
    folder = tmp_path / "auto"
    folder.mkdir()
    env = dict(os.environ, PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    child = subprocess.Popen([sys.executable, "-c", CHILD, str(folder)], cwd=REPO, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    progress = folder / "progress"
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if progress.exists() and int(progress.read_text() or 0) >= 5:
                break
            if child.poll() is not None:
                pytest.fail(f"the autosaving child died: {child.stderr.read().decode()}")
            time.sleep(0.02)
        else:
            pytest.fail("the child never autosaved")
        assert AutosaveStore(folder).pending() == []      # alive: not offered for recovery
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=10)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
        child.stderr.close()
    last = int(progress.read_text())
    store = AutosaveStore(folder)
    [entry] = store.pending()
    assert entry.id == "session1" and entry.pid == child.pid
    recovered = store.recover("session1")
    counter = recovered.settings["counter"]
    assert counter >= last
    assert np.all(recovered.motion == counter)


def test_atomic_saves_get_ordinary_file_permissions(tmp_path):
    """mkstemp's 0600 must not leak into saved files: new files follow the umask, replaced ones keep their mode."""
    import os
    import stat

    from core.io.atomic import atomic_write_text
    umask = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "new.txt", "a")
        assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o644
        os.chmod(tmp_path / "new.txt", 0o640)
        atomic_write_text(tmp_path / "new.txt", "b")
        assert stat.S_IMODE((tmp_path / "new.txt").stat().st_mode) == 0o640
    finally:
        os.umask(umask)
