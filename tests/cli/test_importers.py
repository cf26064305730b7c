"""Importers of real recordings (Auslan PowerGlove, MSR Action3D) and the manifest CSV."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.signature.errors import FileFormatError, InputError
from trajsig.signature.trajectory_io import load_trajectory

from trajsig.importers import (
    EmptyRecordingError,
    ManifestEntry,
    auslan_label,
    import_dataset,
    read_auslan_sign,
    read_manifest,
    read_msr_skeleton,
    write_manifest,
)

DATA = SHARED_DATA / "trajectories"
AUSLAN = DATA / "auslan_powerglove"
MSR = DATA / "msr_action3d_real3d"
needs_data = pytest.mark.skipif(not DATA.is_dir(), reason="../shared/data not present")


def sign_line(x: float, y: float, z: float, recv: str = "0x3F") -> str:
    return f"{x:.6f}, {y:.6f}, {z:.6f}, 0.0, -1.0, -1.0, 0.25, 0.0, 0.0, 0.25, 0.25, 0x0, 0x0, 0x0, {recv}\n"


def write_sign(path: Path, xyz: np.ndarray, recv: list[str] | None = None) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    recv = recv or ["0x3F"] * len(xyz)
    path.write_text("".join(sign_line(*p, r) for p, r in zip(xyz, recv, strict=True)))


def write_msr(path: Path, frames: np.ndarray) -> None:
    """frames (F, 20, 4)."""
    path.write_text("\n".join(" ".join(f"{v:.6f}" for v in row) for row in frames.reshape(-1, 4)) + "\n")


def test_auslan_median_filter_removes_spikes(tmp_path: Path) -> None:
    n = 40
    q = np.round(np.column_stack([np.linspace(-0.3, 0.3, n), 0.2 * np.sin(np.linspace(0, 3, n)),
                                  np.linspace(0, 0.1, n)]) * 128) / 128
    spiky = q.copy()
    spiky[10] += [0.5, -0.375, 0.3125]     # one-frame ultrasound spikes (on the 1/128 grid)
    spiky[25, 1] = -1.0
    f = tmp_path / "s1" / "walk0.sign"
    write_sign(f, spiky, ["0x3F"] * 10 + ["0x2F"] + ["0x3F"] * (n - 11))
    raw = read_auslan_sign(f, median_kernel=1)
    np.testing.assert_allclose(raw.xyz, spiky, atol=1e-6)     # the file has 6 decimals
    assert np.abs(raw.xyz * 128 - np.round(raw.xyz * 128)).max() < 1e-3   # 1/128 steps preserved
    filt = read_auslan_sign(f, rate_hz=20.0)
    np.testing.assert_allclose(filt.t, np.arange(n) / 20.0)
    # the median of 5 of a monotone/smooth sequence with isolated spikes is the spike-free value
    assert np.abs(filt.xyz - q).max() < 0.02
    assert np.abs(raw.xyz - q).max() > 0.4
    np.testing.assert_array_equal(filt.columns["receivers_ok"][9:12], [1.0, 0.0, 1.0])
    np.testing.assert_array_equal(filt.columns["frame"], np.arange(n))


def test_auslan_errors(tmp_path: Path) -> None:
    empty = tmp_path / "e" / "x0.sign"
    empty.parent.mkdir()
    empty.write_text("")
    with pytest.raises(EmptyRecordingError):
        read_auslan_sign(empty)
    bad = tmp_path / "e" / "y0.sign"
    bad.write_text("0.1, abc, 0.3\n")
    with pytest.raises(FileFormatError, match=r"y0\.sign: line 1"):
        read_auslan_sign(bad)
    with pytest.raises(InputError, match="odd"):
        read_auslan_sign(bad, median_kernel=4)
    assert auslan_label("john1/change(mind)12.sign") == "change(mind)"
    assert auslan_label("God0.sign") == "God"


def test_import_auslan_folder(tmp_path: Path) -> None:
    src = tmp_path / "src"
    rng = np.random.default_rng(0)
    for sess in ("adam1", "john2"):
        for name in ("hello0", "hello1", "cal-a0"):
            write_sign(src / sess / f"{name}.sign", np.round(rng.uniform(-0.5, 0.5, (30, 3)) * 128) / 128)
    (src / "john2" / "wild1.sign").write_text("")
    out = tmp_path / "out"
    rep = import_dataset("auslan", src, out)
    assert [e.path for e in rep.entries] == ["adam1/hello0.csv", "adam1/hello1.csv", "john2/hello0.csv",
                                            "john2/hello1.csv"]
    assert {e.subject for e in rep.entries} == {"adam", "john"}
    assert [p.name for p, _ in rep.skipped] == ["wild1.sign"]
    man = read_manifest(rep.manifest)
    assert [(e.label, e.subject, e.extra["session"]) for e in man][1:3] == [("hello", "adam", "adam1"),
                                                                          ("hello", "john", "john2")]
    tr = load_trajectory(man[0].resolve())
    assert len(tr) == 30 and "receivers_ok" in tr.columns
    with_cal = import_dataset("auslan", src, tmp_path / "out2", include_calibration=True)
    assert len(with_cal.entries) == 6


def test_msr_reader(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    frames = rng.uniform(-1, 3, (12, 20, 4))
    frames[:, :, 3] = 1.0
    frames[4, 12, :3] = 0.0                      # tracking failure of the hand in frame 4
    f = tmp_path / "a03_s02_e01_skeleton3D.txt"
    write_msr(f, frames)
    tr = read_msr_skeleton(f)
    assert len(tr) == 12
    np.testing.assert_allclose(tr.t, np.arange(12) / 15.0)
    np.testing.assert_allclose(tr.xyz[0], frames[0, 12, :3], atol=1e-6)
    assert np.isnan(tr.xyz[4]).all() and tr.n_valid == 11
    np.testing.assert_allclose(read_msr_skeleton(f, joint=0).xyz, frames[:, 0, :3], atol=1e-6)
    zero = tmp_path / "a01_s01_e01_skeleton3D.txt"
    write_msr(zero, np.zeros((5, 20, 4)))
    with pytest.raises(EmptyRecordingError):
        read_msr_skeleton(zero)
    rep = import_dataset("msr", tmp_path, tmp_path / "out")
    assert [(e.label, e.subject, e.extra["repetition"]) for e in rep.entries] == [("a03", "s02", "e01")]
    assert len(rep.skipped) == 1 and rep.skipped[0][0] == zero
    ragged = tmp_path / "a02_s01_e01_skeleton3D.txt"
    ragged.write_text("1 2 3 4\n" * 21)
    with pytest.raises(FileFormatError, match="whole number"):
        read_msr_skeleton(ragged)
    with pytest.raises(FileFormatError, match="whole number"):      # a malformed file is an error
        import_dataset("msr", tmp_path, tmp_path / "out3")


def test_manifest_roundtrip_and_errors(tmp_path: Path) -> None:
    (tmp_path / "a.csv").write_text("t,x,y,z\n0,0,0,0\n")
    entries = [ManifestEntry("a.csv", "wave", "s1", {"session": "x"})]
    write_manifest(entries, tmp_path / "m.csv", ["session"])
    back = read_manifest(tmp_path / "m.csv")
    assert back[0].label == "wave" and back[0].extra == {"session": "x"}
    assert back[0].resolve() == (tmp_path / "a.csv").resolve()
    missing = tmp_path / "bad.csv"
    missing.write_text("path,label,subject\na.csv,wave,s1\nnope.csv,wave,s1\n")
    with pytest.raises(FileFormatError, match=r"missing file .*nope\.csv"):
        read_manifest(missing)
    nolabel = tmp_path / "nolabel.csv"
    nolabel.write_text("path\na.csv\n")
    with pytest.raises(FileFormatError, match="lacks column"):
        read_manifest(nolabel)
    assert read_manifest(nolabel, require_label=False)[0].label == ""
    with pytest.raises(FileFormatError, match="no such manifest"):
        read_manifest(tmp_path / "absent.csv")


@needs_data
def test_real_msr_import(tmp_path: Path) -> None:
    rep = import_dataset("msr", MSR, tmp_path)
    assert len(rep.entries) == 328 and not rep.skipped
    assert len({e.label for e in rep.entries}) == 20
    assert sorted({e.subject for e in rep.entries}) == [f"s0{k}" for k in range(1, 7)]
    # the right hand is row 12 of each 20-row frame of the source file
    e = rep.entries[0]
    src = np.loadtxt(MSR / "a01_s01_e01_skeleton3D.txt")
    tr = load_trajectory(e.resolve())
    np.testing.assert_allclose(tr.xyz[0], src[12, :3])
    np.testing.assert_allclose(tr.xyz[1], src[32, :3])
    assert len(tr) == src.shape[0] // 20 == int(e.extra["frames"])


@needs_data
def test_real_auslan_session(tmp_path: Path) -> None:
    rep = import_dataset("auslan", AUSLAN / "john1", tmp_path)
    assert len(rep.entries) == 95 and len({e.label for e in rep.entries}) == 95
    tr = load_trajectory(tmp_path / "john1" / "alive0.csv")
    raw = read_auslan_sign(AUSLAN / "john1" / "alive0.sign", median_kernel=1)
    lines = [ln for ln in (AUSLAN / "john1" / "alive0.sign").read_text().splitlines() if ln.strip()]
    assert len(tr) == len(raw) == len(lines)
    assert raw.xyz[0, 0] == float(lines[0].split(",")[0])
