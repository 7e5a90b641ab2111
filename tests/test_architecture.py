"""The module contracts (CONTRIBUTING.md, docs/architecture.md): the engine and the exports stay Qt-free, the
request's settings are declared by one class only, and the controllers and the exports leave the views to follow
the model."""
from __future__ import annotations

import ast
import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import core

GUI_PACKAGES = ("PySide6", "pyqtgraph", "pyvista", "pyvistaqt", "sounddevice", "superqt", "vtk")


def _core_modules() -> list[str]:
    root = Path(core.__file__).parent
    return sorted(m.name for m in pkgutil.walk_packages([str(root)], prefix="core."))


def test_core_imports_no_gui_package():
    modules = _core_modules()
    assert "core.skeleton" in modules and len(modules) > 5
    code = (
        "import importlib, sys\n"
        f"for m in {modules!r}: importlib.import_module(m)\n"
        f"bad = sorted(p for p in {GUI_PACKAGES!r} if p in sys.modules)\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "", f"core pulled in GUI packages: {out.stdout.strip()}"


def _gui_packages_after_importing(modules: list[str]) -> str:
    code = ("import importlib, sys\n"
            f"for m in {modules!r}: importlib.import_module(m)\n"
            f"print(','.join(sorted(p for p in {GUI_PACKAGES!r} if p in sys.modules)))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip()


def test_the_exports_and_the_editing_helpers_import_no_qt():
    """``mofusion_gui/export.py`` writes files from the model: it reads the Qt-free display and project
    helpers of ``core.editing`` and drives the viewport it is handed, so it pulls in no GUI package itself."""
    assert _gui_packages_after_importing(["mofusion_gui.export", "core.editing.display", "core.project.mapping"]) == ""


ROOT = Path(__file__).resolve().parent.parent


def _restating_classes(root: Path, packages, fields: set[str], threshold: int = 5) -> dict[str, list[str]]:
    """``{"path:Class": [its fields that are RequestSettings' too]}`` for every class that declares
    ``threshold`` or more of ``fields`` as annotated class attributes (a dataclass restating the field list)."""
    out = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
            for node in ast.walk(tree):
                if isinstance(node, ast.ClassDef):
                    names = {s.target.id for s in node.body if isinstance(s, ast.AnnAssign)
                             and isinstance(s.target, ast.Name)}
                    if len(names & fields) >= threshold:
                        out[f"{path.relative_to(root)}:{node.name}"] = sorted(names & fields)
    return out


def test_only_request_settings_declares_the_request_fields():
    """The request's settings are declared once (``core.request_settings.RequestSettings``); the editor's
    settings, the sampler's request, the evaluation's and the dance checks' hold one instead of restating it."""
    from core.request_settings import RequestSettings
    fields = set(RequestSettings.field_names())
    found = _restating_classes(ROOT, ["core", "mofusion_gui", "bench", "scripts"], fields)
    assert found == {"core/request_settings.py:RequestSettings": sorted(fields)}, found


def test_a_restated_field_list_is_found(tmp_path):
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "a.py").write_text(
        "class Twin:\n    steps: int = 1\n    seed: int = 0\n    eta: float = 0\n    sampler: str = ''\n"
        "    candidates: int = 1\n\n"
        "class Holder:\n    settings: object = None\n    steps: int = 1\n")
    fields = {"steps", "seed", "eta", "sampler", "candidates", "rigid"}
    assert _restating_classes(tmp_path, ["pkg"], fields) == {"pkg/a.py:Twin": ["candidates", "eta", "sampler", "seed",
                                                                                "steps"]}


# A call that pushes an update into a view (the grep of issue 33). The views follow the model themselves
# (``watch``); the controllers and the exports change the model and nothing else.
VIEW_PUSH = re.compile(r"viewport\.set_|panel\.show_|timeline\.set_|indicators\.set_")
MAX_VIEW_PUSHES = 10


def view_pushes(root: Path) -> list[str]:
    """``path:line: text`` of every view push in the controllers and the exports."""
    files = sorted((root / "mofusion_gui" / "controllers").rglob("*.py")) + [root / "mofusion_gui" / "export.py"]
    return [f"{path.relative_to(root)}:{i}: {line.strip()}" for path in files
            for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if VIEW_PUSH.search(line)]


def test_the_controllers_and_the_exports_push_few_updates_into_views():
    """The viewport, the timeline, the attention panel, the status bar and the live panel follow the model's
    events; a controller or an export that set them itself would leave them out of step with it (issue 33: 22
    such calls before, at most 10 now)."""
    found = view_pushes(ROOT)
    assert len(found) <= MAX_VIEW_PUSHES, "views pushed into:\n" + "\n".join(found)
    # today the one left is a video export giving the camera back (the camera is the view's, not the model's)
    assert not [f for f in found if "/controllers/" in f], found


def test_a_view_push_is_found(tmp_path):
    (tmp_path / "mofusion_gui" / "controllers").mkdir(parents=True)
    (tmp_path / "mofusion_gui" / "controllers" / "c.py").write_text(
        "self.viewport.set_pose(p)\nself.model.set_pose(p)\nself.panel.show_message('info', '')\n")
    (tmp_path / "mofusion_gui" / "export.py").write_text("viewport.screenshot()\n")
    assert view_pushes(tmp_path) == ["mofusion_gui/controllers/c.py:1: self.viewport.set_pose(p)",
                                     "mofusion_gui/controllers/c.py:3: self.panel.show_message('info', '')"]


CLOCK_STEP = re.compile(r"\b(model|md)\.(set_playhead\(|set_live_frame\(|current_frame\s*=[^=])")


def test_only_the_display_controller_steps_the_clock():
    """One clock: playback, a live take and a video export step the model's playhead through the display
    controller (a video export is handed its ``seek_frame``); no other module of the GUI moves it."""
    found = [f"{path.relative_to(ROOT)}:{i}: {line.strip()}"
             for path in sorted((ROOT / "mofusion_gui").rglob("*.py"))
             if path.relative_to(ROOT).as_posix() != "mofusion_gui/controllers/display.py"
             for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1) if CLOCK_STEP.search(line)]
    assert not found, "the clock stepped outside the display controller:\n" + "\n".join(found)
