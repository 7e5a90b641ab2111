"""Reading a small untrusted file: a regular file opened without blocking, and JSON whose every failure names
the file. Below :mod:`core.io` (whose bounded archive readers build on these) so that :mod:`core.features` can
read a beat file without reaching up into the file layer.

Every function takes ``fail``, a function from a message to the caller's own exception type.
"""
from __future__ import annotations

import json
import os
from collections.abc import Callable

from core.limits import SMALL_FILE_BYTES, check_regular, fmt_bytes

Fail = Callable[[str], Exception]


# --- regular files -----------------------------------------------------------------------------------------
def open_regular(path: str | os.PathLike, what: str, fail: Fail, limit: int | None = None):
    """``open(path, "rb")`` of a regular file (at most ``limit`` bytes), checked on the opened descriptor.

    The path is opened without blocking (``O_NONBLOCK``: a FIFO would otherwise wait for a writer forever)
    and refused unless it is a regular file, naming what it is (a folder, a named pipe, ``/dev/zero``).
    """
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0)
                     | getattr(os, "O_BINARY", 0))
    except FileNotFoundError:
        raise fail(f"{what} does not exist") from None
    except IsADirectoryError:
        raise fail(f"{what} is a folder, not a regular file") from None
    except OSError as e:
        raise fail(f"cannot read {what}: {e.strerror or e}") from None
    try:
        st = check_regular(os.fstat(fd), what, fail)
        if limit is not None and st.st_size > limit:
            raise fail(f"{what} is {fmt_bytes(st.st_size)}; the limit is {fmt_bytes(limit)}")
        if hasattr(os, "set_blocking"):
            os.set_blocking(fd, True)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


# --- JSON --------------------------------------------------------------------------------------------------
def parse_json(data: bytes | str, what: str, fail: Fail):
    """``json.loads`` whose every failure (bad UTF-8, bad syntax, a 5000-digit number, nesting deeper than
    the parser's stack) becomes ``fail`` naming ``what``."""
    try:
        text = data.decode("utf-8") if isinstance(data, (bytes, bytearray)) else data
    except UnicodeDecodeError:
        raise fail(f"{what} is not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as e:
        raise fail(f"{what} is not valid JSON: line {e.lineno} column {e.colno} ({e.msg})") from None
    except RecursionError:
        raise fail(f"{what} is nested too deeply to be read") from None
    except ValueError as e:     # e.g. an integer of more digits than Python converts
        raise fail(f"{what} is not valid JSON ({short_reason(e)})") from None


def read_json(path: str | os.PathLike, what: str, fail: Fail, limit: int = SMALL_FILE_BYTES):
    """A JSON file of at most ``limit`` bytes (checked before reading), parsed by :func:`parse_json`."""
    try:
        with open_regular(path, what, fail, limit) as f:
            data = f.read(limit + 1)
    except OSError as e:
        raise fail(f"cannot read {what}: {e.strerror or e}") from None
    if len(data) > limit:       # it grew since the check
        raise fail(f"{what} is larger than {fmt_bytes(limit)}")
    return parse_json(data, what, fail)


def short_reason(e: BaseException) -> str:
    """The first line of an exception's message (at most 160 characters), or its type's name."""
    text = str(e).strip().splitlines()[0] if str(e).strip() else type(e).__name__
    return text[:160]
