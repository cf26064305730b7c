"""Fast CSV formatting of float64 tables: shortest round-trip text via orjson, then one compiled pass.

Formatting the floats is the whole cost of writing a trajectory or signature CSV. pyarrow's
writer takes about 0.3 µs of CPU per cell; orjson (Rust, the Ryu shortest round-trip algorithm)
formats a C-contiguous (N, K) float64 array as JSON at about 0.1 µs per cell, and one compiled
byte pass (:func:`_json_rows_to_csv`, numba, 2–3 ns per byte on the 2-core test machine) turns
``[[a,b],[c,d]]`` into CSV rows. The text of each cell is the shortest decimal that reads back
as the same float64 (``repr``-exact), written like pyarrow wrote it where that matters to a
reader: integral values without ``.0`` (so 0/1 flag columns read ``0``/``1``), NaN and ±inf as
an empty cell. Small and large magnitudes use exponent notation (``1e-6``, ``1e+16``).

:func:`float_rows_csv_parts` returns None when orjson is not installed; the caller then formats with
pyarrow (same cells, slower). Tables of fewer than :data:`MIN_ROWS` rows are turned into CSV by
four ``bytes.replace`` calls instead (:func:`_json_rows_to_csv_small`, the same bytes): for them
importing numba and loading its compiled pass (~1 s of CPU the first time in a process) costs
more than it saves, and neither numba nor pyarrow is imported.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np
from trajsig.signature.lazy_jit import lazy_jit

MIN_ROWS = 20_000
"""Fewer rows than this skip the compiled pass (:func:`_json_rows_to_csv_small`)."""
_CLOSE, _COMMA, _NEWLINE, _N, _DOT, _ZERO = 93, 44, 10, 110, 46, 48
_MINUS, _NINE, _E, _PLUS = 45, 57, 101, 43


_CHUNK_ROWS = 1 << 17
"""Rows per orjson call: the compiled pass of one chunk runs (without the GIL) while orjson
formats the next."""


@lazy_jit(min_size=0, cache=True, nogil=True)  # numba imported on the first call (start-up)
def _json_rows_to_csv(src: np.ndarray) -> np.ndarray:
    """CSV body bytes (uint8) of orjson's ``[[a,b,...],[...],...]`` (uint8) of a 2-D array with
    at least one row: one row per line, ``null`` → empty cell, a trailing ``.0`` dropped.

    The bytes of each number (``+-.0-9e``) are copied in a tight loop; at each cell's end
    (``,`` or ``]``) the separator is written, and ``],[`` (the row break) is skipped as one
    step — the layout orjson gives a 2-D array, so no other byte needs a test."""
    out = np.empty(src.size, dtype=np.uint8)
    pos = 0
    tok = 0  # start of the current cell in out
    n = src.size - 1  # the outer ']'
    i = 2  # past '[['
    while i < n:
        c = src[i]
        while np.uint8(c - _MINUS) <= _NINE - _MINUS or c in (_E, _PLUS):  # "-", ".", digits
            out[pos] = c
            pos += 1
            i += 1
            c = src[i]
        if c == _N:  # null: NaN or ±inf, an empty cell
            i += 4
            continue
        if pos - tok >= 3 and out[pos - 2] == _DOT and out[pos - 1] == _ZERO:
            pos -= 2
        if c == _CLOSE:
            out[pos] = _NEWLINE
            i += 3  # '],[' (or the final ']]', which ends the loop)
        else:
            out[pos] = _COMMA
            i += 1
        pos += 1
        tok = pos
    return out[:pos]


def _json_rows_to_csv_small(src: bytes) -> bytes:
    """:func:`_json_rows_to_csv` by ``bytes.replace`` (the same bytes; about 3x the CPU per
    byte of the compiled pass, nothing to import): every cell ends with ``,`` or ``]``, so
    ``.0`` before one of them is an integral value's ``.0``, and ``],[`` only separates rows."""
    body = src[1:-1].replace(b".0,", b",").replace(b".0]", b"]").replace(b"null", b"")
    return body.replace(b"],[", b"\n")[1:-1] + b"\n"


def float_rows_csv_parts(table: np.ndarray, prefix: bytes = b"") -> Iterator[bytes | memoryview] | None:
    """``prefix`` (a header line) followed by the CSV rows of ``table`` (N, K) float64, N ≥ 1,
    as consecutive byte buffers (the prefix, then one per chunk of :data:`_CHUNK_ROWS` rows):
    shortest round-trip cells, empty for NaN/±inf, integral values without ``.0``; None when
    orjson is not installed.

    The buffers are made as they are consumed: while the caller writes one chunk (a writer
    thread: :func:`trajsig._fileio.atomic_write_bytes`), orjson formats the next and the
    compiled pass turns the one before into CSV on another thread, and at most three chunks
    are held in memory rather than the whole body."""
    try:
        import orjson
    except ImportError:
        return None
    a = np.ascontiguousarray(table, dtype=np.float64)
    opt = orjson.OPT_SERIALIZE_NUMPY
    if a.shape[0] < MIN_ROWS:
        return iter([prefix + _json_rows_to_csv_small(orjson.dumps(a, option=opt))])
    return _chunk_parts(a, prefix, lambda k: np.frombuffer(orjson.dumps(a[k:k + _CHUNK_ROWS], option=opt),
                                                            dtype=np.uint8))


def _chunk_parts(a: np.ndarray, prefix: bytes,
                 dump: Callable[[int], np.ndarray]) -> Iterator[bytes | memoryview]:
    """:func:`float_rows_csv_parts` of a table of :data:`MIN_ROWS` rows or more: orjson's JSON
    of the chunk starting at row k is ``dump(k)`` (made on the calling thread: orjson holds
    the GIL), its compiled pass runs on a worker thread (numba releases the GIL)."""
    from concurrent.futures import ThreadPoolExecutor

    yield prefix
    with ThreadPoolExecutor(1) as ex:
        pending = ex.submit(_json_rows_to_csv, dump(0))
        for k in range(_CHUNK_ROWS, a.shape[0], _CHUNK_ROWS):
            src = dump(k)
            yield memoryview(pending.result())
            pending = ex.submit(_json_rows_to_csv, src)
        yield memoryview(pending.result())
