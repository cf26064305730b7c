"""Camera and stereo-rig models, checkerboard detection, mono and stereo calibration,
rectification, triangulation and rig file I/O (OpenCV FileStorage YAML / JSON).

Modules: :mod:`~calibration.rig` (``Camera``, ``StereoRig``), :mod:`~calibration.projection`
(``project``, ``project_stereo``, undistortion), :mod:`~calibration.triangulate` (``triangulate``),
:mod:`~calibration.board` (``Board``, ``detect_board``), :mod:`~calibration.calibrate` (mono and
stereo calibration with outlier rejection and per-view report), :mod:`~calibration.rectify`,
:mod:`~calibration.rig_io` (``load_rig``, ``save_rig``, ROS camera_info), :mod:`~calibration.image_io`
(folder / glob / video sources) and :mod:`~calibration.synthetic` (the TM-765-like synthetic rig and
its checkerboard renders).

May import numpy, scipy and OpenCV; never Rerun, never the other trajsig packages.
"""

from trajsig.calibration.board import Board, BoardError, Detection, detect_board
from trajsig.calibration.calibrate import (
    CalibrationError,
    CalibrationOptions,
    CalibrationResult,
    calibrate_images,
    format_report,
)
from trajsig.calibration.projection import project, project_stereo, undistort_normalized, undistort_pixels
from trajsig.calibration.rectify import Rectification, rectify
from trajsig.calibration.rig import Camera, RigError, StereoRig
from trajsig.calibration.rig_io import load_rig, save_rig
from trajsig.calibration.triangulate import TriangulationResult, epipolar_errors, triangulate

__all__ = ["Board", "BoardError", "CalibrationError", "CalibrationOptions", "CalibrationResult", "Camera",
           "Detection", "Rectification", "RigError", "StereoRig", "TriangulationResult", "calibrate_images",
           "detect_board", "epipolar_errors", "format_report", "load_rig", "project", "project_stereo",
           "rectify", "save_rig", "triangulate", "undistort_normalized", "undistort_pixels"]
