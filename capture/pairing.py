"""Stereo correspondence of per-view hand measurements: epipolar distances, the choice of a
detection pair, and the joint update of two view trackers when one or both re-acquire.

All distances are in undistorted pixels; a tolerance ``tol_px`` comes from
:func:`capture.gating.epipolar_gate_px` (rig accuracy + blob size) or the user.
"""

from __future__ import annotations

import copy
from collections.abc import Callable

import numpy as np
from trajsig.calibration.projection import undistort_pixels
from trajsig.calibration.rig import StereoRig
from trajsig.calibration.triangulate import epipolar_errors
from trajsig.capture.detect import Candidate, DetectConfig, skin_mask
from trajsig.capture.gating import COLOUR_CENTRE_FRACTION, blob_radius_px, epipolar_gate_px
from trajsig.capture.sources import StereoFrame
from trajsig.capture.tracker import Observation, ViewTracker
from trajsig.capture.view_search import candidates_agree


def epipolar_error_px(rig: StereoRig, uv_left: np.ndarray, uv_right: np.ndarray) -> float:
    """Epipolar distance of one pair of distorted pixel points.

    Parameters
    ----------
    rig : StereoRig
        The calibrated rig.
    uv_left, uv_right : ndarray, shape (2,)
        Distorted pixel coordinates in each view (px).

    Returns
    -------
    float
        Mean of the two point-to-epipolar-line distances (undistorted px).
    """
    ul = undistort_pixels(rig.left, np.asarray(uv_left, dtype=np.float64).reshape(1, 2))
    ur = undistort_pixels(rig.right, np.asarray(uv_right, dtype=np.float64).reshape(1, 2))
    return float(epipolar_errors(rig, ul, ur)[0])


def epipolar_error_matrix(rig: StereoRig, uv_left: np.ndarray, uv_right: np.ndarray) -> np.ndarray:
    """(n, m) :func:`epipolar_error_px` of every pair of ``uv_left`` (n, 2) and ``uv_right``
    (m, 2) distorted pixel points (each point undistorted once)."""
    ul = undistort_pixels(rig.left, np.asarray(uv_left, dtype=np.float64).reshape(-1, 2))
    ur = undistort_pixels(rig.right, np.asarray(uv_right, dtype=np.float64).reshape(-1, 2))
    n, m = len(ul), len(ur)
    if n == 0 or m == 0:
        return np.zeros((n, m))
    return epipolar_errors(rig, np.repeat(ul, m, axis=0), np.tile(ur, (n, 1))).reshape(n, m)


def choose_pair(rig: StereoRig, left: list[Candidate], right: list[Candidate], tol_px: float | None
                ) -> tuple[Candidate, Candidate] | None:
    """The left/right detection pair with the best score among epipolar-consistent pairs.

    Parameters
    ----------
    rig : StereoRig
    left, right : list of Candidate
        Scored detections of each view.
    tol_px : float or None
        Epipolar tolerance (undistorted px); None = from the rig and the blob sizes
        (:func:`capture.gating.epipolar_gate_px`). Blob centroids at detection are rough (motion
        blur, partial masks), so pairs up to 4 x the tolerance are accepted.

    Returns
    -------
    (Candidate, Candidate) or None
    """
    best, best_s = None, -np.inf
    for a in left:
        for b in right:
            e = epipolar_error_px(rig, a.centre, b.centre)
            tol = tol_px if tol_px is not None else epipolar_gate_px(
                rig, (blob_radius_px(np.nan, a.area), blob_radius_px(np.nan, b.area)), COLOUR_CENTRE_FRACTION)
            if e <= 4 * tol:
                s = a.score * b.score / (1.0 + e)
                if s > best_s:
                    best, best_s = (a, b), s
    return best


def _near_line(rig: StereoRig, other: np.ndarray, other_is_left: bool, gate: float
               ) -> Callable[[np.ndarray], bool]:
    if other_is_left:
        return lambda c: epipolar_error_px(rig, other, c) <= gate
    return lambda c: epipolar_error_px(rig, c, other) <= gate


def _reject(c: np.ndarray) -> bool:
    return False


def update_pair(rig: StereoRig, tl: ViewTracker, tr: ViewTracker, fr: StereoFrame, tol: float
                ) -> tuple[Observation, Observation]:
    """Update both trackers; a view that is re-acquiring is constrained by the other view.

    A lost view only accepts a blob within ``tol`` of the epipolar line of the other view's centre
    (the same gate as :meth:`StereoTrackingSession.status_of`: a looser one only re-acquires pairs
    that are then rejected, with the lost view's tracker moved onto them); when the other view is
    lost too in this frame, nothing is accepted. When both are lost, the pair of candidate blobs
    within ``tol`` of the epipolar constraint and nearest to both predictions is taken, and only
    as a pair: if one view's tracker then rejects its blob (confidence, area), the other's
    tentative update is undone, so a static skin-coloured distractor that happens to lie near the
    epipolar line cannot pull one tracker away from where the hand was.

    Returns
    -------
    (Observation, Observation)
        Left and right observations of frame ``fr``.
    """
    if fr.left is None or fr.right is None:
        return tl.update(fr.left), tr.update(fr.right)
    lost_l, lost_r = tl.n_lost > 0, tr.n_lost > 0
    if not lost_l and not lost_r:
        return tl.update(fr.left), tr.update(fr.right)
    if lost_l and not lost_r:
        orr = tr.update(fr.right)
        ol = tl.update(fr.left, accept=_reject if orr.lost else _near_line(rig, orr.centre, False, tol))
        return ol, orr
    if lost_r and not lost_l:
        ol = tl.update(fr.left)
        orr = tr.update(fr.right, accept=_reject if ol.lost else _near_line(rig, ol.centre, True, tol))
        return ol, orr
    pl, pr = tl.propose(fr.left), tr.propose(fr.right)
    best, best_d = None, np.inf
    for cl, dl in pl[:6]:
        for cr, dr in pr[:6]:
            if dl + dr < best_d and epipolar_error_px(rig, cl, cr) <= tol:
                best, best_d = (cl, cr), dl + dr
    if best is None:
        return tl.update(fr.left, accept=_reject), tr.update(fr.right, accept=_reject)
    cl, cr = best
    undo = copy.deepcopy(tl), copy.deepcopy(tr)
    ol = tl.update(fr.left, accept=lambda c: bool(np.hypot(*(c - cl)) < 0.5))
    orr = tr.update(fr.right, accept=lambda c: bool(np.hypot(*(c - cr)) < 0.5))
    if ol.lost != orr.lost:
        # Only one view took its blob: undo it, both stay lost (the frame counts as lost in both).
        for trk, snap in zip((tl, tr), undo, strict=True):
            trk.__dict__.update(snap.__dict__)
        return tl.update(fr.left, accept=_reject), tr.update(fr.right, accept=_reject)
    return ol, orr


def detections_agree(prev: tuple[Candidate, Candidate] | None, cur: tuple[Candidate, Candidate] | None
                     ) -> bool:
    """Two successive stereo detections agree in both views (:func:`candidates_agree`).

    A hand still merged with its "ghost" in the median background (where it rested at the start)
    grows from one detection to the next and is not compact; the tracker waits until three
    detections agree.
    """
    if prev is None or cur is None:
        return False
    return all(candidates_agree(a, b) for a, b in zip(prev, cur, strict=True))


def hand_pixels(img: np.ndarray, cand: Candidate, dcfg: DetectConfig) -> np.ndarray:
    """The candidate's mask restricted to skin-coloured pixels (colour frames), for the histogram.

    Returns
    -------
    ndarray, shape (h, w) of ``cand.roi``
        uint8 mask; the whole candidate mask when fewer than 20 skin pixels remain or for grey frames.
    """
    if img.ndim != 3:
        return cand.mask
    x, y, w, h = cand.roi
    m = cand.mask & skin_mask(img[y:y + h, x:x + w], dcfg)
    return m if np.count_nonzero(m) >= 20 else cand.mask
