"""Trajectory and signature types and their CSV/NPZ files."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import (
    FileFormatError,
    InputError,
    Signature,
    Trajectory,
    load_signature,
    load_trajectory,
    save_signature,
    save_trajectory,
)


def _traj() -> Trajectory:
    t = np.arange(10) / 25.0
    xyz = np.column_stack([np.cos(t), np.sin(t), 0.1 * t])
    xyz[4] = np.nan
    return Trajectory(t, xyz, {"frame": np.arange(10.0), "reproj_err_px": np.linspace(0, 1, 10)})


@pytest.mark.parametrize("ext", ["csv", "npz"])
def test_trajectory_roundtrip_keeps_lost_rows(tmp_path, ext):
    tr = _traj()
    p = tmp_path / f"a.{ext}"
    save_trajectory(tr, p)
    back = load_trajectory(p)
    assert len(back) == 10 and back.n_valid == 9
    assert np.isnan(back.xyz[4]).all()
    np.testing.assert_array_equal(back.t, tr.t)
    np.testing.assert_array_equal(back.xyz[back.valid], tr.xyz[tr.valid])
    np.testing.assert_array_equal(back.columns["frame"], tr.columns["frame"])
    if ext == "csv":
        lines = p.read_text().splitlines()
        assert lines[0].startswith("t,x,y,z,")
        assert lines[5].split(",")[1:4] == ["", "", ""]


def test_trajectory_is_immutable():
    tr = _traj()
    with pytest.raises(ValueError):
        tr.xyz[0, 0] = 1.0
    with pytest.raises(AttributeError):
        tr.t = np.zeros(3)  # type: ignore[misc]


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("", "empty"),
        ("1,2,3,4\n5,6,7,8\n", "header lacks"),
        ("t,x,y\n0,1,2\n", "header lacks"),
        ("t,x,y,z\n0,1,2,abc\n", "not a number"),
        ("t,x,y,z\n0,1,2,3\n0,1,2,3\n", "strictly increasing"),
        ("t,x,y,z\n0,1,2\n", "fields"),
    ],
)
def test_bad_trajectory_csv(tmp_path, text, match):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(FileFormatError, match=match):
        load_trajectory(p)


def test_bad_npz(tmp_path):
    p = tmp_path / "bad.npz"
    p.write_bytes(b"not a zip")
    with pytest.raises(FileFormatError):
        load_trajectory(p)
    with pytest.raises(FileFormatError):
        load_signature(p)


def _sig() -> Signature:
    t = np.linspace(0, 1, 8)
    return Signature(
        t=t, kappa=np.full(8, 2.0), kappa_s=np.zeros(8), tau=np.r_[np.nan, np.full(7, 0.5)],
        tau_s=np.zeros(8), speed=np.full(8, 0.3), start=[1.0, 2.0, 3.0], frame=np.eye(3),
        estimator="polyfit", params={"window": 9, "degree": 5}, lost_start=3, lost_end=3,
        flags={"corner": np.r_[np.zeros(7, bool), True]},
    )


@pytest.mark.parametrize("ext", ["csv", "npz"])
def test_signature_roundtrip(tmp_path, ext):
    s = _sig()
    p = tmp_path / f"s.{ext}"
    save_signature(s, p)
    b = load_signature(p)
    np.testing.assert_array_equal(b.values, s.values)
    np.testing.assert_array_equal(b.speed, s.speed)
    np.testing.assert_array_equal(b.flags["corner"], s.flags["corner"])
    if ext == "npz":
        np.testing.assert_array_equal(b.start, s.start)
        np.testing.assert_array_equal(b.frame, s.frame)
        assert (b.estimator, b.lost_start, b.lost_end) == ("polyfit", 3, 3)
        assert dict(b.params) == {"window": 9, "degree": 5}
        with np.load(p, allow_pickle=False) as z:  # readable without pickles
            assert "kappa" in z.files
    else:
        assert p.read_text().splitlines()[0] == "t,kappa,kappa_s,tau,tau_s,speed,flag_corner"


def test_signature_rejects_non_orthonormal_frame():
    with pytest.raises(InputError, match="orthonormal"):
        _sig().replace(frame=np.diag([1.0, 1.0, 2.0]))


def test_atomic_write_leaves_nothing_on_error(tmp_path):
    from trajsig.signature.atomic import atomic_path

    target = tmp_path / "out.csv"
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("partial")
        raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("seed", range(6))
def test_a_sample_with_any_coordinate_lost_is_lost_whole(seed: int) -> None:
    """Trajectory makes a row with any NaN/±inf coordinate all NaN and leaves the others."""
    rng = np.random.default_rng(seed)
    xyz = rng.normal(size=(200, 3))
    cells = rng.random((200, 3))
    xyz[cells < 0.05 * seed] = np.nan
    xyz[cells > 1 - 0.02 * seed] = np.inf
    tr = Trajectory(np.arange(200.0), xyz)
    lost = ~np.isfinite(xyz).all(axis=1)
    assert np.isnan(tr.xyz[lost]).all()
    assert np.array_equal(tr.xyz[~lost], xyz[~lost])
    assert np.array_equal(tr.valid, ~lost)
