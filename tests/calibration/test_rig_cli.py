"""``trajsig rig``: a rig file from given intrinsics, distortion, R and T; refusals of bad input."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from repo_paths import SHARED_DATA
from trajsig.calibration.projection import project_stereo
from trajsig.calibration.rig_build import parse_named_matrices, parse_numbers
from trajsig.calibration.rig_io import load_rig
from trajsig.calibration.synthetic import make_tm765_rig

from trajsig.cli import main

BYU = SHARED_DATA / "stereo_video" / "byu_baseball" / "params"
if not BYU.is_dir():
    BYU = Path("/work/shared/data/stereo_video/byu_baseball/params")


def _nums(a: np.ndarray) -> str:
    return ",".join(repr(float(v)) for v in np.asarray(a).ravel())


def _args(rig, **over: str) -> list[str]:
    vals = {"M1": _nums(rig.left.K), "D1": _nums(rig.left.dist), "M2": _nums(rig.right.K),
            "D2": _nums(rig.right.dist), "R": _nums(rig.R), "T": _nums(rig.T)}
    vals.update(over)
    return [f"--{k}={v}" for k, v in vals.items()]


def test_inline_numbers_give_the_same_geometry(tmp_path) -> None:
    truth = make_tm765_rig(seed=4, toe_in_deg=40.0)
    out = tmp_path / "rig.json"
    assert main(["rig", *_args(truth), "--size", "768x576", "-o", str(out)]) == 0
    rig = load_rig(out)
    pts = np.random.default_rng(0).uniform([-0.3, -0.2, 0.8], [0.3, 0.2, 1.4], (20, 3))
    for a, b in zip(project_stereo(rig, pts), project_stereo(truth, pts), strict=True):
        np.testing.assert_allclose(a, b, atol=1e-9)
    # derived F: x_r^T F x_l = 0 for ideal (undistorted) projections
    xl = np.c_[pts, np.ones(20)] @ rig.P1.T
    xr = np.c_[pts, np.ones(20)] @ rig.P2.T
    alg = np.einsum("ni,ij,nj->n", xr / xr[:, 2:], rig.F, xl / xl[:, 2:])
    assert np.abs(alg).max() < 1e-9
    assert set(rig.rectification) == {"R1", "R2", "P1", "P2", "Q"}


def test_byu_files_as_published(tmp_path) -> None:
    """The BYU rig's own files: per-camera OpenCV YAML + R, T, E, F (YAML, and OpenCV's printed text)."""
    if not BYU.is_dir():
        pytest.skip("shared BYU data not present")
    outs = []
    for params in ("cal_params.yml", "cal_params.txt"):
        out = tmp_path / f"byu_{params}.yaml"
        assert main(["rig", "--left-camera", str(BYU / "l_camera.yml"), "--right-camera",
                     str(BYU / "r_camera.yml"), "--params", str(BYU / params), "--size", "640x480",
                     "-o", str(out)]) == 0
        outs.append(load_rig(out))
    for rig in outs:
        assert rig.baseline == pytest.approx(19.7806, abs=1e-3)     # inches, SOURCE.txt: ~19.8
        assert rig.left.K[0, 0] == pytest.approx(1694.5019, abs=1e-3)
        assert rig.left.image_size == (640, 480)
    np.testing.assert_allclose(outs[0].R, outs[1].R, atol=1e-12)


def test_yaml_with_only_the_six_matrices(tmp_path) -> None:
    truth = make_tm765_rig(seed=1)
    p = tmp_path / "six.yaml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    for k, v in (("M1", truth.left.K), ("D1", truth.left.dist.reshape(1, -1)), ("M2", truth.right.K),
                 ("D2", truth.right.dist.reshape(1, -1)), ("R", truth.R), ("T", truth.T.reshape(3, 1))):
        fs.write(k, np.ascontiguousarray(v))
    fs.release()
    out = tmp_path / "rig.yaml"
    assert main(["rig", "--params", str(p), "--size", "768x576", "-o", str(out)]) == 0
    np.testing.assert_allclose(load_rig(out).T, truth.T, rtol=1e-15)


def test_plain_text_parsers() -> None:
    np.testing.assert_array_equal(parse_numbers("[1, 2; 3 4]\n5e-1"), [1, 2, 3, 4, 0.5])
    d = parse_named_matrices("R = \n [1, 0, 0;\n 0, 1, 0;\n 0, 0, 1]\n\nT = \n [-19.7;\n 0.1;\n 0.2]\n")
    assert set(d) == {"R", "T"} and d["T"][0] == -19.7
    with pytest.raises(ValueError, match="unexpected text"):
        parse_numbers("1 2 import os")


@pytest.mark.parametrize(("over", "size", "message"), [
    ({"R": _nums(1.1 * np.eye(3))}, "768x576", "R is not a rotation"),
    ({"R": _nums(np.diag([1.0, 1.0, -1.0]))}, "768x576", "R is not a rotation"),
    ({"T": "0.2,0"}, "768x576", "T must have 3 numbers"),
    ({"M1": "1000,0,384,0,nan,288,0,0,1"}, "768x576", "NaN"),
    ({"D2": "0.1,0.2,0.3"}, "768x576", "distortion must have"),
    ({}, "200x100", "principal point"),
    ({}, None, "image size"),
    ({"M2": "foo.txt"}, "768x576", "neither a file nor a list of numbers"),
])
def test_inconsistent_input_is_refused(tmp_path, capsys, over, size, message) -> None:
    out = tmp_path / "rig.yaml"
    argv = ["rig", *_args(make_tm765_rig(seed=0), **over), "-o", str(out)]
    argv += ["--size", size] if size else []
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("trajsig rig: error:") and message in err and "\n" not in err
    assert not out.exists()


def test_given_e_must_match_r_and_t(tmp_path, capsys) -> None:
    truth = make_tm765_rig(seed=0)
    p = tmp_path / "e.txt"
    p.write_text(f"E = [{_nums(truth.E.T)}]\n", encoding="utf-8")       # transposed: wrong
    out = tmp_path / "rig.yaml"
    assert main(["rig", *_args(truth), "--params", str(p), "--size", "768x576", "-o", str(out)]) == 1
    assert "does not match R and T" in capsys.readouterr().err
    assert not out.exists()
    p.write_text(f"E = [{_nums(-3.0 * truth.E)}]\n", encoding="utf-8")   # scale and sign are free
    assert main(["rig", *_args(truth), "--params", str(p), "--size", "768x576", "-o", str(out)]) == 0
