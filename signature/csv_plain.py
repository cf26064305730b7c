"""A small numeric CSV in its plain form, parsed without pyarrow (start-up cost, issue 16).

Importing pyarrow and its CSV module costs about 0.1 s of CPU (0.2–0.3 s of wall on a loaded
machine), more than parsing a few thousand rows in Python. :func:`parse_plain_table` reads a
file whose every line is in the plain form this project writes — the header line of bare names
joined by ``,`` and then rows of exactly as many cells, each empty or a plain decimal
(``-1.5``, ``.5``, ``2.``, ``1e-06``, ``3E+2``), lines ending in ``\\n`` or ``\\r\\n`` — and returns
None for anything else (quotes, blanks around cells, ``nan``/``inf`` spellings, empty lines,
ragged rows, a lone ``\\r``, no data rows). The caller then reads the file with pyarrow, so
every error message and every unusual spelling keeps pyarrow's rules
(:func:`trajsig.signature.csv_io.read_numeric_csv`).

Values: Python's ``float`` of a plain decimal is the correctly rounded float64, as pyarrow's
parser (fast_float) gives; tests/signature/test_csv_plain.py checks the two bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

MAX_BYTES = 256 * 1024
"""Files up to this size (about 3,000 trajectory rows, ~15 ms here) are tried here first; a
larger file takes pyarrow (its import is then a small share of the parse)."""
_PLAIN_BYTES = b"0123456789.eE+-,\n"
"""The bytes of a plain file's rows. Within them Python's ``float`` accepts exactly the plain
decimals (its extra spellings need ``_``, blanks or letters: ``1_0``, `` 1``, ``inf``, ``nan``),
and pyarrow accepts every one of those."""


def parse_plain_table(data: bytes, raw_names: Sequence[str]) -> np.ndarray | None:
    """The (N, K) float64 cells of a plain numeric CSV (empty cell = NaN), or None.

    Parameters
    ----------
    data : bytes
        The whole file (a UTF-8 byte-order mark first is allowed).
    raw_names : sequence of str
        The K header names as the CSV reader split them (not stripped).

    Returns
    -------
    numpy.ndarray or None
        (N, K) float64 with N ≥ 1, or None when the file is not in the plain form (above).
    """
    header = ",".join(raw_names).encode("utf-8") + b"\n"
    text = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    if b"\r" in text:
        text = text.replace(b"\r\n", b"\n")
    if not raw_names or not text.startswith(header):
        return None
    body = text[len(header):].removesuffix(b"\n")
    if not body or body.translate(None, _PLAIN_BYTES):
        return None
    commas = len(raw_names) - 1
    lines = body.split(b"\n")
    if not all(line and line.count(b",") == commas for line in lines):
        return None
    try:
        values = [float(c) if c else math.nan for c in body.replace(b"\n", b",").split(b",")]
    except ValueError:  # e.g. "e5", "1.5.5", "--1": pyarrow reports it
        return None
    return np.array(values, dtype=np.float64).reshape(len(lines), len(raw_names))
