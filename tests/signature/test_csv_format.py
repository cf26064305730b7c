"""The fast CSV formatter (signature/csv_format.py): exact round trip, empty cells for NaN/±inf,
0/1 flags, the same cells as the pyarrow fallback."""

from __future__ import annotations

import numpy as np
import orjson
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from trajsig.signature import csv_format, csv_io
from trajsig.signature.signature_io import load_signature, save_signature
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory
from trajsig.signature.trajectory_io import load_trajectory, save_trajectory


@pytest.fixture(autouse=True, params=["compiled", "replace"])
def _json_to_csv_pass(request, monkeypatch):
    """Every test runs through both passes from orjson's JSON to CSV: the compiled one (tables
    of csv_format.MIN_ROWS rows or more) and the bytes.replace one (smaller tables)."""
    monkeypatch.setattr(csv_format, "MIN_ROWS", 0 if request.param == "compiled" else 10**9)


def _joined(a: np.ndarray) -> bytes:
    return b"".join(csv_format.float_rows_csv_parts(a))


def _cells(body: bytes) -> list[list[str]]:
    return [line.split(",") for line in body.decode("ascii").splitlines()]


def test_known_cells() -> None:
    a = np.array([[0.0, -0.0, 1.0, 0.1, 1e-6, 1e16, np.nan, np.inf, -np.inf, 100.0, 5e-324, 1 / 3]])
    cells = _cells(_joined(a))
    assert cells == [["0", "-0", "1", "0.1", "1e-6", "1e+16", "", "", "", "100", "5e-324",
                      "0.3333333333333333"]]


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=1, max_size=60),
       st.integers(1, 4))
def test_round_trip_every_bit(values: list[float], k: int) -> None:
    n = len(values) // k
    if n == 0:
        return
    a = np.array(values[:n * k]).reshape(n, k)
    cells = _cells(_joined(a))
    back = np.array([[float(c) if c else np.nan for c in row] for row in cells])
    fin = np.isfinite(a)
    assert back.shape == a.shape
    assert np.array_equal(back[fin].view(np.uint64), a[fin].view(np.uint64))  # -0.0 too
    assert np.isnan(back[~fin]).all()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64)
                | st.integers(-3, 3).map(float), min_size=1, max_size=40), st.integers(1, 4))
def test_replace_pass_gives_the_compiled_bytes(values: list[float], k: int) -> None:
    """The small-table pass (bytes.replace) writes byte for byte what the compiled pass writes,
    integral values, -0.0, NaN and ±inf included."""
    n = len(values) // k
    if n == 0:
        return
    src = orjson.dumps(np.array(values[:n * k]).reshape(n, k), option=orjson.OPT_SERIALIZE_NUMPY)
    compiled = csv_format._json_rows_to_csv(np.frombuffer(src, dtype=np.uint8)).tobytes()
    assert csv_format._json_rows_to_csv_small(src) == compiled


def test_random_bits_large_chunked() -> None:
    """More rows than one orjson chunk: rows stay in order, every bit survives."""
    rng = np.random.default_rng(5)
    n = csv_format._CHUNK_ROWS + 1234
    bits = rng.integers(0, 2**63, (n, 2), dtype=np.uint64) | (rng.integers(0, 2, (n, 2), dtype=np.uint64)
                                                            << np.uint64(63))
    a = bits.view(np.float64)
    body = _joined(a)
    lines = body.split(b"\n")
    assert len(lines) == n + 1 and lines[-1] == b""
    sample = rng.choice(n, 2000, replace=False)
    for i in sample:
        got = [float(c) if c else np.nan for c in lines[i].decode().split(",")]
        for j in range(2):
            if np.isfinite(a[i, j]):
                assert np.float64(got[j]).view(np.uint64) == bits[i, j]
            else:
                assert np.isnan(got[j])


@pytest.mark.parametrize("orjson_present", [True, False])
def test_files_same_with_and_without_orjson(tmp_path, monkeypatch, orjson_present: bool) -> None:
    """Trajectory and signature files read back bit-exactly through either formatter, and both
    formatters give the same numbers cell by cell."""
    rng = np.random.default_rng(2)
    n = 500
    xyz = rng.normal(0, 1, (n, 3)) * 10.0 ** rng.integers(-8, 8, (n, 1))
    xyz[::37] = np.nan
    traj = Trajectory(np.arange(n) / 30.0, xyz)
    sig = Signature(t=traj.t, kappa=rng.random(n), kappa_s=rng.normal(size=n), tau=rng.normal(size=n),
                    tau_s=rng.normal(size=n), speed=rng.random(n), estimator="test",
                    flags={"edge": rng.random(n) < 0.5})
    fast = csv_io.numeric_csv_bytes(["a", "b"], [xyz[:, 0], xyz[:, 1]], {"f": traj.valid})
    if not orjson_present:
        monkeypatch.setattr(csv_format, "float_rows_csv_parts", lambda table, prefix=b"": None)
        monkeypatch.setattr(csv_io, "float_rows_csv_parts", lambda table, prefix=b"": None)
    slow = csv_io.numeric_csv_bytes(["a", "b"], [xyz[:, 0], xyz[:, 1]], {"f": traj.valid})
    num = [[float(c) if c else np.nan for c in row] for row in _cells(slow)[1:]]
    assert np.array_equal(np.array(num), np.array([[float(c) if c else np.nan for c in row]
                                                   for row in _cells(fast)[1:]]), equal_nan=True)
    assert {row[2] for row in _cells(slow)[1:]} == {"0", "1"}
    save_trajectory(traj, tmp_path / "t.csv")
    save_signature(sig, tmp_path / "s.csv")
    bt, bs = load_trajectory(tmp_path / "t.csv"), load_signature(tmp_path / "s.csv")
    assert np.array_equal(bt.xyz, traj.xyz, equal_nan=True) and np.array_equal(bt.t, traj.t)
    for c in ("t", "kappa", "kappa_s", "tau", "tau_s", "speed"):
        assert np.array_equal(getattr(bs, c), getattr(sig, c))
    assert np.array_equal(bs.flags["edge"], sig.flags["edge"])


def test_empty_table_header_only() -> None:
    empty = np.empty(0)
    assert csv_io.numeric_csv_bytes(["t", "x"], [empty, empty], {"valid": empty}) == b"t,x,valid\n"


def test_small_tables_skip_numba() -> None:
    """Below MIN_ROWS neither numba nor pyarrow is imported (start-up of commands that write
    small files)."""
    import subprocess
    import sys

    code = ("import sys, numpy as np; from trajsig.signature import csv_io; "
            "b = csv_io.numeric_csv_bytes(['a'], [np.arange(100) / 3]); "
            "print('numba' in sys.modules, 'pyarrow' in sys.modules, b.count(b'\\n'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.split() == ["False", "False", "101"]
