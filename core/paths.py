"""Where things live: the shared real-data folder and the bundled assets (source checkout or wheel)."""
from __future__ import annotations

import os
from pathlib import Path

_PKG_DIR = Path(__file__).resolve().parent


def data_root() -> Path:
    """Real data for tests and training: ``$MOFUSION_DATA`` or ``../shared/data`` beside the checkout."""
    env = os.environ.get("MOFUSION_DATA")
    if env:
        return Path(env)
    return _PKG_DIR.parent.parent / "shared" / "data"


def assets_dir() -> Path:
    """Bundled assets: ``assets/`` of a source checkout, or ``core/_assets`` inside an installed wheel."""
    for candidate in (_PKG_DIR.parent / "assets", _PKG_DIR / "_assets"):
        if (candidate / "demo").is_dir() or candidate.is_dir():
            return candidate
    raise FileNotFoundError("the bundled assets folder is missing: reinstall MoFusion Studio")


def demo_checkpoint() -> Path:
    """The bundled demo model's checkpoint folder."""
    return assets_dir() / "demo_model"


def demo_song() -> Path:
    """The bundled demo song excerpt."""
    songs = sorted((assets_dir() / "demo_song").glob("*.ogg"))
    if not songs:
        raise FileNotFoundError(f"the bundled demo song is missing from {assets_dir() / 'demo_song'}")
    return songs[0]
