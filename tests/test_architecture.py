"""The module contracts (CONTRIBUTING.md, docs/architecture.md): the engine and the exports stay Qt-free."""
from __future__ import annotations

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
    assert _gui_packages_after_importing(["mofusion_gui.export", "core.editing.display", "core.editing.project"]) == ""

