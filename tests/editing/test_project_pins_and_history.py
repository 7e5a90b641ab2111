"""Project files keep each pin's joint group in the pin and the editor's one HistoryEntry; files written when
the groups travelled in ``settings["pin_groups"]`` still open with their groups."""
from __future__ import annotations

import json
import zipfile

import numpy as np

from core import project as project_io
from core.editing import history
from core.editing.pins import Pin
from core.skeleton import SMPL22


def a_project(n=30) -> project_io.Project:
    m = np.random.default_rng(0).normal(size=(n, SMPL22.n_joints, 3)).astype(np.float32)
    arms = list(SMPL22.joint_group("arms"))
    return project_io.Project(
        motion=m, fps=30.0, skeleton=SMPL22, seed=3, settings={"steps": 4},
        pins=[Pin("keyframe", 5, 6, list(range(SMPL22.n_joints)), m[5:6]),
              Pin("joints", 10, 20, arms, m[10:20][:, arms], "arms")],
        history=[history.HistoryEntry(m, {"seed": 3}, 1.7e9, "Generate (seed 3)", seed=3)])


def test_the_group_is_written_in_each_pin_and_read_back(tmp_path):
    path = project_io.save_project(a_project(), tmp_path / "p.mofusion")
    with zipfile.ZipFile(path) as z:
        doc = json.loads(z.read("project.json"))
    assert [p["group"] for p in doc["pins"]] == ["", "arms"] and "pin_groups" not in doc["settings"]
    back = project_io.load_project(path)
    assert [p.group for p in back.pins] == ["", "arms"]
    assert project_io.HistoryEntry is history.HistoryEntry          # one type for the editor and the file
    assert back.history[0].label == "Generate (seed 3)" and back.history[0].settings == {"seed": 3}


def test_an_old_file_with_the_groups_in_its_settings_opens_with_them(tmp_path):
    path = project_io.save_project(a_project(), tmp_path / "p.mofusion")
    old = tmp_path / "old.mofusion"
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(old, "w") as dst:
        for item in src.infolist():
            data = src.read(item)
            if item.filename == "project.json":
                doc = json.loads(data)
                for p in doc["pins"]:
                    del p["group"]                    # the old layout: no group in the pin...
                doc["settings"]["pin_groups"] = ["", "arms"]   # ...but a list of them in the settings
                data = json.dumps(doc).encode()
            dst.writestr(item, data)
    back = project_io.load_project(old)
    assert [p.group for p in back.pins] == ["", "arms"]
    assert back.settings == {"steps": 4}              # the old list is not carried into the new file
