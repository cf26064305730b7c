"""The built-in demo: a synthetic stereo rig, calibration views, a signing hand, the pipeline.

Everything is rendered from a seed (deterministic) and checked against its ground truth:

1. a TM-765-like stereo rig (768×576, distortion, toe-in, baseline 0.2 m) — the truth;
2. checkerboard views rendered through it (two partly outside one camera, which calibration
   must reject), written as ``calibration/left|right/NN.png``, then calibrated → ``rig.yaml``;
3. a skin-coloured hand signing a 3-D spiral about 1 m away (minimum-jerk timing, clutter,
   skin-like distractors, flicker, noise, an occluder for a few frames), written as
   ``left.avi``/``right.avi`` (MJPG) with its truth ``truth/hand.csv``;
4. :func:`trajsig.pipeline.run_into` on those videos with the *calibrated* rig, reproductions in
   several Section-4 variants, and ``demo.rrd``;
5. report.json gains ``calibration`` and ``ground_truth`` sections: calibration errors against
   the true rig, 3-D tracking error, signature error and reproduction error against the truth.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import cv2
import numpy as np

from trajsig.calibration.rig import StereoRig
from trajsig.pipeline import (
    PipelineConfig,
    PipelineResult,
    Processed,
    RunInputs,
    Tracked,
    describe_stage,
    error_stats,
    run_into,
    staged_output_dir,
)
from trajsig.pipeline.json_types import JsonDict
from trajsig.progress import Progress
from trajsig.reproduce.variant import Variant
from trajsig.signature.estimation.options import GapPolicy
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory import Trajectory

if TYPE_CHECKING:
    from trajsig.calibration.board import Board
    from trajsig.calibration.calibrate import CalibrationResult
    from trajsig.capture.hand_scene import HandScene

DEFAULT_OUT = "trajsig-demo"


def default_variants() -> dict[str, Variant]:
    """The reproduction variants the demo shows (paper Section 4)."""
    return {
        "faithful": Variant(),
        "scaled": Variant(scale=0.5),                                       # Section 4.2
        "reversed": Variant(reverse=True),                                  # Section 4.3
        "partial": Variant(skip_first=20, skip_last=20),                    # Section 4.3
        "slow": Variant(resample_step=0.5),                                 # Section 4.4
        "moved": Variant(start=(0.45, -0.05, 1.2), frame=np.eye(3)),        # Section 4.1
    }


@dataclass(frozen=True)
class DemoConfig:
    """Size and content of the demo (defaults: the full demo; :meth:`quick` for tests).

    Attributes:
        seed: everything random derives from it.
        n_frames, fps: the signing recording.
        shape, extent, duration, strokes: the hand path (capture.paths.HandPath: shape, size in
            metres, duration in seconds, number of minimum-jerk strokes).
        lead_in: seconds of rest before the stroke (negative: the recording starts that far into
            the stroke; with ``duration`` longer than the recording the hand never stops, so
            the curvature is defined everywhere).
        occlusion: (first frame, count) hidden by an occluder, or None.
        board_views, board_partial: calibration pairs, of which this many are partly outside one
            camera; board: inner corners (cols, rows); square: square size (m).
        baseline: rig baseline (m).
        variants: reproduction variants (name → :class:`Variant`).
        image_scale: camera images in the recording are resized by this factor.
        board_supersample: anti-aliasing of the board renders.
        monochrome: render the hand scene in grey levels, like the paper's TM-765 cameras.
    """

    seed: int = 7
    n_frames: int = 150
    fps: float = 25.0
    shape: str = "spiral"
    extent: float = 0.25
    duration: float = 8.0
    strokes: int = 1
    lead_in: float = -1.0
    occlusion: tuple[int, int] | None = (118, 6)
    board_views: int = 14
    board_partial: int = 2
    board: tuple[int, int] = (9, 6)
    square: float = 0.04
    baseline: float = 0.2
    variants: Mapping[str, Variant] = field(default_factory=default_variants)
    image_scale: float = 0.5
    board_supersample: int = 3
    monochrome: bool = False

    @classmethod
    def quick(cls, **changes: object) -> DemoConfig:
        """A smaller demo through the same code path (tests): fewer frames and views."""
        base = cls(n_frames=80, duration=4.0, lead_in=-0.5, occlusion=(62, 6), board_views=8,
                   board_partial=1, board_supersample=2)
        return replace(base, **changes)  # type: ignore[arg-type]


@dataclass(frozen=True, eq=False)
class DemoResult:
    """The demo's pipeline result plus its truth."""

    pipeline: PipelineResult
    true_rig: StereoRig
    calibrated_rig: StereoRig
    truth_xyz: np.ndarray
    truth_t: np.ndarray
    hidden: np.ndarray
    seconds: float


# --------------------------------------------------------------------------------------------
# Scene generation
# --------------------------------------------------------------------------------------------

def make_rig(cfg: DemoConfig) -> StereoRig:
    """The true rig."""
    from trajsig.calibration.synthetic import make_tm765_rig

    return make_tm765_rig(seed=cfg.seed, baseline=cfg.baseline, square_size=cfg.square)


def render_calibration(rig: StereoRig, cfg: DemoConfig, out: Path) -> tuple[Path, Path, Board]:
    """Render the checkerboard views and write them as ``out/left|right/NN.png`` (+ truth.json)."""
    from trajsig.calibration.board import Board
    from trajsig.calibration.synthetic import render_board_views, write_board_views

    board = Board(cfg.board[0], cfg.board[1], cfg.square)
    views = render_board_views(rig, board, cfg.board_views, seed=cfg.seed, monochrome=True,
                               n_partial=cfg.board_partial, supersample=cfg.board_supersample)
    left, right = write_board_views(views, out, rig=rig, board=board)
    return left, right, board


def calibrate_folders(left: Path, right: Path, board: Board) -> CalibrationResult:
    """Calibrate the rig from the two image folders (what ``trajsig calibrate`` does)."""
    from trajsig.calibration.calibrate import calibrate_images
    from trajsig.calibration.image_io import expand_source, read_grey

    def items(folder: Path) -> Iterator[tuple[str, np.ndarray]]:  # one image at a time
        for p in expand_source(folder):  # type: ignore[union-attr]
            yield p.name, read_grey(p)

    return calibrate_images(items(left), items(right), board)


def calibration_figures(result: CalibrationResult, truth: StereoRig) -> JsonDict:
    """Calibrated rig against the true one: focal lengths (%), principal points (px), baseline
    (%), relative rotation (deg), RMS (px), views used / rejected (with reasons)."""
    rig = result.rig
    out: JsonDict = {"rms_stereo_px": result.rms_stereo, "epipolar_mean_px": result.epipolar_mean_px,
                           "views_total": len(result.views), "views_used": result.n_used,
                           "rejected": {v.left: v.reason for v in result.views if not v.used}}
    for name, cal, tru in (("left", rig.left, truth.left), ("right", rig.right, truth.right)):
        out[f"focal_err_pct_{name}"] = float(100 * np.max(np.abs(np.array([cal.fx, cal.fy])
                                                                 / np.array([tru.fx, tru.fy]) - 1)))
        out[f"principal_err_px_{name}"] = float(np.linalg.norm(cal.principal_point - tru.principal_point))
    out["baseline_err_pct"] = float(100 * abs(rig.baseline / truth.baseline - 1))
    dR = rig.R @ truth.R.T
    out["rotation_err_deg"] = float(np.degrees(np.arccos(np.clip((np.trace(dR) - 1) / 2, -1, 1))))
    return out


def hand_scene(rig: StereoRig, cfg: DemoConfig) -> HandScene:
    """The synthetic signing-hand scene rendered through the true rig."""
    from trajsig.capture.hand_scene import HandScene, SceneConfig
    from trajsig.capture.paths import HandPath

    path = HandPath(shape=cfg.shape, extent=cfg.extent, duration=cfg.duration, n_strokes=cfg.strokes)
    scene_cfg = SceneConfig(path=path, n_frames=cfg.n_frames, fps=cfg.fps, lead_in=cfg.lead_in,
                            occlusion=cfg.occlusion, monochrome=cfg.monochrome, seed=cfg.seed)
    return HandScene(rig, scene_cfg)


def _open_writer(path: Path, fps: float, size: tuple[int, int]) -> cv2.VideoWriter:
    fourcc = cv2.VideoWriter_fourcc(*"MJPG")
    wr = cv2.VideoWriter(str(path), cv2.CAP_OPENCV_MJPEG, fourcc, fps, size)
    if not wr.isOpened():
        wr = cv2.VideoWriter(str(path), fourcc, fps, size)
    if not wr.isOpened():
        raise OSError(f"cannot write the video {path} (no MJPG encoder in this OpenCV)")
    return wr


def write_videos(scene: HandScene, out: Path, fps: float, progress: Callable[[int], None] | None = None
                 ) -> tuple[Path, Path]:
    """Render the scene frame by frame into ``out/left.avi`` and ``out/right.avi`` (MJPG), one
    frame in memory at a time."""
    paths = (out / "left.avi", out / "right.avi")
    writers: list[cv2.VideoWriter] = []
    try:
        for _k, _t, left, right in scene.frames():
            if not writers:
                size = (int(left.shape[1]), int(left.shape[0]))
                writers = [_open_writer(p, fps, size) for p in paths]
            # grey frames are written as 3 equal channels (OpenCV's grey MJPEG streams do not
            # decode cleanly with FFmpeg); the tracker recognises them as monochrome
            writers[0].write(left if left.ndim == 3 else cv2.cvtColor(left, cv2.COLOR_GRAY2BGR))
            writers[1].write(right if right.ndim == 3 else cv2.cvtColor(right, cv2.COLOR_GRAY2BGR))
            if progress is not None:
                progress(1)
    finally:
        for wr in writers:
            wr.release()
    if not writers:
        raise ValueError("the scene has no frames")
    return paths


# --------------------------------------------------------------------------------------------
# Ground truth figures
# --------------------------------------------------------------------------------------------

def _rows_at_frames(traj: Trajectory, n: int) -> np.ndarray:
    """Truth row (frame index) of each trajectory row."""
    f = traj.columns.get("frame")
    k = np.rint(f).astype(np.int64) if f is not None else np.arange(len(traj))
    if k.min() < 0 or k.max() >= n:
        raise ValueError("trajectory frames outside the truth's frames")
    return k


def _match_times(t_a: np.ndarray, t_b: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs of equal times (within tol)."""
    k = np.clip(np.searchsorted(t_b, t_a), 0, max(len(t_b) - 1, 0))
    k0 = np.clip(k - 1, 0, max(len(t_b) - 1, 0))
    k = np.where(np.abs(t_b[k0] - t_a) < np.abs(t_b[k] - t_a), k0, k)
    ok = np.abs(t_b[k] - t_a) <= tol
    return np.flatnonzero(ok), k[ok]


def signature_truth_figures(sig: Signature, sig_true: Signature, fps: float) -> JsonDict:
    """Measured signature against the truth's (the noise-free path described by the same
    estimator over the same span), sample by sample at equal times — over the interior samples
    (not flagged ``edge``/``stop``) and over all (``_all``) — and by DTW (``ubar_vs_truth``).
    Relative errors are divided by the truth's median |value|."""
    from trajsig.signature.matching.compare import compare_signatures

    ia, ib = _match_times(sig.t, sig_true.t, 0.25 / fps)
    out: JsonDict = {"samples_matched": int(ia.size)}
    inner = np.ones(ia.size, dtype=bool)
    for flag in ("edge", "stop"):
        if flag in sig.flags:
            inner &= ~np.asarray(sig.flags[flag])[ia]
    out["samples_interior"] = int(np.count_nonzero(inner))
    for ch in ("kappa", "tau"):
        a = np.asarray(getattr(sig, ch))[ia]
        b = np.asarray(getattr(sig_true, ch))[ib]
        d = np.abs(a - b)
        scale = float(np.nanmedian(np.abs(b))) if np.any(np.isfinite(b)) else float("nan")
        for suffix, sel in (("", inner), ("_all", np.ones_like(inner))):
            dd = d[sel]
            ok = np.any(np.isfinite(dd))
            out[f"{ch}_abs_err_median{suffix}"] = float(np.nanmedian(dd)) if ok else None
            out[f"{ch}_rel_err_median{suffix}"] = float(np.nanmedian(dd) / scale) if ok else None
    if sig.speed is not None and sig_true.speed is not None:
        d = np.abs(np.asarray(sig.speed)[ia] - np.asarray(sig_true.speed)[ib])
        out["speed_rel_err_median"] = float(np.nanmedian(d) / np.nanmedian(np.asarray(sig_true.speed)[ib]))
    cmp = compare_signatures(sig_true, sig)
    out["ubar_vs_truth"] = cmp.ubar
    return out


def truth_figures(truth_t: np.ndarray, truth_xyz: np.ndarray, hidden: np.ndarray, tracked: Tracked,
                  processed: Processed, config: PipelineConfig, fps: float) -> JsonDict:
    """Every stage against the scene's ground truth (lengths in metres)."""
    traj = tracked.trajectory
    n = truth_xyz.shape[0]
    rows = _rows_at_frames(traj, n)
    err = np.linalg.norm(traj.xyz - truth_xyz[rows], axis=1)
    visible = ~hidden[rows]
    valid = traj.valid
    out: JsonDict = {
        "tracking_3d_err_m": error_stats(err[valid]),
        "visible_frames": int(np.count_nonzero(visible)),
        "visible_tracked_fraction": float(np.count_nonzero(valid & visible)
                                          / max(np.count_nonzero(visible), 1)),
        "hidden_frames": int(np.count_nonzero(~visible)),
        "hidden_frames_lost": bool(np.all(~valid[~visible])),
    }
    sm = processed.smoothed
    rows_s = _rows_at_frames(sm, n) if "frame" in sm.columns else rows
    out["smoothed_3d_err_m"] = error_stats(np.linalg.norm(sm.xyz - truth_xyz[rows_s], axis=1)[sm.valid])
    # The truth described by the same estimator over the same span as the measured signature.
    sig = processed.signature
    span = (truth_t >= sig.t[0] - 0.25 / fps) & (truth_t <= sig.t[-1] + 0.25 / fps)
    truth_traj = Trajectory(truth_t[span], truth_xyz[span])
    sig_true = describe_stage(truth_traj, config.describe.replace(gaps=GapPolicy.FILL))
    out["signature"] = signature_truth_figures(processed.signature, sig_true, fps)
    reps: JsonDict = {}
    for name, v in processed.variants.items():
        if config.variants[name] != Variant():  # only the faithful one retraces the truth point by point
            continue
        rep = v.trajectory
        ia, ib = _match_times(rep.t, truth_t, 0.25 / fps)
        d = np.linalg.norm(rep.xyz[ia] - truth_xyz[ib], axis=1)
        reps[name] = {"rep_3d_err_m": error_stats(d)}
    out["reproduction"] = reps
    return out


# --------------------------------------------------------------------------------------------
# The demo
# --------------------------------------------------------------------------------------------

def run_demo(out: str | os.PathLike[str] = DEFAULT_OUT, config: DemoConfig | None = None, *,
             force: bool = False, say: Callable[[str], None] | None = None,
             progress: bool = False) -> DemoResult:
    """Render, calibrate, track, describe, reproduce and compare; everything into ``out``."""
    from trajsig.calibration.rig_io import save_rig

    cfg = config or DemoConfig()
    say = say or (lambda _m: None)
    t_start = time.perf_counter()
    out_p = Path(out)
    with staged_output_dir(out_p, force=force) as tmp:
        timings: dict[str, float] = {}
        true_rig = make_rig(cfg)
        (tmp / "truth").mkdir()
        save_rig(true_rig, tmp / "truth" / "rig_true.yaml")

        t0 = time.perf_counter()
        say(f"rendering {cfg.board_views} calibration views ({cfg.board[0]}x{cfg.board[1]} board)")
        cal_l, cal_r, board = render_calibration(true_rig, cfg, tmp / "calibration")
        timings["render_calibration"] = time.perf_counter() - t0

        t0 = time.perf_counter()
        say("calibrating the stereo rig")
        cal = calibrate_folders(cal_l, cal_r, board)
        save_rig(cal.rig, tmp / "rig.yaml")
        timings["calibrate"] = time.perf_counter() - t0
        cal_figs = calibration_figures(cal, true_rig)
        say(f"calibrated: stereo RMS {cal.rms_stereo:.3f} px, {cal.n_used} of {len(cal.views)} views used, "
            f"baseline error {cal_figs['baseline_err_pct']:.3f} %")

        t0 = time.perf_counter()
        scene = hand_scene(true_rig, cfg)
        say(f"rendering the signing hand ({cfg.n_frames} stereo frames)")
        with Progress(cfg.n_frames, "rendering", "pairs", enabled=progress) as bar:
            left, right = write_videos(scene, tmp, cfg.fps, bar.update)
        truth = scene.truth
        (tmp / "truth" / "hand.csv").write_text(truth.csv_text(), encoding="utf-8")
        timings["render_hand"] = time.perf_counter() - t0

        pcfg = PipelineConfig(variants=dict(cfg.variants), image_scale=cfg.image_scale)

        def extra(tracked: Tracked, processed: Processed) -> JsonDict:
            return {
                "demo": {"seed": cfg.seed, "frames": cfg.n_frames, "shape": cfg.shape,
                         "monochrome": cfg.monochrome,
                         "occlusion": list(cfg.occlusion) if cfg.occlusion else None,
                         "board_views": cfg.board_views, "timings_s": dict(timings)},
                "calibration": cal_figs,
                "ground_truth": truth_figures(truth.t, truth.xyz, truth.hidden, tracked, processed,
                                              pcfg, cfg.fps),
            }

        inputs = RunInputs(left, right, cal.rig, files={"rig": tmp / "rig.yaml"})
        res = run_into(tmp, inputs, pcfg, rrd=tmp / "demo.rrd", extra_report=extra, progress=progress,
                       say=say)
        truth_xyz, truth_t, hidden = truth.xyz, truth.t, truth.hidden
    files = {k: out_p / p.relative_to(tmp) for k, p in res.files.items()}
    files.update(calibration=out_p / "calibration", rig=out_p / "rig.yaml", left=out_p / "left.avi",
                 right=out_p / "right.avi", truth=out_p / "truth")
    pres = PipelineResult(out_p, files, res.report, res.trajectory, res.smoothed, res.signature, res.variants)
    return DemoResult(pres, true_rig, cal.rig, truth_xyz, truth_t, hidden, time.perf_counter() - t_start)
