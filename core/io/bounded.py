"""Bounded readers for untrusted archives and arrays: zip directories and ``.npy`` headers are checked
against :mod:`core.limits` before anything they declare is allocated.

* :func:`read_npy_file` reads one ``.npy`` file: header size, dtype (numbers only, never objects), shape and
  the byte count against the file's real size, then exactly that many bytes.
* :class:`BoundedZip` opens a zip archive (a path or bytes) after reading its end-of-directory record
  itself: member count and directory size are refused above the limits before :mod:`zipfile` parses
  anything. Members must be stored or deflated (never bzip2/lzma, whose decoders cannot be bounded, nor
  encrypted), their declared sizes are checked, and a member far larger than its compressed bytes (a zip
  bomb, or just zeros) is streamed once to verify its checksum and, for arrays, that every value is finite,
  before its memory is allocated. So a refusal never costs much more than the archive's own size.

Every function takes ``fail``, a function from a message to the caller's own exception type.
"""
from __future__ import annotations

import io
import os
import struct
import zipfile
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from core.limits import (
    ARRAY_BYTES,
    NPY_HEADER_BYTES,
    ZIP_DIRECTORY_BYTES,
    ZIP_MEMBERS,
    ZIP_TOTAL_BYTES,
    array_bytes,
    fmt_bytes,
)
from core.regular_files import Fail, open_regular, short_reason

_CHUNK = 1 << 20                       # 1 MiB: the most a verification pass holds at once
# a member whose declared size exceeds twice its compressed size plus this is streamed (verified) first
_RATIO_SLACK = 16 << 20
_DAMAGE = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError, ValueError, RuntimeError,
           NotImplementedError, KeyError, struct.error, OverflowError)


# --- .npy ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class NpyHeader:
    shape: tuple[int, ...]
    dtype: np.dtype
    fortran: bool
    offset: int          # bytes before the data
    nbytes: int          # bytes of data the header declares


def read_npy_header(f, what: str, fail: Fail, kinds: str = "biuf", max_bytes: int = ARRAY_BYTES) -> NpyHeader:
    """Parse a ``.npy`` header from the file object ``f`` (positioned at its start); check it.

    ``kinds`` lists the dtype kinds accepted (``"biuf"``: bool and numbers; add ``"U"`` for text).
    """
    try:
        version = np.lib.format.read_magic(f)
        if version not in ((1, 0), (2, 0)):
            version_error = fail(f"{what} is a .npy array of an unsupported version {version[0]}.{version[1]}")
        else:
            version_error = None
            read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
            shape, fortran, dtype = read(f, max_header_size=NPY_HEADER_BYTES)
    except Exception as e:  # noqa: BLE001 - numpy's header parser (ast, tokenize) raises many types
        if isinstance(e, OSError):
            raise
        raise fail(f"{what} is not a readable .npy array (its header is damaged: {short_reason(e)})") from None
    if version_error is not None:
        raise version_error
    if dtype.hasobject or dtype.kind not in kinds or dtype.fields is not None or dtype.shape != () \
            or dtype.itemsize == 0:
        raise fail(f"{what} holds {dtype}, not {'numbers' if 'U' not in kinds else 'numbers or text'}")
    if not all(isinstance(d, int) and d >= 0 for d in shape):
        raise fail(f"{what} declares an invalid shape {shape!r}")
    nbytes = array_bytes(shape, dtype.itemsize)
    if nbytes > max_bytes:
        raise fail(f"{what} declares shape {shape} of {dtype} ({fmt_bytes(nbytes)}); the limit is "
                   f"{fmt_bytes(max_bytes)}")
    return NpyHeader(tuple(shape), dtype, bool(fortran), f.tell(), nbytes)


def _finish(buf: np.ndarray, h: NpyHeader) -> np.ndarray:
    # as numpy does: Fortran-ordered data is the transpose of the C-ordered reversed shape
    return buf.reshape(h.shape[::-1]).T if h.fortran else buf.reshape(h.shape)


def read_npy_file(path: str | os.PathLike, what: str, fail: Fail, kinds: str = "biuf",
                  max_bytes: int = ARRAY_BYTES, check: Callable[[NpyHeader], None] | None = None) -> np.ndarray:
    """Read a ``.npy`` file whose header must agree with its size; ``check(header)`` may refuse the declared
    shape before the data is read. Never unpickles."""
    f = open_regular(path, what, fail)
    size = os.fstat(f.fileno()).st_size
    with f:
        h = read_npy_header(f, what, fail, kinds, max_bytes)
        if h.offset + h.nbytes != size:
            raise fail(f"{what} is damaged or truncated: its header declares {h.shape} {h.dtype} "
                       f"({h.nbytes} bytes) but {size - h.offset} bytes follow it")
        if check is not None:
            check(h)
        buf = np.empty(h.nbytes // h.dtype.itemsize, dtype=h.dtype)
        try:
            got = f.readinto(memoryview(buf).cast("B")) if h.nbytes else 0
        except OSError as e:
            raise fail(f"cannot read {what}: {e.strerror or e}") from None
        if got != h.nbytes:
            raise fail(f"{what} is truncated ({got} of {h.nbytes} data bytes)")
    return _finish(buf, h)


# --- zip -----------------------------------------------------------------------------------------------------
def _end_record(data: bytes, size: int, read_at: Callable[[int, int], bytes]) -> tuple[int, int]:
    """(member count, directory size) from the end-of-central-directory record (zip64 when flagged)."""
    pos = data.rfind(b"PK\x05\x06")
    if pos < 0 or len(data) - pos < 22:
        raise zipfile.BadZipFile("no zip directory")
    _, _, _, count, cd_size, _, _ = struct.unpack("<HHHHIIH", data[pos + 4:pos + 22])
    if count == 0xFFFF or cd_size == 0xFFFFFFFF:
        loc = data[pos - 20:pos] if pos >= 20 else b""
        if len(loc) == 20 and loc[:4] == b"PK\x06\x07":
            (z64_at,) = struct.unpack("<Q", loc[8:16])
            rec = read_at(z64_at, 56) if z64_at <= size - 56 else b""
            if len(rec) == 56 and rec[:4] == b"PK\x06\x06":
                count, cd_size = struct.unpack("<QQ", rec[32:48])
    return count, cd_size


class BoundedZip:
    """A zip archive whose directory and members are checked against the limits before they are read."""

    def __init__(self, source, what: str, fail: Fail, max_total: int = ZIP_TOTAL_BYTES):
        """``source``: a path, bytes, or an open binary file (e.g. a :class:`_Window`) that is closed with
        this object."""
        self.what, self.fail = what, fail
        if isinstance(source, (bytes, bytearray)):
            self._fileobj = io.BytesIO(source)
        elif hasattr(source, "read"):
            self._fileobj = source
        else:
            self._fileobj = None
        try:
            if self._fileobj is None:
                fh = open_regular(source, what, fail)
                self._path = os.fspath(source)
            else:
                fh = self._fileobj
            self._fh = fh
            fh.seek(0, 2)
            size = fh.tell()
            tail_at = max(0, size - (22 + 65535))
            fh.seek(tail_at)
            tail = fh.read()

            def read_at(at, n):
                fh.seek(at)
                return fh.read(n)

            count, cd_size = _end_record(tail, size, read_at)
        except OSError as e:
            self._close_fh()
            raise fail(f"cannot read {what}: {e.strerror or e}") from None
        except (zipfile.BadZipFile, struct.error):
            self._close_fh()
            raise fail(f"{what} is not a zip archive (or its end is cut off)") from None
        if count > ZIP_MEMBERS:
            self._close_fh()
            raise fail(f"{what} declares {count:,} members; the limit is {ZIP_MEMBERS:,}")
        if cd_size > ZIP_DIRECTORY_BYTES or cd_size > size:
            self._close_fh()
            raise fail(f"{what} declares a directory of {fmt_bytes(cd_size)}; the limit is "
                       f"{fmt_bytes(min(ZIP_DIRECTORY_BYTES, size))}")
        try:
            fh.seek(0)
            self.zip = zipfile.ZipFile(fh)
        except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, ValueError, OSError, struct.error,
                OverflowError, UnicodeDecodeError, NotImplementedError) as e:
            self._close_fh()
            raise fail(f"{what} is a damaged zip archive ({short_reason(e)})") from None
        self.size = size
        infos = self.zip.infolist()
        if len(infos) > ZIP_MEMBERS:
            self.close()
            raise fail(f"{what} holds {len(infos):,} members; the limit is {ZIP_MEMBERS:,}")
        total = sum(i.file_size for i in infos)
        if total > max_total:
            self.close()
            raise fail(f"{what} declares {fmt_bytes(total)} of uncompressed data; the limit is "
                       f"{fmt_bytes(max_total)}")
        self._infos = {i.filename: i for i in infos}

    def _close_fh(self) -> None:
        fh = self._fileobj if self._fileobj is not None else getattr(self, "_fh", None)
        if fh is not None:
            fh.close()

    def close(self) -> None:
        self.zip.close()
        self._close_fh()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def names(self) -> list[str]:
        return list(self._infos)

    def info(self, name: str, label: str, limit: int) -> zipfile.ZipInfo:
        """The member ``name`` after checking its method, encryption and declared size against ``limit``."""
        i = self._infos.get(name)
        if i is None:
            raise self.fail(f"{self.what} lacks {label}")
        if i.flag_bits & 0x1:
            raise self.fail(f"{label} in {self.what} is encrypted")
        if i.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise self.fail(f"{label} in {self.what} uses zip compression method {i.compress_type}; only "
                            "stored and deflated members are read")
        if i.file_size > limit:
            raise self.fail(f"{label} in {self.what} declares {fmt_bytes(i.file_size)}; the limit is "
                            f"{fmt_bytes(limit)}")
        return i

    def _suspicious(self, i: zipfile.ZipInfo) -> bool:
        return i.file_size > 2 * i.compress_size + _RATIO_SLACK

    def _open(self, i: zipfile.ZipInfo, label: str):
        try:
            return self.zip.open(i)
        except _DAMAGE as e:
            raise self.fail(f"{label} in {self.what} is damaged ({short_reason(e)})") from None

    def _stream(self, i: zipfile.ZipInfo, label: str, skip: int = 0, check=None) -> None:
        """Decompress the member once in bounded chunks (the CRC is checked at its end), discarding it."""
        with self._open(i, label) as f:
            try:
                if skip:
                    f.read(skip)
                left = i.file_size - skip
                while left > 0:
                    chunk = f.read(min(_CHUNK, left))
                    if not chunk:
                        raise self.fail(f"{label} in {self.what} is truncated")
                    if check is not None:
                        check(chunk)
                    left -= len(chunk)
                f.read(1)                   # reach the end, where zipfile checks the CRC
            except _DAMAGE as e:
                raise self.fail(f"{label} in {self.what} is damaged ({short_reason(e)})") from None

    def read_bytes(self, name: str, label: str, limit: int) -> bytes:
        """A member's bytes; a member far larger than its compressed size is verified before it is held."""
        i = self.info(name, label, limit)
        if self._suspicious(i):
            self._stream(i, label)
        with self._open(i, label) as f:
            try:
                data = f.read(i.file_size)
                f.read(1)
            except _DAMAGE as e:
                raise self.fail(f"{label} in {self.what} is damaged ({short_reason(e)})") from None
        if len(data) != i.file_size:
            raise self.fail(f"{label} in {self.what} is truncated ({len(data)} of {i.file_size} bytes)")
        return data

    def npy_header(self, name: str, label: str, kinds: str = "biuf", max_bytes: int = ARRAY_BYTES) -> NpyHeader:
        """The header of the ``.npy`` member ``name`` (read alone), consistent with its declared size."""
        i = self.info(name, label, max_bytes + NPY_HEADER_BYTES + 16)
        with self._open(i, label) as f:
            try:
                head = f.read(min(i.file_size, NPY_HEADER_BYTES + 16))
            except _DAMAGE as e:
                raise self.fail(f"{label} in {self.what} is damaged ({short_reason(e)})") from None
        h = read_npy_header(io.BytesIO(head), f"{label} in {self.what}", self.fail, kinds, max_bytes)
        if h.offset + h.nbytes != i.file_size:
            raise self.fail(f"{label} in {self.what} is damaged: its header declares {h.shape} {h.dtype} "
                            f"({h.nbytes} bytes) but the member holds {i.file_size - h.offset}")
        return h

    def verify_npy(self, name: str, label: str, h: NpyHeader) -> None:
        """Stream the array member once (bounded chunks): its CRC, and every float value finite."""
        if h.nbytes:
            self._stream(self._infos[name], label, skip=h.offset, check=_finite_check(h, self, label))

    def read_npy(self, name: str, label: str, h: NpyHeader, verify: bool | None = None) -> np.ndarray:
        """The array of member ``name`` whose header ``h`` was checked. ``verify`` (default: when the member
        is far larger than its compressed size) runs :meth:`verify_npy` first, so a damaged member is
        refused before its memory is allocated."""
        i = self._infos[name]
        if verify is None:
            verify = self._suspicious(i)
        if verify:
            self.verify_npy(name, label, h)
        buf = np.empty(h.nbytes // h.dtype.itemsize, dtype=h.dtype)
        view = memoryview(buf).cast("B")
        got = 0
        with self._open(i, label) as f:
            try:
                f.read(h.offset)
                while got < h.nbytes:
                    chunk = f.read(min(_CHUNK, h.nbytes - got))
                    if not chunk:
                        break
                    view[got:got + len(chunk)] = chunk
                    got += len(chunk)
                f.read(1)
            except _DAMAGE as e:
                raise self.fail(f"{label} in {self.what} is damaged ({short_reason(e)})") from None
        if got != h.nbytes:
            raise self.fail(f"{label} in {self.what} is truncated ({got} of {h.nbytes} data bytes)")
        return _finish(buf, h)

    def member_source(self, name: str, label: str, limit: int):
        """A nested archive's source without copying a stored member: a read-only window onto this
        archive's file; a deflated member (not far larger than its compressed size) as bytes."""
        i = self.info(name, label, limit)
        if i.compress_type == zipfile.ZIP_STORED and self._fileobj is None:
            try:
                self._fh.seek(i.header_offset)
                local = self._fh.read(30)
                if len(local) < 30 or local[:4] != b"PK\x03\x04":
                    raise zipfile.BadZipFile("bad local header")
                n, m = struct.unpack("<HH", local[26:30])
            except (OSError, zipfile.BadZipFile, struct.error):
                raise self.fail(f"{label} in {self.what} is damaged (its local header is wrong)") from None
            start = i.header_offset + 30 + n + m
            if start + i.file_size > self.size or i.compress_size != i.file_size:
                raise self.fail(f"{label} in {self.what} is damaged (it overruns the archive)")
            return _Window(self._path, start, i.file_size)
        if self._suspicious(i):
            raise self.fail(f"{label} in {self.what} is compressed {i.file_size / max(i.compress_size, 1):.0f}-fold "
                            f"({fmt_bytes(i.compress_size)} declaring {fmt_bytes(i.file_size)}): refused as a "
                            "possible zip bomb (MoFusion stores it uncompressed)")
        return self.read_bytes(name, label, limit)

    def needs_verification(self, names) -> bool:
        """True when the members ``names`` together declare far more than the archive's size: reading them
        without a verification pass could hold much more memory than the file before a refusal."""
        declared = sum(self._infos[n].file_size for n in names if n in self._infos)
        return declared > 2 * self.size + _RATIO_SLACK


def _finite_check(h: NpyHeader, z: BoundedZip, label: str):
    """A chunk checker: every float value finite (chunks arrive whole items at a time, see ``_CHUNK``)."""
    if h.dtype.kind != "f":
        return None
    item = h.dtype.itemsize
    rest = bytearray()

    def check(chunk: bytes) -> None:
        nonlocal rest
        data = bytes(rest) + chunk if rest else chunk
        usable = len(data) - len(data) % item
        rest = bytearray(data[usable:])
        if not np.isfinite(np.frombuffer(data[:usable], dtype=h.dtype)).all():
            raise z.fail(f"{label} in {z.what} contains NaN or infinite values")

    return check


class _Window(io.RawIOBase):
    """Bytes ``start .. start + size`` of a file, as a read-only seekable file of its own."""

    def __init__(self, path: str, start: int, size: int):
        super().__init__()
        self._f = open(path, "rb")
        self._start, self._size, self._pos = start, size, 0

    def readable(self) -> bool:
        return True

    def seekable(self) -> bool:
        return True

    def tell(self) -> int:
        return self._pos

    def seek(self, offset: int, whence: int = 0) -> int:
        base = {0: 0, 1: self._pos, 2: self._size}[whence]
        self._pos = max(0, base + offset)
        return self._pos

    def readinto(self, b) -> int:
        n = max(0, min(len(b), self._size - self._pos))
        if n == 0:
            return 0
        self._f.seek(self._start + self._pos)
        got = self._f.readinto(memoryview(b)[:n])
        self._pos += got
        return got

    def close(self) -> None:
        if not self.closed:
            self._f.close()
        super().close()
