"""Frame sources, sync policies, corrupt frames and the ``trajsig track`` command line."""

from __future__ import annotations

import warnings
from pathlib import Path

import cv2
import numpy as np
import pytest
from capture_scenes import scene
from trajsig.calibration.rig_io import save_rig
from trajsig.capture.errors import CaptureError
from trajsig.capture.sources import (
    CaptureWarning,
    ImageFolderSource,
    StereoSource,
    VideoFileSource,
    open_source,
)
from trajsig.capture.stereo_tracking import track_stereo
from trajsig.signature.trajectory_io import load_trajectory

from trajsig.cli import main


class _Fake:
    """A frame source of n tiny frames at a given rate."""

    def __init__(self, n: int, fps: float, name: str = "fake") -> None:
        self.n_frames, self.fps, self.name, self.size = n, fps, name, (8, 6)

    def __iter__(self):
        for i in range(self.n_frames):
            yield i, i / self.fps, np.full((6, 8), i, np.uint8)


def test_strict_sync_refuses_mismatched_streams_truncate_and_timestamps_pair_them() -> None:
    with pytest.raises(CaptureError, match=r"10 frames.*12.*--sync truncate"):
        StereoSource(_Fake(10, 25), _Fake(12, 25))
    with pytest.raises(CaptureError, match=r"25 fps.*30 fps"):
        StereoSource(_Fake(10, 25), _Fake(10, 30))
    pairs = list(StereoSource(_Fake(10, 25), _Fake(12, 25), sync="truncate"))
    assert [p.index for p in pairs] == list(range(10))
    assert all(int(p.left[0, 0]) == int(p.right[0, 0]) for p in pairs)
    # 25 fps left, 50 fps right: left frame k (t = k/25) pairs with right frame 2k
    pairs = list(StereoSource(_Fake(10, 25), _Fake(20, 50), sync="timestamps"))
    assert [int(p.right[0, 0]) for p in pairs] == [2 * k for k in range(10)]
    # 25 fps left, 10 fps right (t = 0 .. 0.3 s): nearest right frame; none beyond half a period
    pairs = list(StereoSource(_Fake(10, 25), _Fake(4, 10), sync="timestamps"))
    got = [None if p.right is None else int(p.right[0, 0]) for p in pairs]
    assert got == [0, 0, 1, 1, 2, 2, 2, 3, 3, None]
    with pytest.raises(CaptureError, match="unknown sync"):
        StereoSource(_Fake(1, 25), _Fake(1, 25), sync="nearest")


def _write_folders(tmp: Path, n: int) -> tuple[Path, Path, Path]:
    sc = scene("short")
    dl, dr = tmp / "left", tmp / "right"
    dl.mkdir()
    dr.mkdir()
    for k in range(n):
        left, right = sc.render(k)
        cv2.imwrite(str(dl / f"img{k}.bmp"), left)       # natural sort: img2 < img10
        cv2.imwrite(str(dr / f"img{k}.bmp"), right)
    rig = tmp / "rig.yaml"
    save_rig(sc.rig, rig)
    return dl, dr, rig


def test_image_folders_with_a_corrupt_frame_give_a_warning_and_a_nan_row(tmp_path: Path) -> None:
    dl, dr, _ = _write_folders(tmp_path, 16)
    (dl / "img12.bmp").write_bytes(b"not an image at all")
    src = open_source(dl)
    assert isinstance(src, ImageFolderSource) and src.n_frames == 16 and src.size == (768, 576)
    sc = scene("short")
    rois = [(uv[0] - r, uv[1] - r, 2 * r, 2 * r) for uv, r in
            ((sc.truth.uv_left[0], sc.truth.radius_px[0, 0]),
             (sc.truth.uv_right[0], sc.truth.radius_px[0, 1]))]
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        res = track_stereo(StereoSource(open_source(dl), open_source(dr)), sc.rig, roi_left=rois[0],
                           roi_right=rois[1])
    assert any(issubclass(w.category, CaptureWarning) and "img12.bmp" in str(w.message) for w in rec)
    tj = res.trajectory
    assert len(tj) == 16 and res.n_unreadable == 1
    assert not tj.valid[12] and tj.columns["status"][12] == 5
    assert tj.valid[13:].all() and tj.valid[:12].all()
    e = np.linalg.norm(tj.xyz - sc.truth.xyz[:16], axis=1)
    assert 1000 * np.sqrt(np.nanmean(e**2)) < 3.0


def test_video_files_roundtrip_and_unreadable_video(tmp_path: Path) -> None:
    sc = scene("short")
    p = tmp_path / "left.avi"
    wr = cv2.VideoWriter(str(p), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (768, 576))
    assert wr.isOpened()
    for k in range(5):
        wr.write(sc.render(k)[0])
    wr.release()
    src = open_source(p)
    assert isinstance(src, VideoFileSource) and src.fps == pytest.approx(25.0)
    frames = list(src)
    assert [f[0] for f in frames] == list(range(5)) and frames[4][2].shape == (576, 768, 3)
    # a corrupt frame mid-stream: a warning and a lost (None) frame, the stream goes on
    data = bytearray(p.read_bytes())
    soi = [i for i in range(len(data) - 1) if data[i] == 0xFF and data[i + 1] == 0xD8]
    assert len(soi) == 5
    data[soi[2]:soi[2] + 400] = bytes(400)
    broken = tmp_path / "corrupt.avi"
    broken.write_bytes(bytes(data))
    with warnings.catch_warnings(record=True) as rec:
        warnings.simplefilter("always")
        frames = list(open_source(broken))
    assert [f[0] for f in frames] == list(range(5)) and frames[2][2] is None
    assert frames[3][2] is not None
    assert any("frame 2 cannot be decoded" in str(w.message) for w in rec)
    bad = tmp_path / "broken.mp4"
    bad.write_bytes(b"\x00" * 1000)
    with pytest.raises(ValueError, match=r"broken\.mp4"):
        open_source(bad)


def test_track_command(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dl, dr, rig = _write_folders(tmp_path, 20)
    out = tmp_path / "traj.csv"
    dbg = tmp_path / "debug.mp4"
    args = ["track", "--left", str(dl), "--right", str(dr), "--rig", str(rig), "-o", str(out)]
    assert main([*args, "--debug-video", str(dbg)]) == 0
    tj = load_trajectory(out)
    assert len(tj) == 20 and tj.n_valid == 20
    assert {"frame", "reproj_err_px", "epipolar_err_px"} <= set(tj.columns)
    cap = cv2.VideoCapture(str(dbg))
    ok, frame = cap.read()
    assert ok and frame.shape == (576, 1536, 3)
    cap.release()
    # existing output without --force: refused, file untouched
    before = out.read_bytes()
    assert main(args) == 1
    assert "exists" in capsys.readouterr().err and out.read_bytes() == before
    # ROI outside the frame: one-line error, no output written
    out2 = tmp_path / "t2.csv"
    assert main([*args[:-1], str(out2), "--roi-left", "760,10,30,30", "--roi-right", "10,10,30,30"]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("trajsig track: error:") and "outside" in err and "\n" not in err
    assert not out2.exists()
    # a rig whose image size does not match the streams
    small = tmp_path / "small.yaml"
    from trajsig.calibration.synthetic import make_tm765_rig
    save_rig(make_tm765_rig(seed=0, image_size=(640, 480)), small)
    assert main(["track", "--left", str(dl), "--right", str(dr), "--rig", str(small), "-o", str(out2)]) == 1
    assert "640x480" in capsys.readouterr().err and not out2.exists()
    # unreadable stream
    assert main(["track", "--left", str(tmp_path / "nope"), "--right", str(dr), "--rig", str(rig),
                 "-o", str(out2)]) == 1
    assert "nope" in capsys.readouterr().err
