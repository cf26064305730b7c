"""The small-file CSV path (signature/csv_plain.py): the same float64 bits as pyarrow's parser on
every file it accepts, None (pyarrow then reads it) on everything else, and no pyarrow import."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.signature import csv_io
from trajsig.signature.csv_plain import parse_plain_table
from trajsig.signature.errors import FileFormatError

NAMES = ["t", "x", "y"]


def _arrow(data: bytes, names: list[str]) -> np.ndarray | str:
    """pyarrow's (N, K) cells with read_numeric_csv's options, or "error"."""
    try:
        table = pacsv.read_csv(
            pa.BufferReader(data),
            read_options=pacsv.ReadOptions(use_threads=False),
            parse_options=pacsv.ParseOptions(newlines_in_values=False, ignore_empty_lines=True),
            convert_options=pacsv.ConvertOptions(
                column_types={n: pa.float64() for n in names}, null_values=[""],
                strings_can_be_null=False, quoted_strings_can_be_null=False))
    except pa.ArrowException:
        return "error"
    if table.num_columns != len(names):
        return "error"
    return np.column_stack([table.column(n).fill_null(np.nan).to_numpy() for n in names])


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and bool(np.array_equal(a.view(np.uint64), b.view(np.uint64)))


_FORMATS = [repr, "{:.17e}".format, "{:.3g}".format, "{:E}".format, "{:+.6f}".format,
            lambda v: repr(v).replace("0.", ".", 1), lambda v: f"{v:.0f}."]


@settings(max_examples=150, deadline=None)
@given(st.lists(st.floats(allow_nan=False, allow_infinity=False, width=64), min_size=3, max_size=45),
       st.lists(st.integers(0, len(_FORMATS) - 1), min_size=45, max_size=45),
       st.sampled_from([b"\n", b"\r\n"]), st.booleans())
def test_plain_decimals_give_pyarrows_bits(values, formats, newline, bom) -> None:
    """Every float64 in seven plain spellings (shortest repr, 17 digits, 3 digits, upper-case
    exponent, a '+' sign, no leading zero, a trailing point), empty cells, CRLF, a byte-order
    mark: the same bits as pyarrow."""
    n = len(values) // 3
    pairs = enumerate(zip(values, formats[:len(values)], strict=True))
    cells = [(_FORMATS[f](v) if k % 7 else "") for k, (v, f) in pairs]
    rows = [",".join(cells[3 * i:3 * i + 3]).encode() for i in range(n)]
    data = (b"\xef\xbb\xbf" if bom else b"") + newline.join([b"t,x,y", *rows]) + newline
    got = parse_plain_table(data, NAMES)
    want = _arrow(data, NAMES)
    assert got is not None
    assert isinstance(want, np.ndarray) and _same_bits(got, want)


@settings(max_examples=400, deadline=None)
@given(st.text(alphabet="0123456789.eE+-,\n\r \"nainf_x", max_size=60))
def test_anything_it_accepts_pyarrow_reads_the_same(body: str) -> None:
    """Random bodies over the plain bytes and the spellings around them (blanks, quotes, nan,
    inf, underscores, CR): either None, or pyarrow reads the file to the same bits."""
    data = b"t,x,y\n" + body.encode()
    got = parse_plain_table(data, NAMES)
    if got is None:
        return
    want = _arrow(data, NAMES)
    assert isinstance(want, np.ndarray), body
    assert _same_bits(got, want), body


@pytest.mark.parametrize("body", [
    b"1,2\n",            # ragged
    b"1,2,3,4\n",        # ragged
    b"1,2,3\n\n4,5,6\n",  # empty line (pyarrow skips it)
    b"1,2,3\n\n",        # trailing empty line
    b" 1,2,3\n",         # blank (pyarrow trims it)
    b"\"1\",2,3\n",      # quoted
    b"nan,2,3\n",        # a spelling of NaN
    b"inf,2,3\n",
    b"1_0,2,3\n",        # Python's float reads 10
    b"e5,2,3\n",         # float() refuses: pyarrow's message
    b"1,2,3\r4,5,6\n",   # a lone CR
    b"",                 # no rows
])
def test_other_forms_go_to_pyarrow(body: bytes) -> None:
    assert parse_plain_table(b"t,x,y\n" + body, NAMES) is None


def test_header_must_be_the_bare_names() -> None:
    assert parse_plain_table(b'"t",x,y\n1,2,3\n', NAMES) is None
    assert parse_plain_table(b"\nt,x,y\n1,2,3\n", NAMES) is None
    got = parse_plain_table(b"t,x,y\n1,,3", NAMES)  # no final newline
    assert got is not None and got.shape == (1, 3) and np.isnan(got[0, 1])


def test_reader_gives_the_same_columns_and_errors_both_ways(tmp_path, monkeypatch) -> None:
    """read_numeric_csv on a small file: the plain path and the pyarrow path give the same
    arrays, and a bad file the same one-line error as before (from pyarrow)."""
    good = tmp_path / "good.csv"
    good.write_bytes(b"t,x,y\n0,1.5,\n0.04,-2e-3,7\n")
    bad = tmp_path / "bad.csv"
    bad.write_bytes(b"t,x,y\n0,1.5,2\n0.04,abc,7\n")
    slow = csv_io.read_numeric_csv(good, NAMES)  # this module imported pyarrow.csv: pyarrow's path
    with pytest.raises(FileFormatError) as e_slow:
        csv_io.read_numeric_csv(bad, NAMES)
    parsed = []

    def spy(data, names):
        parsed.append(parse_plain_table(data, names))
        return parsed[-1]

    monkeypatch.setattr(csv_io.csv_plain, "parse_plain_table", spy)
    monkeypatch.delitem(sys.modules, "pyarrow.csv")  # as in a process that has not loaded it
    fast = csv_io.read_numeric_csv(good, NAMES)
    assert len(parsed) == 1 and parsed[0] is not None  # the plain path read it
    assert all(_same_bits(fast[n], slow[n]) and fast[n].flags.c_contiguous for n in NAMES)
    with pytest.raises(FileFormatError) as e_fast:
        csv_io.read_numeric_csv(bad, NAMES)
    assert len(parsed) == 2 and parsed[1] is None  # refused: pyarrow gives the error
    assert str(e_fast.value) == str(e_slow.value)
    assert "line 3: column 'x' has a cell that is not a number" in str(e_fast.value)


def test_small_trajectory_read_imports_no_pyarrow(tmp_path) -> None:
    path = tmp_path / "traj.csv"
    path.write_text("t,x,y,z,valid\n" + "".join(f"{i / 25!r},{i * 0.1!r},1,,0\n" for i in range(200)))
    code = ("import sys; from trajsig.signature.trajectory_io import load_trajectory; "
            f"tr = load_trajectory({str(path)!r}); "
            "print(len(tr.t), int(tr.valid.sum()), 'pyarrow' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["200", "0", "False"]


@pytest.mark.parametrize("body, message", [
    (b"0,1,2\n1,abc,3\n", "line 3: column 'x' has a cell that is not a number"),
    (b"0,1,2\n1,2\n", "line 3: 2 fields, header has 3"),
])
def test_threaded_parse_keeps_the_line_in_errors(tmp_path, monkeypatch, body, message) -> None:
    """A large file is parsed on all cores, where pyarrow's messages have no row number: the
    reader parses a refused file again on one thread, so the error names the line."""
    path = tmp_path / "bad.csv"
    path.write_bytes(b"t,x,y\n" + body)
    monkeypatch.setattr(csv_io.csv_plain, "MAX_BYTES", -1)
    monkeypatch.setattr(csv_io, "_THREADED_BYTES", 0)
    with pytest.raises(FileFormatError, match=message):
        csv_io.read_numeric_csv(path, NAMES)
    good = tmp_path / "good.csv"
    good.write_bytes(b"t,x,y\n0,1.5,\n0.04,-2e-3,7\n")
    got = csv_io.read_numeric_csv(good, NAMES)
    assert got["x"].tolist() == [1.5, -2e-3] and np.isnan(got["y"][0])
