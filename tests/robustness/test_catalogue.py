"""The catalogue of named bad inputs (``catalogue.py``, table in ``docs/bad_inputs.md``): each case is refused
with its format's error type, and the message names the file and the problem."""
from __future__ import annotations

import re

import catalogue as C
import pytest


def test_the_catalogue_is_large_and_its_names_unique():
    names = [c.name for c in C.CASES]
    assert len(names) >= 60
    assert len(set(names)) == len(names)


@pytest.mark.parametrize("case", C.CASES, ids=lambda c: c.name)
def test_bad_input_is_refused_by_name(case, tmp_path):
    folder = tmp_path / case.name
    folder.mkdir()
    call, names = case.build(folder)
    with pytest.raises(Exception) as info:
        call()
    e = info.value
    assert type(e).__name__ == case.error, f"{type(e).__name__}: {e}"
    message = str(e)
    assert re.search(case.pattern, message), message
    if names is not None:
        assert names in message, f"the message does not name {names!r}: {message}"


def test_the_table_in_docs_is_the_catalogue(tmp_path):
    """docs/bad_inputs.md is exactly what the cases produce now (python tests/robustness/catalogue.py)."""
    assert C.DOC.read_text() == C.render_all(tmp_path), \
        "docs/bad_inputs.md is out of date: run python tests/robustness/catalogue.py"
