"""The module contracts (CONTRIBUTING.md, docs/architecture.md): the engine and the exports stay Qt-free, and
the request's settings are declared by one class only."""
from __future__ import annotations

import ast
import pkgutil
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
