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
