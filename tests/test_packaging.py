"""A wheel carries the bundled demo model and song, and the installed package finds them (no source checkout)."""
from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_wheel_ships_assets_and_installed_package_finds_them(tmp_path):
    build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "--no-build-isolation",
                            "-w", str(tmp_path / "dist"), str(ROOT)], capture_output=True, text=True, timeout=300)
    assert build.returncode == 0, build.stderr[-2000:]
    wheel = next((tmp_path / "dist").glob("mofusion_studio-*.whl"))
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("core/_assets/demo_model/model.safetensors", "core/_assets/demo_model/config.json",
                   "core/_assets/demo_model/MODEL_CARD.md", "core/_assets/demo_model/inbetweener.safetensors",
                   "core/_assets/demo_model/inbetweener.json", "core/pipeline.py", "mofusion_gui/app.py",
                   "core/_assets/demo_song/LICENSE.sectoid.txt"):
        assert needed in names, f"{needed} missing from the wheel"
    assert any(n.startswith("core/_assets/demo_song/") and n.endswith(".ogg") for n in names)
    site = tmp_path / "site"
    inst = subprocess.run([sys.executable, "-m", "pip", "install", "-q", "--no-deps", "--target", str(site), str(wheel)],
                          capture_output=True, text=True, timeout=300)
    assert inst.returncode == 0, inst.stderr[-2000:]
    probe = ("import core.paths, core.pipeline as p; print(core.paths.assets_dir()); "
             "print(p.demo_checkpoint().is_dir(), p.demo_song().exists()); "
             "from core.io.inbetweener_file import has_inbetweener; print(has_inbetweener(p.demo_checkpoint()))")
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=120,
                         cwd=tmp_path, env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr[-2000:]
    where, found, inbetweener = out.stdout.strip().splitlines()
    assert Path(where) == site / "core" / "_assets"
    assert found == "True True" and inbetweener == "True"     # the installed model joins keys with its in-betweener
