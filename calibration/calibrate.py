"""Mono and stereo calibration from checkerboard views, with outlier-view rejection and a
per-view report.

Procedure (measured on the OpenCV 9x6 stereo set, see ``bench/results/calibration.md``):

1. detect the board in every image (:func:`calibration.board.detect_board`: classic detector,
   ``cornerSubPix`` with a window scaled to the corner spacing, SB detector as fallback; blurred
   boards rejected by edge width);
2. keep the pairs whose board is usable in both views and put the right corners in the left
   ordering (:func:`calibration.board.align_ordering`);
3. calibrate each camera alone (``calibrateCameraExtended``), then both together
   (``stereoCalibrateExtended`` starting from the mono intrinsics, ``CALIB_USE_INTRINSIC_GUESS``
   by default or ``CALIB_FIX_INTRINSIC``);
4. a view whose RMS (mono in either camera, or stereo) exceeds ``max(outlier_min_px,
   outlier_factor x median)`` is an outlier: the worst one is removed and everything is solved
   again, until no outlier is left (never below ``min_views``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import cv2
import numpy as np
from trajsig.calibration.board import Board, Detection, align_ordering, detect_board
from trajsig.calibration.projection import undistort_pixels
from trajsig.calibration.rectify import rectification_products
from trajsig.calibration.rig import Camera, StereoRig
from trajsig.calibration.triangulate import epipolar_errors

#: Distortion models: name -> (OpenCV flags, number of coefficients kept).
MODELS: dict[str, tuple[int, int]] = {
    "k1k2": (cv2.CALIB_ZERO_TANGENT_DIST | cv2.CALIB_FIX_K3, 5),
    "k1k2p": (cv2.CALIB_FIX_K3, 5),
    "k1k2k3p": (0, 5),
    "rational": (cv2.CALIB_RATIONAL_MODEL, 8),
}
_CRITERIA_MONO = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-12)
_CRITERIA_STEREO = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-12)


class CalibrationError(ValueError):
    """Calibration cannot be done with the given images or options (one-line message)."""


@dataclass(frozen=True)
class CalibrationOptions:
    """Calibration settings.

    Attributes:
        model: distortion model, one of :data:`MODELS` (default k1, k2, p1, p2, k3).
        stereo_intrinsics: "refine" (joint refinement from the mono results) or "fix".
        outlier_factor, outlier_min_px: a view is an outlier when its RMS exceeds
            ``max(outlier_min_px, outlier_factor * median view RMS)``.
        max_sharpness_px: boards with a wider mean edge (px) are rejected as blurred.
        min_views: fewest usable pairs accepted (outlier removal stops there).
        use_sb: fall back to ``findChessboardCornersSB`` when the classic detector fails.
        fast_check: ``CALIB_CB_FAST_CHECK`` (quick rejection of frames without a board; video).
    """

    model: str = "k1k2k3p"
    stereo_intrinsics: str = "refine"
    outlier_factor: float = 3.0
    outlier_min_px: float = 0.5
    max_sharpness_px: float = 6.0
    min_views: int = 4
    use_sb: bool = True
    fast_check: bool = False

    def __post_init__(self) -> None:
        if self.model not in MODELS:
            raise CalibrationError(f"unknown distortion model {self.model!r}; use one of {', '.join(MODELS)}")
        if self.stereo_intrinsics not in ("refine", "fix"):
            raise CalibrationError(
                f"stereo_intrinsics must be 'refine' or 'fix', got {self.stereo_intrinsics!r}")
        if not self.outlier_factor > 1:
            raise CalibrationError(f"outlier_factor must be > 1, got {self.outlier_factor}")
        if self.min_views < 3:
            raise CalibrationError(f"min_views must be >= 3, got {self.min_views}")


@dataclass(frozen=True, eq=False)
class MonoCalibration:
    """One camera calibrated alone.

    Attributes:
        camera: the camera. rms: RMS reprojection error over all used corners (px).
        per_view_rms: (n_used,) RMS per used view (px). std_intrinsics: standard deviations of
        (fx, fy, cx, cy) from ``calibrateCameraExtended`` (px).
    """

    camera: Camera
    rms: float
    per_view_rms: np.ndarray
    std_intrinsics: np.ndarray


@dataclass(frozen=True)
class ViewReport:
    """What happened to one stereo pair.

    Attributes:
        index: pair number (0-based); left, right: image names.
        used: whether it took part in the final solve; reason: why not ("" when used).
        rms_left, rms_right: mono RMS (px) in the last mono solve it took part in (NaN if none).
        rms_stereo: RMS over both views in the last stereo solve it took part in (px, NaN if none).
        sharpness_left, sharpness_right: mean edge width (px) of the detected board (NaN if none).
    """

    index: int
    left: str
    right: str
    used: bool
    reason: str = ""
    rms_left: float = float("nan")
    rms_right: float = float("nan")
    rms_stereo: float = float("nan")
    sharpness_left: float = float("nan")
    sharpness_right: float = float("nan")


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """The calibrated rig and how it was obtained.

    Attributes:
        rig: the :class:`StereoRig` (with rectification products; ``rms`` = stereo RMS, px).
        views: one :class:`ViewReport` per input pair, in input order.
        mono_left, mono_right: the final mono calibrations.
        rms_stereo: final stereo RMS (px). epipolar_mean_px: mean epipolar distance of the used
            corners (px). board: the board. iterations: solves done (outlier rounds + 1).
        board_poses: {pair index: (rvec (3,), tvec (3,))} board pose in the left camera frame.
    """

    rig: StereoRig
    views: tuple[ViewReport, ...]
    mono_left: MonoCalibration
    mono_right: MonoCalibration
    rms_stereo: float
    epipolar_mean_px: float
    board: Board
    iterations: int
    board_poses: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)

    @property
    def n_used(self) -> int:
        return sum(v.used for v in self.views)

    @property
    def used_indices(self) -> list[int]:
        return [v.index for v in self.views if v.used]


def _model_dist(dist: np.ndarray, model: str) -> np.ndarray:
    n = MODELS[model][1]
    d = np.zeros(n)
    flat = np.asarray(dist, dtype=np.float64).ravel()
    d[:min(n, flat.size)] = flat[:n]
    return d


def calibrate_mono(object_points: Sequence[np.ndarray], image_points: Sequence[np.ndarray],
                   image_size: tuple[int, int], model: str = "k1k2k3p") -> MonoCalibration:
    """Calibrate one camera from board views.

    Args:
        object_points: per view (n, 3) board points (length units).
        image_points: per view (n, 2) distorted pixel coordinates.
        image_size: (width, height).
        model: distortion model name (:data:`MODELS`).
    """
    flags, _ = MODELS[model]
    obj = [np.asarray(o, np.float32).reshape(-1, 1, 3) for o in object_points]
    img = [np.asarray(p, np.float32).reshape(-1, 1, 2) for p in image_points]
    rms, K, D, _rv, _tv, std_in, _std_ex, per_view = cv2.calibrateCameraExtended(
        obj, img, tuple(image_size), None, None, flags=flags, criteria=_CRITERIA_MONO)
    cam = Camera(K=K, dist=_model_dist(D, model), image_size=tuple(image_size))
    return MonoCalibration(camera=cam, rms=float(rms), per_view_rms=np.asarray(per_view, float).ravel(),
                           std_intrinsics=np.asarray(std_in, float).ravel()[:4])


@dataclass(frozen=True, eq=False)
class _StereoSolve:
    rms: float
    left: Camera
    right: Camera
    R: np.ndarray
    T: np.ndarray
    per_view: np.ndarray  # (n, 2) per-camera RMS
    rvecs: list[np.ndarray]
    tvecs: list[np.ndarray]


def _stereo(obj: list[np.ndarray], pl: list[np.ndarray], pr: list[np.ndarray], ml: Camera, mr: Camera,
            image_size: tuple[int, int], model: str, intrinsics: str) -> _StereoSolve:
    flags = MODELS[model][0] | (cv2.CALIB_FIX_INTRINSIC if intrinsics == "fix"
                                else cv2.CALIB_USE_INTRINSIC_GUESS)
    o = [np.asarray(x, np.float32).reshape(-1, 1, 3) for x in obj]
    a = [np.asarray(x, np.float32).reshape(-1, 1, 2) for x in pl]
    b = [np.asarray(x, np.float32).reshape(-1, 1, 2) for x in pr]
    rms, K1, D1, K2, D2, R, T, _E, _F, rvecs, tvecs, per_view = cv2.stereoCalibrateExtended(
        o, a, b, ml.K.copy(), ml.dist.copy(), mr.K.copy(), mr.dist.copy(), tuple(image_size),
        np.eye(3), np.zeros((3, 1)), flags=flags, criteria=_CRITERIA_STEREO)
    return _StereoSolve(float(rms), Camera(K1, _model_dist(D1, model), ml.image_size),
                        Camera(K2, _model_dist(D2, model), mr.image_size), R, T.ravel(),
                        np.asarray(per_view, float).reshape(-1, 2),
                        [np.asarray(r).ravel() for r in rvecs], [np.asarray(t).ravel() for t in tvecs])


def _pair_reason(dl: Detection, dr: Detection) -> str:
    plain = "board not found"
    if not dl.found and not dr.found:
        if dl.reason == dr.reason == plain:
            return "board not found in either view"
        return f"left view: {dl.reason or plain}; right view: {dr.reason or plain}"
    for side, d in (("left", dl), ("right", dr)):
        if not d.found:
            if d.reason in ("", plain):
                return f"board not found in {side} view"
            return f"{side} view: {d.reason}"
    if dl.reason:
        return f"left view {dl.reason}"
    if dr.reason:
        return f"right view {dr.reason}"
    return ""


def calibrate_detections(det_left: Sequence[Detection], det_right: Sequence[Detection], board: Board,
                         image_size: tuple[int, int], names_left: Sequence[str] | None = None,
                         names_right: Sequence[str] | None = None,
                         options: CalibrationOptions | None = None) -> CalibrationResult:
    """Calibrate a stereo rig from per-image detections (same order in both lists).

    Raises:
        CalibrationError: fewer than ``options.min_views`` usable pairs.
    """
    opt = options or CalibrationOptions()
    n = len(det_left)
    if len(det_right) != n:
        raise CalibrationError(f"{n} left detections but {len(det_right)} right detections")
    names_left = list(names_left) if names_left is not None else [f"left#{i}" for i in range(n)]
    names_right = list(names_right) if names_right is not None else [f"right#{i}" for i in range(n)]
    reasons = {i: _pair_reason(det_left[i], det_right[i]) for i in range(n)}
    active = [i for i in range(n) if not reasons[i]]
    if len(active) < opt.min_views:
        found = sum(d.found for d in det_left), sum(d.found for d in det_right)
        raise CalibrationError(
            f"only {len(active)} of {n} pairs have a usable {board.cols}x{board.rows} board in both views "
            f"(found in {found[0]} left, {found[1]} right images); need at least {opt.min_views}")
    obj = board.object_points()
    pts_l = {i: det_left[i].corners for i in active}
    pts_r = {i: align_ordering(det_left[i].corners, det_right[i].corners, board) for i in active}
    mono_rms: dict[int, tuple[float, float]] = {}
    stereo_rms: dict[int, float] = {}
    iterations = 0
    while True:
        iterations += 1
        objs = [obj] * len(active)
        ml = calibrate_mono(objs, [pts_l[i] for i in active], image_size, opt.model)
        mr = calibrate_mono(objs, [pts_r[i] for i in active], image_size, opt.model)
        for k, i in enumerate(active):
            mono_rms[i] = (float(ml.per_view_rms[k]), float(mr.per_view_rms[k]))
        e_mono = np.maximum(ml.per_view_rms, mr.per_view_rms)
        thr = max(opt.outlier_min_px, opt.outlier_factor * float(np.median(e_mono)))
        worst = int(np.argmax(e_mono))
        if e_mono[worst] > thr and len(active) > opt.min_views:
            i = active.pop(worst)
            side = "left" if ml.per_view_rms[worst] >= mr.per_view_rms[worst] else "right"
            reasons[i] = f"outlier ({side} mono RMS {e_mono[worst]:.2f} px > {thr:.2f})"
            continue
        args = (objs, [pts_l[i] for i in active], [pts_r[i] for i in active], ml.camera, mr.camera,
                image_size, opt.model)
        st = _stereo(*args, opt.stereo_intrinsics)
        plausible = np.isfinite(st.rms) and st.rms <= 2 * max(ml.rms, mr.rms) + 0.1
        if opt.stereo_intrinsics == "refine" and not plausible:
            # the joint refinement wandered off (rare, with weak views): keep the mono intrinsics
            fixed = _stereo(*args, "fix")
            if not np.isfinite(st.rms) or fixed.rms < st.rms:
                st = fixed
        e_st = np.sqrt(0.5 * np.sum(st.per_view ** 2, axis=1))
        for k, i in enumerate(active):
            stereo_rms[i] = float(e_st[k])
        thr = max(opt.outlier_min_px, opt.outlier_factor * float(np.median(e_st)))
        worst = int(np.argmax(e_st))
        if e_st[worst] > thr and len(active) > opt.min_views:
            i = active.pop(worst)
            reasons[i] = f"outlier (stereo RMS {e_st[worst]:.2f} px > {thr:.2f})"
            continue
        break
    rig0 = StereoRig(st.left, st.right, st.R, st.T, square_size=board.square, rms=st.rms)
    rig = StereoRig(st.left, st.right, st.R, st.T, square_size=board.square, rms=st.rms,
                    rectification=rectification_products(rig0))

    ul = np.vstack([undistort_pixels(rig.left, pts_l[i]) for i in active])
    ur = np.vstack([undistort_pixels(rig.right, pts_r[i]) for i in active])
    epi = float(np.mean(epipolar_errors(rig, ul, ur)))
    views = []
    for i in range(n):
        dl, dr = det_left[i], det_right[i]
        rl, rr = mono_rms.get(i, (np.nan, np.nan))
        views.append(ViewReport(index=i, left=str(names_left[i]), right=str(names_right[i]),
                                used=i in active, reason=reasons[i], rms_left=rl, rms_right=rr,
                                rms_stereo=stereo_rms.get(i, np.nan), sharpness_left=dl.sharpness_px,
                                sharpness_right=dr.sharpness_px))
    poses = {i: (st.rvecs[k], st.tvecs[k]) for k, i in enumerate(active)}
    # the final mono reports: per-view errors of the used views only
    return CalibrationResult(rig=rig, views=tuple(views), mono_left=ml, mono_right=mr, rms_stereo=st.rms,
                             epipolar_mean_px=epi, board=board, iterations=iterations, board_poses=poses)


ImageItem = tuple[str, np.ndarray]


def detect_pairs(left: Iterable[ImageItem], right: Iterable[ImageItem], board: Board,
                 options: CalibrationOptions | None = None, every: int = 1,
                 progress: Callable[[int], None] | None = None
                 ) -> tuple[list[str], list[str], list[Detection], list[Detection], tuple[int, int]]:
    """Detect the board in paired grey images.

    Args:
        left, right: iterables of (name, (H, W) uint8 image), consumed in lockstep.
        every: keep only every ``every``-th pair in which the board is found in both views
            (thinning video frames; other pairs are dropped silently); 1 keeps all pairs.
        progress: called with 1 after each pair.

    Returns:
        names_left, names_right, detections left, right, image size (width, height).

    Raises:
        CalibrationError: differing numbers of images, differing image sizes, a board never found.
    """
    opt = options or CalibrationOptions()
    nl, nr, dl, dr = [], [], [], []
    size: tuple[int, int] | None = None
    first = ""
    it_l, it_r = iter(left), iter(right)
    count, found_both = 0, 0
    sentinel = object()
    while True:
        a = next(it_l, sentinel)
        b = next(it_r, sentinel)
        if a is sentinel and b is sentinel:
            break
        if a is sentinel or b is sentinel:
            longer = "right" if a is sentinel else "left"
            raise CalibrationError(
                f"the {longer} source has more images than the other (after {count} pairs; "
                f"last pair {nl[-1] if nl else '-'} / {nr[-1] if nr else '-'})")
        (na, ia), (nb, ib) = a, b
        for name, img in ((na, ia), (nb, ib)):
            s = (int(img.shape[1]), int(img.shape[0]))
            if size is None:
                size, first = s, name
            elif s != size:
                raise CalibrationError(f"image size {s[0]}x{s[1]} of {name} differs from {size[0]}x{size[1]} "
                                       f"of {first}")
        da = detect_board(ia, board, max_sharpness_px=opt.max_sharpness_px, use_sb=opt.use_sb,
                          fast_check=opt.fast_check)
        db = detect_board(ib, board, max_sharpness_px=opt.max_sharpness_px, use_sb=opt.use_sb,
                          fast_check=opt.fast_check)
        count += 1
        keep = True
        if every > 1:
            if da.found and db.found:
                keep = found_both % every == 0
                found_both += 1
            else:
                keep = False
        if keep:
            nl.append(na)
            nr.append(nb)
            dl.append(da)
            dr.append(db)
        if progress is not None:
            progress(1)
    if count == 0 or size is None:
        raise CalibrationError("no images to calibrate from")
    if not any(d.found for d in dl) and not any(d.found for d in dr):
        if any("larger" in d.reason for d in dl + dr):
            raise CalibrationError(
                f"board {board.cols}x{board.rows} not found in any of the {count} image pairs, but a larger "
                f"checkerboard is visible (first: {nl[0] if nl else first}); "
                "count its inner corners for --board")
        raise CalibrationError(f"board {board.cols}x{board.rows} (inner corners) not found in any of the "
                               f"{count} image pairs (first: {nl[0] if nl else first}); wrong --board size?")
    return nl, nr, dl, dr, size


def calibrate_images(left: Iterable[ImageItem], right: Iterable[ImageItem], board: Board,
                     options: CalibrationOptions | None = None, every: int = 1,
                     progress: Callable[[int], None] | None = None) -> CalibrationResult:
    """Detect the board in paired grey images and calibrate the stereo rig (see module doc)."""
    nl, nr, dl, dr, size = detect_pairs(left, right, board, options, every, progress)
    return calibrate_detections(dl, dr, board, size, nl, nr, options)


def _short(name: str) -> str:
    """A file name without its folder (video frame names are kept whole)."""
    return name.replace("\\", "/").rsplit("/", 1)[-1]


def format_report(result: CalibrationResult) -> str:
    """A human-readable summary: rig parameters and the per-view error table."""
    rig = result.rig
    lines = []
    for name, cam, mono in (("left", rig.left, result.mono_left), ("right", rig.right, result.mono_right)):
        d = ", ".join(f"{v:.4g}" for v in cam.dist)
        lines.append(f"{name:5s}: fx={cam.fx:.2f} fy={cam.fy:.2f} cx={cam.K[0, 2]:.2f} cy={cam.K[1, 2]:.2f} "
                     f"dist=[{d}]  mono RMS {mono.rms:.3f} px")
    rv, _ = cv2.Rodrigues(rig.R)
    lines.append(f"stereo: |T|={rig.baseline:.5g} ({', '.join(f'{v:.4g}' for v in rig.T)}) "
                 f"rotation {np.degrees(np.linalg.norm(rv)):.3f} deg; RMS {result.rms_stereo:.3f} px; "
                 f"mean epipolar error {result.epipolar_mean_px:.3f} px")
    lines.append(f"views: {result.n_used} of {len(result.views)} pairs used ({result.iterations} solve(s))")
    names = {v.index: f"{_short(v.left)} | {_short(v.right)}" for v in result.views}
    w = max([len("pair")] + [len(t) for t in names.values()])
    lines.append(f"{'':>3}  {'':<{w}}  {'RMS px':^20}")
    lines.append(f"{'#':>3}  {'pair':<{w}}  {'left':>6} {'right':>6} {'stereo':>6}  status")

    def f(x: float) -> str:
        return f"{x:6.3f}" if np.isfinite(x) else f"{'-':>6}"

    for v in result.views:
        status = "used" if v.used else f"rejected: {v.reason}"
        lines.append(f"{v.index + 1:>3}  {names[v.index]:<{w}}  {f(v.rms_left)} {f(v.rms_right)} "
                     f"{f(v.rms_stereo)}  {status}")
    return "\n".join(lines)
