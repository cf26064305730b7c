"""Rerun logging: write a recording from known data, read it back and check entities, component
types, row counts and values (rerun.chunk.RrdReader), and that `rerun rrd verify` accepts it."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from trajsig.calibration.rig import Camera, StereoRig
from trajsig.signature.curves import helix
from trajsig.signature.trajectory import Trajectory

from trajsig import rerun_log as rl

N = 60
LOST = slice(25, 31)  # 6 lost samples


def _rig() -> StereoRig:
    K = np.array([[1000.0, 0, 383.5], [0, 990.0, 287.5], [0, 0, 1]])
    cam = Camera(K, [-0.1, 0.05, 0.001, -0.001, 0.0], (768, 576))
    ang = np.deg2rad(6.0)
    R = np.array([[np.cos(ang), 0, -np.sin(ang)], [0, 1, 0], [np.sin(ang), 0, np.cos(ang)]])
    return StereoRig(cam, cam, R, [-0.2, 0.001, 0.01])


def _scene():
    c = helix(a=0.1, b=0.02, turns=1.2, n=N, duration=N / 25.0)
    xyz = c.xyz + np.array([0.0, 0.0, 1.0])
    lost = xyz.copy()
    lost[LOST] = np.nan
    frames = np.arange(N) + 3  # source frames do not start at 0
    traj = Trajectory(c.t, lost, {"frame": frames, "reproj_err_px": np.linspace(0.1, 0.3, N),
                                  "epipolar_err_px": np.linspace(0.0, 0.2, N)})
    return c, traj, xyz, frames


@pytest.fixture(scope="module")
def recording(tmp_path_factory: pytest.TempPathFactory) -> dict:
    c, traj, xyz, frames = _scene()
    rig = _rig()
    path = tmp_path_factory.mktemp("rr") / "t.rrd"
    tracks = {}
    for v in rl.VIEWS:
        centre = np.column_stack([np.linspace(300, 400, N), np.full(N, 250.0)])
        centre[LOST] = np.nan
        window = np.column_stack([centre - 20, np.full((N, 2), 40.0)])
        tracks[v] = rl.ViewTrack(frames, centre, window)
    rng = np.random.default_rng(1)
    img = rng.integers(0, 255, (576, 768, 3), dtype=np.uint8)
    sig = c.signature()
    with rl.RunLogger(path, blueprint=rl.default_blueprint(["faithful", "mirror"]), image_scale=0.5,
                      recording_name="test") as log:
        log.log_rig(rig)
        for k in range(N):
            log.log_frame(int(frames[k]), float(traj.t[k]), {"left": img, "right": img[:, ::-1]}, tracks)
        updates = log.log_growing_trajectory("world/trajectory/tracked", traj, rl.TRACKED_COLOR, head=True)
        log.log_growing_trajectory("world/trajectory/smoothed", Trajectory(c.t, xyz, {"frame": frames}),
                                   rl.SMOOTHED_COLOR)
        log.log_reproductions({"faithful": Trajectory(c.t, xyz), "mirror": Trajectory(c.t, xyz * [-1, 1, 1])})
        n_frenet = log.log_frenet(Trajectory(c.t, xyz, {"frame": frames}), max_frames=20)
        path_idx = np.column_stack([np.arange(N), np.arange(N)])
        n_lines = log.log_dtw("faithful", xyz, xyz, path_idx, max_lines=30)
        log.log_signature(sig.replace(kappa_se=np.full(len(sig), 0.05)), "tracked", frames=frames)
        log.log_signature(sig.replace(kappa=sig.kappa * 1.01), "faithful", frames=frames,
                          color=rl.variant_color(0))
        log.log_error_series(traj)
        log.log_report({"frames": {"total": N, "tracked": int(traj.n_valid)}, "rms_mm": 1.25})
    return {"path": path, "traj": traj, "xyz": xyz, "frames": frames, "rig": rig, "updates": updates,
            "n_frenet": n_frenet, "n_lines": n_lines, "sig": sig, "tracks": tracks, "img": img}


def test_rrd_verify_accepts_recording(recording: dict) -> None:
    exe = Path(sys.executable).parent / "rerun"
    cmd = [str(exe)] if exe.exists() else [sys.executable, "-m", "rerun"]
    res = subprocess.run([*cmd, "rrd", "verify", str(recording["path"])], capture_output=True, text=True,
                         timeout=60)
    assert res.returncode == 0, res.stderr
    assert rl.blueprint_count(recording["path"]) == 1


def test_entities_component_types_and_rows(recording: dict) -> None:
    s = rl.summarize_rrd(recording["path"])
    n_valid = int(recording["traj"].n_valid)
    expect = {
        "world": ({"ViewCoordinates"}, 0),
        "world/cam_left": ({"Pinhole", "Transform3D"}, 0),
        "world/cam_right": ({"Pinhole", "Transform3D"}, 0),
        "world/cam_left/image": ({"EncodedImage"}, N),
        "world/cam_right/image": ({"EncodedImage"}, N),
        "world/cam_left/image/window": ({"Boxes2D", "Clear"}, N),
        "world/cam_left/image/centre": ({"Points2D", "Clear"}, N),
        "world/trajectory/tracked": ({"LineStrips3D"}, recording["updates"]),
        "world/trajectory/tracked/head": ({"Points3D", "Clear"}, N),
        "world/trajectory/smoothed": ({"LineStrips3D"}, N),
        "world/reproduction/faithful": ({"LineStrips3D"}, 0),
        "world/reproduction/mirror": ({"LineStrips3D"}, 0),
        "world/reproduction/faithful/label": ({"Points3D"}, 0),
        "world/frenet/T": ({"Arrows3D"}, 0),
        "world/frenet/head/B": ({"Arrows3D"}, N),
        "world/dtw/faithful/warping": ({"LineStrips3D"}, 0),
        "signature/kappa/tracked": ({"Scalars", "SeriesLines"}, N),
        "signature/tau_s/faithful": ({"Scalars", "SeriesLines"}, N),
        "signature/speed/tracked": ({"Scalars", "SeriesLines"}, N),
        "signature/kappa/tracked_band": ({"Scalars", "SeriesLines"}, N),
        "errors/reproj_err_px": ({"Scalars", "SeriesLines"}, N),
        "report": ({"TextDocument"}, 0),
    }
    for ent, (arch, rows) in expect.items():
        assert ent in s, ent
        assert s[ent].archetypes == arch, (ent, s[ent].archetypes)
        assert s[ent].rows == rows, (ent, s[ent].rows)
    assert recording["updates"] == N
    assert "rerun.components.Blob" in s["world/cam_left/image"].component_types
    assert "rerun.components.PinholeProjection" in s["world/cam_right"].component_types
    assert "rerun.components.TransformRelation" in s["world/cam_right"].component_types
    assert s["world/cam_left/image"].timelines == {"frame", "time"}
    # The moving head is cleared exactly on the lost frames.
    t, _ = rl.read_component(recording["path"], "world/trajectory/tracked/head", "Clear:is_recursive")
    assert list(t) == list(recording["frames"][LOST])
    t, pts = rl.read_component(recording["path"], "world/trajectory/tracked/head", "Points3D:positions")
    assert len(pts) == n_valid


def test_growing_trajectory_values_and_gap(recording: dict) -> None:
    t, rows = rl.read_component(recording["path"], "world/trajectory/tracked", "LineStrips3D:strips")
    assert list(t) == list(recording["frames"])
    last = rows[-1]
    assert [len(s) for s in last] == [LOST.start, N - LOST.stop]  # split at the lost samples
    xyz = recording["xyz"]
    np.testing.assert_allclose(np.array(last[0]), xyz[: LOST.start], atol=1e-6)   # float32 storage
    np.testing.assert_allclose(np.array(last[1]), xyz[LOST.stop:], atol=1e-6)
    # At frame k the strip holds exactly the valid samples up to k.
    for k in (0, 10, LOST.start + 2, N - 1):
        n_pts = sum(len(s) for s in rows[k])
        expected = int(np.sum(recording["traj"].valid[: k + 1]))
        assert n_pts == (expected if k > 0 else 0)  # one point is no polyline


def test_rig_transforms_and_scaled_pinholes(recording: dict) -> None:
    rig = recording["rig"]
    _, tr = rl.read_component(recording["path"], "world/cam_right", "Transform3D:translation")
    _, mat = rl.read_component(recording["path"], "world/cam_right", "Transform3D:mat3x3")
    np.testing.assert_allclose(np.array(tr[0][0]), rig.T, atol=1e-7)
    # rerun stores mat3x3 column-major
    np.testing.assert_allclose(np.array(mat[0][0]).reshape(3, 3).T, rig.R, atol=1e-7)
    _, K = rl.read_component(recording["path"], "world/cam_left", "Pinhole:image_from_camera")
    _, res = rl.read_component(recording["path"], "world/cam_left", "Pinhole:resolution")
    Kl = np.array(K[0][0]).reshape(3, 3).T
    assert res[0][0] == [384.0, 288.0]
    np.testing.assert_allclose(Kl[0, 0], 500.0)
    np.testing.assert_allclose(Kl[:2, 2], [192.0, 144.0])  # centred principal point stays centred


def test_images_are_scaled_jpegs_with_windows(recording: dict) -> None:
    _, blobs = rl.read_component(recording["path"], "world/cam_left/image", "EncodedImage:blob")
    img = cv2.imdecode(np.frombuffer(bytes(blobs[0][0]), np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (288, 384, 3)
    ref = cv2.resize(recording["img"], (384, 288), interpolation=cv2.INTER_AREA)
    assert np.abs(img.astype(float) - ref).mean() < 25  # JPEG q80 of noise; a wrong image is ~85
    _, boxes = rl.read_component(recording["path"], "world/cam_left/image/window", "Boxes2D:half_sizes")
    assert len(boxes) == N - (LOST.stop - LOST.start)
    np.testing.assert_allclose(boxes[0][0], [10.0, 10.0])  # 40 px window at scale 0.5
    _, centres = rl.read_component(recording["path"], "world/cam_left/image/centre", "Points2D:positions")
    np.testing.assert_allclose(centres[0][0], [150.25, 125.25], atol=1e-4)  # (c + 0.5) * s
    _, mins = rl.read_component(recording["path"], "world/cam_left/image/window", "Boxes2D:centers")
    np.testing.assert_allclose(mins[0][0], [150.0, 125.0], atol=1e-4)  # window 280..320 x 230..270


def test_signature_series_values(recording: dict) -> None:
    _, band = rl.read_component(recording["path"], "signature/kappa/tracked_band", "Scalars:scalars")
    np.testing.assert_allclose(np.array(band, dtype=float) - recording["sig"].kappa[:, None],
                               np.tile([0.1, -0.1], (len(band), 1)), atol=1e-12)
    t, vals = rl.read_component(recording["path"], "signature/kappa/tracked", "Scalars:scalars")
    assert list(t) == list(recording["frames"])
    np.testing.assert_allclose(np.concatenate(vals), recording["sig"].kappa)
    t_ns, _ = rl.read_component(recording["path"], "signature/kappa/tracked", "Scalars:scalars",
                                timeline="time")
    np.testing.assert_allclose(t_ns * 1e-9, recording["traj"].t, atol=1e-9)  # duration timeline in ns


def test_frenet_and_dtw_counts(recording: dict) -> None:
    assert recording["n_frenet"] == 20
    _, arrows = rl.read_component(recording["path"], "world/frenet/T", "Arrows3D:vectors")
    v = np.array(arrows[0])
    assert v.shape == (20, 3)
    lengths = np.linalg.norm(v, axis=1)
    np.testing.assert_allclose(lengths, lengths[0], rtol=1e-5)  # unit tangents times one length
    assert recording["n_lines"] == 30
    _, lines = rl.read_component(recording["path"], "world/dtw/faithful/warping", "LineStrips3D:strips")
    segs = np.array(lines[0])
    assert segs.shape == (30, 2, 3)
    # identical curves, identity path: each warping line is exactly the display offset
    d = segs[:, 1] - segs[:, 0]
    np.testing.assert_allclose(d, np.tile(d[0], (30, 1)), atol=1e-6)
    assert d[0][0] > 0 and abs(d[0][1]) < 1e-9 and abs(d[0][2]) < 1e-9


def test_variant_labels_apart(recording: dict) -> None:
    """Each variant's name sits at its own sample: (i + 0.5)/n along its path."""
    xyz = recording["xyz"]
    for i, (name, pts) in enumerate((("faithful", xyz), ("mirror", xyz * [-1, 1, 1]))):
        c = pts.mean(axis=0)
        ent = f"world/reproduction/{name}/label"
        _, lab = rl.read_component(recording["path"], ent, "Points3D:labels")
        _, pos = rl.read_component(recording["path"], ent, "Points3D:positions")
        assert lab[0] == [name]
        want = c + rl.LABEL_PUSH * (pts[int((i + 0.5) / 2 * N)] - c)
        np.testing.assert_allclose(pos[0][0], want, atol=1e-6)
    _, strip_labels = rl.read_component(recording["path"], "world/reproduction/faithful",
                                        "LineStrips3D:labels")
    assert strip_labels == []  # no label on the strip itself (it was drawn on top of the others)


def test_last_frame(recording: dict) -> None:
    assert rl.last_frame(recording["path"], "world/cam_left/image") == int(recording["frames"][-1])
    assert rl.last_frame(recording["path"], "report") is None


def test_report_document(recording: dict) -> None:
    _, text = rl.read_component(recording["path"], "report", "TextDocument:text")
    assert "tracked: 54" in text[0][0] and "rms_mm: 1.25" in text[0][0]


# --- pure helpers -----------------------------------------------------------------------------

def test_frenet_frames_match_helix_truth() -> None:
    c = helix(a=0.1, b=0.03, turns=1.0, n=200, duration=4.0)
    fr = rl.frenet_frames(c.xyz, c.t)
    inner = slice(2, -2)  # one-sided differences at the ends
    for j, truth in enumerate((c.T, c.N, c.B)):
        cosang = np.einsum("ij,ij->i", fr[inner, :, j], truth[inner])
        assert np.degrees(np.arccos(np.clip(cosang, -1, 1))).max() < 1.0
    straight = np.column_stack([np.linspace(0, 1, 20), np.zeros(20), np.zeros(20)])
    assert np.all(np.isnan(rl.frenet_frames(straight)[:, :, 1]))  # N undefined on a line


def test_viewer_pixels_match_cv2_resize() -> None:
    """A Gaussian dot at OpenCV (x, y) lands at viewer_pixels((x, y), s) - 0.5 (OpenCV convention)
    in the INTER_AREA-resized image: Rerun's pixel centres are at half-integers."""
    h, w = 200, 300
    yy, xx = np.mgrid[0:h, 0:w]
    x0, y0 = 121.3, 77.8
    img = np.exp(-((xx - x0) ** 2 + (yy - y0) ** 2) / (2 * 6.0**2))
    small = cv2.resize(img, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    ys, xs = np.mgrid[0:h // 2, 0:w // 2]
    centroid = np.array([(xs * small).sum(), (ys * small).sum()]) / small.sum()
    np.testing.assert_allclose(centroid, rl.viewer_pixels(np.array([x0, y0]), 0.5) - 0.5, atol=0.02)


def test_growth_updates_budget() -> None:
    assert list(rl.growth_updates(5)) == [0, 1, 2, 3, 4]
    u = rl.growth_updates(10_000, point_budget=1_000_000)
    assert u[0] == 0 and u[-1] == 9_999 and u.size == 100
    assert np.all(np.diff(u) > 0)


def test_frames_for_times() -> None:
    ref_t = np.arange(10) / 25.0
    ref_f = np.arange(10) + 100
    t = np.array([0.0, 0.2, 0.5, -0.04])
    np.testing.assert_array_equal(rl.frames_for_times(t, ref_t, ref_f, 25.0), [100, 105, 112, 99])
    np.testing.assert_array_equal(rl.frames_for_times(t, ref_t, None, 25.0), [0, 5, 12, -1])


@settings(max_examples=40, deadline=None)
@given(st.lists(st.booleans(), min_size=0, max_size=40))
def test_split_strips_keeps_valid_runs(mask: list[bool]) -> None:
    n = len(mask)
    xyz = np.arange(3 * n, dtype=float).reshape(n, 3)
    xyz[~np.array(mask, dtype=bool)] = np.nan
    strips = rl.split_strips(xyz)
    runs = rl.valid_runs(xyz)
    assert sum(b - a for a, b in runs) == int(np.sum(mask))
    assert [len(s) for s in strips] == [b - a for a, b in runs if b - a >= 2]
    for s in strips:
        assert np.all(np.isfinite(s)) and np.all(np.diff(s[:, 0]) == 3)  # consecutive rows only


def test_bad_arguments() -> None:
    with pytest.raises(ValueError, match="image_scale"):
        rl.RunLogger("/nonexistent/x.rrd", image_scale=2.0)
    with pytest.raises(ValueError, match="frames"):
        rl.ViewTrack(np.arange(3), np.zeros((2, 2)), np.zeros((3, 4)))


def test_unreadable_frame_clears_image(tmp_path: Path) -> None:
    path = tmp_path / "u.rrd"
    img = np.zeros((20, 30), np.uint8)
    with rl.RunLogger(path) as log:
        log.log_frame(0, 0.0, {"left": img, "right": img})
        log.log_frame(1, 0.04, {"left": None, "right": img})
    t, _ = rl.read_component(path, "world/cam_left/image", "Clear:is_recursive")
    assert list(t) == [1]
    t, blobs = rl.read_component(path, "world/cam_right/image", "EncodedImage:blob")
    assert list(t) == [0, 1]
    grey = cv2.imdecode(np.frombuffer(bytes(blobs[0][0]), np.uint8), cv2.IMREAD_UNCHANGED)
    assert grey.shape == (20, 30)  # monochrome frames stay single-channel JPEGs


def test_dtw_path_out_of_range(tmp_path: Path) -> None:
    with rl.RunLogger(tmp_path / "x.rrd") as log, pytest.raises(ValueError, match="DTW path"):
        log.log_dtw("bad", np.zeros((3, 3)), np.zeros((3, 3)), np.array([[0, 0], [3, 1]]))
