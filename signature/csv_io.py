"""Vectorised numeric CSV tables (trajectory and signature files), via pyarrow's C++ CSV engine.

Why pyarrow: it is already installed as a dependency of ``rerun-sdk`` (no new package), parses
and formats float64 in C++ with shortest round-trip text (``repr``-exact), multi-threaded, at
about 10⁷ cells/s; it holds each column as one float64 buffer (8 bytes per cell, about 40 bytes
per 5-column sample, versus ~200 for Python floats). ``numpy.loadtxt`` cannot read empty cells
(lost samples) without a per-cell Python converter, and formatting with ``numpy.char.mod`` runs
in Python per cell; pandas is not installed. bench/bench_io.py measures it (bench/results/io.md).

Reading rules (docs/formats.md): the header comes first (a UTF-8 byte-order mark is accepted);
every column is numeric; an empty cell or ``nan`` is NaN; Python-only spellings such as ``1_0``
(which ``float()`` reads as 10), ``0x10`` or complex numbers are refused. Errors are one line,
name the file and (where pyarrow reports it) the line, and never quote the file's content.

A file of at most :data:`trajsig.signature.csv_plain.MAX_BYTES` in the plain form this project
writes is parsed without importing pyarrow (:mod:`trajsig.signature.csv_plain`: same bits);
any other file, and every error, goes through pyarrow.
"""

from __future__ import annotations

import csv
import io
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
from trajsig.signature import csv_plain
from trajsig.signature.csv_format import float_rows_csv_parts
from trajsig.signature.errors import FileFormatError
from trajsig.signature.limits import check_samples, max_bytes, regular_file

from trajsig._fileio import atomic_write_bytes

HEADER_MAX_BYTES = 64 * 1024
"""The header line must fit in this many bytes."""
_BLOCK = 1 << 24  # pyarrow block: the longest line it accepts (16 MiB)
_THREADED_BYTES = 2 * _BLOCK
"""Larger files are parsed by pyarrow on all cores (blocks of :data:`_BLOCK` side by side)."""
_PARALLEL_ROWS = 100_000  # rows per formatting thread, at least


def _header(path: Path, raw: bytes) -> tuple[list[str], list[str]]:
    """(raw names as pyarrow sees them, stripped names) of the first non-empty line."""
    text = raw.decode("utf-8-sig", errors="strict")
    for line in text.splitlines():
        if line.strip():
            raw_names = next(csv.reader([line]))
            return raw_names, [h.strip() for h in raw_names]
    raise FileFormatError(f"{path}: empty file")


def read_numeric_csv(path: str | os.PathLike[str], required: Sequence[str],
                     what: str = "file") -> dict[str, np.ndarray]:
    """Read a numeric CSV with a header into ``{column: (N,) float64}`` (C-contiguous).

    Raises :class:`FileFormatError` for a missing or non-regular file (a FIFO or ``/dev/zero``
    is refused before reading), a file over the byte limit, a missing header or required
    column, duplicate names, ragged rows, non-numeric cells, or more than the sample limit.
    """
    p = regular_file(path, what)
    size = p.stat().st_size
    if size > max_bytes():
        raise FileFormatError(f"{p}: {size} bytes exceed the input limit of {max_bytes()} (set "
                              f"TRAJSIG_MAX_BYTES to raise it; see docs/safety.md)")
    small = size <= csv_plain.MAX_BYTES and "pyarrow.csv" not in sys.modules
    try:
        with open(p, "rb") as fh:
            data = fh.read(size + 1 if small else HEADER_MAX_BYTES + 1)
    except OSError as e:
        raise FileFormatError(f"{p}: cannot read: {e.strerror}") from None
    head = data[:HEADER_MAX_BYTES + 1]
    first = head.lstrip(b"\r\n\xef\xbb\xbf")
    if len(head) > HEADER_MAX_BYTES and b"\n" not in first[:HEADER_MAX_BYTES]:
        raise FileFormatError(f"{p}: the header line is longer than {HEADER_MAX_BYTES} bytes")
    try:
        raw_names, names = _header(p, head[:HEADER_MAX_BYTES] if len(head) > HEADER_MAX_BYTES else head)
    except UnicodeDecodeError:
        raise FileFormatError(f"{p}: not a UTF-8 text {what}") from None
    except csv.Error:
        raise FileFormatError(f"{p}: malformed header line") from None
    missing = [c for c in required if c not in names]
    if missing:
        raise FileFormatError(f"{p}: header lacks column(s) {','.join(missing)} "
                              f"(expected a header line starting {','.join(required)})")
    if len(set(names)) != len(names) or len(set(raw_names)) != len(raw_names):
        raise FileFormatError(f"{p}: duplicate column names in header")
    cells = csv_plain.parse_plain_table(data, raw_names) if small and len(data) == size else None
    if cells is None:
        return _read_with_arrow(p, raw_names, names, what)
    check_samples(len(cells), str(p))
    return {name: np.ascontiguousarray(cells[:, k]) for k, name in enumerate(names)}


def _read_with_arrow(p: Path, raw_names: Sequence[str], names: Sequence[str],
                     what: str) -> dict[str, np.ndarray]:
    """:func:`read_numeric_csv`'s table by pyarrow's parser (any file; its errors as one line).

    A file of more than :data:`_THREADED_BYTES` is parsed on all cores; pyarrow's messages then
    lack the row number, so a file it refuses is parsed again on one thread for the message."""
    import pyarrow as pa

    try:
        threads = p.stat().st_size > _THREADED_BYTES
        try:
            table = _arrow_table(p, raw_names, threads=threads)
        except pa.ArrowInvalid:
            if not threads:
                raise
            table = _arrow_table(p, raw_names, threads=False)
    except pa.ArrowInvalid as e:
        raise FileFormatError(_arrow_message(p, str(e), names)) from None
    except pa.ArrowMemoryError:
        raise FileFormatError(f"{p}: not enough memory to read it") from None
    except (pa.ArrowException, OSError) as e:
        raise FileFormatError(f"{p}: cannot read it as a CSV {what} ({type(e).__name__})") from None
    check_samples(table.num_rows, str(p))
    out = {}
    for raw, name in zip(raw_names, names, strict=True):
        col = table.column(raw)
        arr = col.to_numpy() if col.null_count == 0 else col.fill_null(np.nan).to_numpy()
        out[name] = np.ascontiguousarray(arr, dtype=np.float64)
    return out


def _arrow_table(p: Path, raw_names: Sequence[str], threads: bool):  # -> pyarrow.Table
    """The file as a pyarrow table of float64 columns (empty cell = null)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    return pacsv.read_csv(
        p,
        read_options=pacsv.ReadOptions(block_size=_BLOCK, use_threads=threads),
        parse_options=pacsv.ParseOptions(newlines_in_values=False, ignore_empty_lines=True),
        convert_options=pacsv.ConvertOptions(
            column_types={n: pa.float64() for n in raw_names}, null_values=[""],
            strings_can_be_null=False, quoted_strings_can_be_null=False),
    )


_ROW = re.compile(r"Row #(\d+)")
_COL = re.compile(r"column #(\d+)")
_FIELDS = re.compile(r"Expected (\d+) columns, got (\d+)")


def _arrow_message(p: Path, msg: str, names: Sequence[str]) -> str:
    """pyarrow's error as one line naming the file, line and column, without the file's content."""
    row = _ROW.search(msg)
    where = f"line {row.group(1)}: " if row else ""
    if "conversion error" in msg:
        col = _COL.search(msg)
        name = names[int(col.group(1))] if col and int(col.group(1)) < len(names) else "?"
        return (f"{p}: {where}column {name!r} has a cell that is not a number (plain decimal or "
                f"exponent notation; empty = missing)")
    fields = _FIELDS.search(msg)
    if fields:
        return f"{p}: {where}{fields.group(2)} fields, header has {fields.group(1)}"
    if "straddl" in msg or "block" in msg:
        return f"{p}: a line is longer than {_BLOCK} bytes"
    if "Empty CSV" in msg:
        return f"{p}: empty file"
    if "UTF8" in msg or "utf8" in msg.lower():
        return f"{p}: not UTF-8 text"
    return f"{p}: malformed CSV ({msg.split(':')[0][:60]})"


def numeric_csv_bytes(names: Sequence[str], columns: Sequence[np.ndarray],
                      flags: Mapping[str, np.ndarray] | None = None) -> bytes:
    """The CSV bytes of float columns (shortest round-trip text, empty cell for NaN/±inf) and
    0/1 ``flags`` columns appended after them; header line ``names + flags``. Formatted by
    :func:`trajsig.signature.csv_format.float_rows_csv_parts` (orjson), else by pyarrow."""
    return b"".join(numeric_csv_parts(names, columns, flags))


def numeric_csv_parts(names: Sequence[str], columns: Sequence[np.ndarray],
                      flags: Mapping[str, np.ndarray] | None = None) -> Iterable[bytes | memoryview]:
    """:func:`numeric_csv_bytes` as consecutive byte buffers (header, then chunks of rows),
    made as they are consumed (see :func:`trajsig.signature.csv_format.float_rows_csv_parts`)."""
    flags = dict(flags or {})
    header = [*names, *flags]
    head = (",".join(header) + "\n").encode("utf-8")
    n_rows = len(columns[0]) if columns else len(next(iter(flags.values()), ()))
    if n_rows == 0:
        return [head]
    cells = np.empty((n_rows, len(header)))
    for k, c in enumerate(columns):
        cells[:, k] = np.asarray(c, dtype=np.float64)
    for k, v in enumerate(flags.values()):
        cells[:, len(columns) + k] = np.asarray(v).astype(np.int8)
    parts = float_rows_csv_parts(cells, head)
    if parts is not None:
        return parts
    return [head, _arrow_rows(columns, flags)]


def _arrow_rows(columns: Sequence[np.ndarray], flags: Mapping[str, np.ndarray]) -> bytes:
    """:func:`numeric_csv_bytes`' rows formatted by pyarrow (when orjson is not installed)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    arrays = []
    for c in columns:
        a = np.asarray(c, dtype=np.float64)
        arrays.append(pa.array(a, mask=~np.isfinite(a)))
    arrays += [pa.array(np.asarray(v).astype(np.int8)) for v in flags.values()]
    table = pa.Table.from_arrays(arrays, names=[f"c{i}" for i in range(len(arrays))])
    # Formatting floats is the cost (~0.4 µs per cell); pyarrow releases the GIL, so slices are
    # formatted on all cores and joined in order.
    n_jobs = min(os.cpu_count() or 1, max(1, table.num_rows // _PARALLEL_ROWS))
    step = -(-table.num_rows // n_jobs)
    parts = [table.slice(i, step) for i in range(0, table.num_rows, step)]

    def fmt(part: pa.Table) -> bytes:
        buf = io.BytesIO()
        pacsv.write_csv(part, buf, write_options=pacsv.WriteOptions(include_header=False,
                                                                     quoting_style="none"))
        return buf.getvalue()

    if len(parts) == 1:
        return fmt(parts[0])
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(len(parts)) as ex:
        return b"".join(ex.map(fmt, parts))


def write_numeric_csv(path: str | os.PathLike[str], names: Sequence[str], columns: Sequence[np.ndarray],
                      flags: Mapping[str, np.ndarray] | None = None) -> None:
    """Write :func:`numeric_csv_bytes` to ``path`` with the project's atomic writer."""
    atomic_write_bytes(path, numeric_csv_parts(names, columns, flags))
