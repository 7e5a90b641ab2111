"""core.lazy.lazy_exports: a package's names are imported from their submodules when first read."""
import sys

import pytest

from core.lazy import lazy_exports


def test_names_load_on_first_read_and_unknown_names_are_refused(tmp_path, monkeypatch):
    pkg = tmp_path / "lazypkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("from core.lazy import lazy_exports\n"
                                     "__getattr__, __dir__, __all__ = lazy_exports(__name__, {'heavy': ('VALUE',)})\n")
    (pkg / "heavy.py").write_text("VALUE = 42\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    try:
        import lazypkg

        assert lazypkg.__all__ == ["VALUE"] and "VALUE" in dir(lazypkg)
        assert "lazypkg.heavy" not in sys.modules
        assert lazypkg.VALUE == 42 and "lazypkg.heavy" in sys.modules
        assert vars(lazypkg)["VALUE"] == 42               # kept: later reads do not go through __getattr__
        with pytest.raises(AttributeError, match="module 'lazypkg' has no attribute 'OTHER'"):
            _ = lazypkg.OTHER
    finally:
        sys.modules.pop("lazypkg", None)
        sys.modules.pop("lazypkg.heavy", None)


def test_all_lists_every_declared_name_sorted():
    _, _, names = lazy_exports("somewhere", {"b": ("Z", "A"), "a": ("M",)})
    assert names == ["A", "M", "Z"]
