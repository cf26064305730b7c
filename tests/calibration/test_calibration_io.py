"""Rig files (OpenCV FileStorage YAML with stereo_calib keys, JSON), ROS camera_info, image sources."""

from __future__ import annotations

import json

import cv2
import numpy as np
import pytest
from trajsig.calibration.image_io import SourceError, VideoSpec, expand_source, iter_grey_frames, read_grey
from trajsig.calibration.rectify import rectification_products, rectify
from trajsig.calibration.rig import RigError, StereoRig
from trajsig.calibration.rig_io import camera_info_yaml, load_rig, save_camera_info, save_rig
from trajsig.calibration.synthetic import make_tm765_rig


@pytest.fixture(scope="module")
def rig() -> StereoRig:
    r = make_tm765_rig(seed=2)
    return StereoRig(r.left, r.right, r.R, r.T, square_size=0.025, rms=0.123)


@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".json"])
def test_round_trip(tmp_path, rig, suffix) -> None:
    p = tmp_path / f"rig{suffix}"
    save_rig(rig, p)
    back = load_rig(p)
    for a, b in ((back.left, rig.left), (back.right, rig.right)):
        np.testing.assert_allclose(a.K, b.K, rtol=1e-15)
        np.testing.assert_allclose(a.dist, b.dist, rtol=1e-15)
        assert a.image_size == b.image_size
    np.testing.assert_allclose(back.R, rig.R, rtol=1e-15)
    np.testing.assert_allclose(back.T, rig.T, rtol=1e-15)
    assert back.square_size == 0.025 and back.rms == pytest.approx(0.123)
    assert set(back.rectification) == {"R1", "R2", "P1", "P2", "Q"}
    assert list(tmp_path.iterdir()) == [p]  # no temporary files left behind


def test_yaml_has_stereo_calib_keys_readable_by_opencv(tmp_path, rig) -> None:
    p = tmp_path / "rig.yaml"
    save_rig(rig, p)
    if hasattr(cv2, "FILE_STORAGE_FORMAT_YAML_1_0"):
        assert p.read_text().startswith("%YAML:1.0\n")  # the header stereo_calib's files have
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)
    for k in ("M1", "D1", "M2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q"):
        assert not fs.getNode(k).empty(), k
    np.testing.assert_allclose(fs.getNode("M1").mat(), rig.left.K)
    np.testing.assert_allclose(fs.getNode("T").mat().ravel(), rig.T)
    E = fs.getNode("E").mat()
    np.testing.assert_allclose(E / np.linalg.norm(E), rig.E / np.linalg.norm(rig.E), atol=1e-12)
    assert fs.getNode("image_width").real() == 768 and fs.getNode("image_height").real() == 576
    assert fs.getNode("rms").real() == pytest.approx(0.123)
    assert fs.getNode("square_size").real() == pytest.approx(0.025)
    fs.release()
    d = json.loads(save_json(tmp_path, rig).read_text())
    assert {"M1", "D1", "M2", "D2", "R", "T", "E", "F", "R1", "R2", "P1", "P2", "Q", "image_width",
            "image_height", "square_size", "rms"} <= set(d)


def save_json(tmp_path, rig):
    p = tmp_path / "rig.json"
    save_rig(rig, p)
    return p


def test_reads_a_file_written_the_stereo_calib_way(tmp_path, rig) -> None:
    """OpenCV's sample writes with FileStorage and its own header; 8 distortion coefficients."""
    p = tmp_path / "extr.yml"
    fs = cv2.FileStorage(str(p), cv2.FILE_STORAGE_WRITE)
    d8 = np.array([[-0.2, 0.1, 0.001, -0.001, 0.0, 0.0, 0.0, 0.0]])
    fs.write("M1", rig.left.K)
    fs.write("D1", d8)
    fs.write("M2", rig.right.K)
    fs.write("D2", d8)
    fs.write("R", rig.R)
    fs.write("T", rig.T.reshape(3, 1))
    fs.write("image_width", 768)
    fs.write("image_height", 576)
    fs.release()
    back = load_rig(p)
    assert back.left.dist.size == 8 and np.isnan(back.rms) and back.square_size == 1.0


@pytest.mark.parametrize("text,needle", [
    ("garbage: [1, 2", "not a readable"),
    ("%YAML:1.0\nM1: 3\n", "lacks key"),
    ("M1: !!opencv-matrix\n  rows: 2\n  cols: 2\n  dt: d\n  data: [1, 2, 3, 4]\nD1: [0, 0, 0, 0]\n"
     "M2: 1\nD2: 1\nR: 1\nT: 1\nimage_width: 3\nimage_height: 4\n", "M1 must be 3x3"),
])
def test_malformed_yaml_raises_rig_error(tmp_path, text, needle) -> None:
    p = tmp_path / "bad.yaml"
    p.write_text(text)
    with pytest.raises(RigError, match=needle) as e:
        load_rig(p)
    assert "\n" not in str(e.value) and "bad.yaml" in str(e.value)


def test_malformed_json_and_bad_values(tmp_path, rig) -> None:
    p = tmp_path / "bad.json"
    p.write_text('{"M1": 1')
    with pytest.raises(RigError, match="not valid JSON"):
        load_rig(p)
    d = json.loads(save_json(tmp_path, rig).read_text())
    d["R"] = [[1, 0, 0], [0, 1, 0], [0, 0, -1]]  # a reflection, not a rotation
    p.write_text(json.dumps(d))
    with pytest.raises(RigError, match="rotation"):
        load_rig(p)
    with pytest.raises(RigError, match="must end in"):
        save_rig(rig, tmp_path / "rig.txt")
    with pytest.raises(RigError, match="not found"):
        load_rig(tmp_path / "missing.yaml")


def test_camera_info(tmp_path, rig) -> None:
    save_camera_info(rig, tmp_path / "l.yaml", tmp_path / "r.yaml")
    text = (tmp_path / "r.yaml").read_text()
    assert "distortion_model: plumb_bob" in text and "camera_name: right" in text
    assert "image_width: 768" in text and "projection_matrix:\n  rows: 3\n  cols: 4" in text
    # parse the ROS layout back (it is YAML flow sequences that OpenCV's parser reads too)
    fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    data = fs.getNode("camera_matrix").getNode("data")
    K = np.array([data.at(i).real() for i in range(9)]).reshape(3, 3)
    np.testing.assert_allclose(K, rig.right.K)
    assert "rational_polynomial" in camera_info_yaml(
        type(rig.left)(rig.left.K, np.r_[rig.left.dist, 0, 0, 0], rig.left.image_size))


def test_rectification_makes_epipolar_lines_rows(rig) -> None:
    from trajsig.calibration.projection import project_stereo

    rect = rectify(rig, alpha=0)
    prods = rectification_products(rig, alpha=0)
    np.testing.assert_allclose(prods["P2"], rect.P2)
    rng = np.random.default_rng(0)
    X = np.column_stack([rng.uniform(-0.2, 0.2, 50), rng.uniform(-0.15, 0.15, 50), rng.uniform(0.8, 2, 50)])
    pl, pr = project_stereo(rig, X)
    # rectified coordinates of the raw points
    ql = cv2.undistortPoints(pl.reshape(-1, 1, 2), rig.left.K, rig.left.dist, R=rect.R1, P=rect.P1,
                             criteria=(3, 100, 1e-12)).reshape(-1, 2)
    qr = cv2.undistortPoints(pr.reshape(-1, 1, 2), rig.right.K, rig.right.dist, R=rect.R2, P=rect.P2,
                             criteria=(3, 100, 1e-12)).reshape(-1, 2)
    assert np.abs(ql[:, 1] - qr[:, 1]).max() < 1e-6
    # the remap tables agree with the point mapping: the map at a rectified pixel points back to
    # the raw pixel it came from
    u, v = np.rint(ql[0]).astype(int)
    raw = np.array([rect.map1x[v, u], rect.map1y[v, u]])
    back = cv2.undistortPoints(raw.reshape(1, 1, 2).astype(np.float64), rig.left.K, rig.left.dist,
                               R=rect.R1, P=rect.P1, criteria=(3, 100, 1e-12)).ravel()
    assert np.abs(back - [u, v]).max() < 0.01


def test_image_sources(tmp_path) -> None:
    d = tmp_path / "imgs"
    d.mkdir()
    for name in ("img10.png", "img2.png", "img1.png"):
        cv2.imwrite(str(d / name), np.full((8, 10, 3), 100, np.uint8))
    (d / "notes.txt").write_text("x")
    files = expand_source(d)
    assert [f.name for f in files] == ["img1.png", "img2.png", "img10.png"]
    assert [f.name for f in expand_source(str(d / "img1*.png"))] == ["img1.png", "img10.png"]
    _names, frames = zip(*iter_grey_frames(files), strict=True)
    assert frames[0].shape == (8, 10) and frames[0].dtype == np.uint8
    with pytest.raises(SourceError, match="no such file"):
        expand_source(tmp_path / "nothing")
    with pytest.raises(SourceError, match="glob matches no image"):
        expand_source(str(tmp_path / "*.jpg"))
    (tmp_path / "empty").mkdir()
    with pytest.raises(SourceError, match="no image files"):
        expand_source(tmp_path / "empty")
    bad = d / "broken.png"
    bad.write_bytes(b"not a png")
    with pytest.raises(SourceError, match=r"broken\.png"):
        read_grey(bad)


def test_video_source_every_kth_frame(tmp_path) -> None:
    p = tmp_path / "v.avi"
    vw = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    if not vw.isOpened():
        pytest.skip("no MJPG writer in this OpenCV build")
    for k in range(10):
        vw.write(np.full((48, 64, 3), 20 * k, np.uint8))
    vw.release()
    spec = expand_source(p)
    assert isinstance(spec, VideoSpec) and spec.size == (64, 48) and spec.n_frames == 10
    got = list(iter_grey_frames(spec, step=3))
    assert [n.rsplit("frame", 1)[1] for n, _ in got] == ["000000", "000003", "000006", "000009"]
    assert abs(float(got[1][1].mean()) - 60) < 3
