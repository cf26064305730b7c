"""Property-based hostile inputs (issue 17): hypothesis generates malformed trajectory CSVs,
signature NPZs and rig YAML/JSON; a reader either returns a valid object or raises its one
error type (:class:`FileFormatError` / :class:`RigError`) with a one-line message naming the
file -- never another exception. Kept small (few examples, tiny files) so it runs in seconds."""

from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from trajsig.calibration.rig import RigError
from trajsig.calibration.rig_io import load_rig
from trajsig.signature.errors import FileFormatError
from trajsig.signature.signature_io import read_signature_npz
from trajsig.signature.trajectory_io import read_trajectory_csv, trajectory_csv_text

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])

cells = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**30, 10**30).map(str),
    st.sampled_from(["", " ", "nan", "NaN", "inf", "-Infinity", "1_0", "0x10", "1e400", "2j", "+", "-", "e5",
                     "1,2", '"3"', "\x00", "\ufeff1", "１"]),
    st.text(max_size=6),
)


def _one_line(e: BaseException, path: Path) -> None:
    msg = str(e)
    assert "\n" not in msg and str(path) in msg, msg


@SETTINGS
@given(header=st.lists(st.sampled_from(["t", "x", "y", "z", "valid", "q", " t", "x ", ""]), max_size=6),
       rows=st.lists(st.lists(cells, min_size=0, max_size=6), max_size=8),
       bom=st.booleans(), crlf=st.booleans())
def test_malformed_trajectory_csv(tmp_path_factory, header, rows, bom, crlf):
    nl = "\r\n" if crlf else "\n"
    text = nl.join([",".join(header), *(",".join(r) for r in rows)]) + nl
    p = tmp_path_factory.mktemp("fz") / "t.csv"
    p.write_bytes((b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8", "surrogatepass"))
    try:
        tr = read_trajectory_csv(p)
    except FileFormatError as e:
        _one_line(e, p)
        return
    assert np.all(np.isfinite(tr.t)) and np.all(np.diff(tr.t) > 0)
    ok = ~np.isnan(tr.xyz)
    assert np.all(np.abs(tr.xyz[ok]) <= 1e15)


@SETTINGS
@given(n=st.integers(1, 40), seed=st.integers(0, 2**32 - 1))
def test_valid_trajectory_csv_round_trips(tmp_path_factory, n, seed):
    from trajsig.signature.trajectory import Trajectory

    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(1e-3, 1.0, n))
    xyz = rng.normal(0, 10.0 ** rng.integers(-6, 6), (n, 3))
    xyz[rng.random(n) < 0.2] = np.nan
    tr = Trajectory(t, xyz)
    p = tmp_path_factory.mktemp("rt") / "t.csv"
    p.write_text(trajectory_csv_text(tr), encoding="utf-8")
    back = read_trajectory_csv(p)
    assert np.array_equal(back.t, tr.t) and np.array_equal(back.xyz, tr.xyz, equal_nan=True)


arrays = st.one_of(
    st.builds(lambda n, k: np.linspace(0, 1, n) ** k, st.integers(0, 12), st.integers(1, 3)),
    st.builds(lambda s: np.array(s), st.text(max_size=10)),
    st.builds(lambda v: np.array(v), st.integers(-5, 10**6)),
    st.builds(lambda n: np.zeros((n, 2)), st.integers(0, 4)),
    st.builds(lambda n: np.ones(n) * (1 + 1j), st.integers(1, 5)),
    st.builds(lambda n: np.full(n, np.inf), st.integers(1, 5)),
    st.just(np.array([True, False])),
    st.just(np.array("[1, 2]")),
    st.just(np.array('{"a": 1}')),
)
KEYS = ["t", "kappa", "kappa_s", "tau", "tau_s", "speed", "start", "frame", "params_json", "format_version",
        "lost_start", "lost_end", "units", "estimator", "flag_x", "extra_y", "kappa_se"]


@SETTINGS
@given(fields=st.dictionaries(st.sampled_from(KEYS), arrays, max_size=len(KEYS)),
       corrupt=st.integers(0, 3))
def test_malformed_signature_npz(tmp_path_factory, fields, corrupt):
    p = tmp_path_factory.mktemp("fz") / "s.npz"
    np.savez(p, **fields)
    if corrupt == 1:  # truncate the ZIP
        b = p.read_bytes()
        p.write_bytes(b[: len(b) // 2])
    elif corrupt == 2:  # flip bytes in the middle
        b = bytearray(p.read_bytes())
        for i in range(len(b) // 3, len(b) // 3 + 8):
            b[i] ^= 0xFF
        p.write_bytes(bytes(b))
    try:
        sig = read_signature_npz(p)
    except FileFormatError as e:
        _one_line(e, p)
        return
    assert len(sig) == sig.t.shape[0] and np.all(np.isfinite(sig.t))


def test_npz_member_lying_about_its_size(tmp_path):
    p = tmp_path / "s.npz"
    buf = io.BytesIO()
    np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False, "shape": (10**15,)})
    with zipfile.ZipFile(p, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        for k in ("t", "kappa", "kappa_s", "tau", "tau_s"):
            zf.writestr(f"{k}.npy", buf.getvalue() + bytes(100))
    try:
        read_signature_npz(p)
    except FileFormatError as e:
        assert "truncated or corrupt" in str(e)
    else:
        raise AssertionError("accepted")


rig_values = st.recursive(
    st.one_of(st.none(), st.booleans(), st.floats(allow_nan=False, allow_infinity=False),
              st.integers(-10, 10**6), st.text(max_size=5)),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=3), inner, max_size=3),
    max_leaves=12,
)
RIG_KEYS = ["M1", "D1", "M2", "D2", "R", "T", "image_width", "image_height", "square_size", "rms", "P1", "Q"]


@SETTINGS
@given(d=st.dictionaries(st.sampled_from(RIG_KEYS), rig_values, max_size=len(RIG_KEYS)))
def test_malformed_rig_json(tmp_path_factory, d):
    from hostile_support import RIG

    p = tmp_path_factory.mktemp("fz") / "r.json"
    p.write_text(json.dumps({**RIG, **d}), encoding="utf-8")
    try:
        rig = load_rig(p)
    except RigError as e:
        _one_line(e, p)
        return
    assert np.all(np.isfinite(rig.left.K)) and rig.left.image_size[0] >= 1


@SETTINGS
@given(text=st.text(alphabet=st.sampled_from(list("%YAML:1.0\n---MD12 :[]{},.-e0123456789!!opencv-matrix rows"
                                                  "cols dt data image_width\"'&*|>#"))))
def test_malformed_rig_yaml(tmp_path_factory, text):
    p = tmp_path_factory.mktemp("fz") / "r.yaml"
    p.write_text(text, encoding="utf-8")
    try:
        load_rig(p)
    except RigError as e:
        _one_line(e, p)
