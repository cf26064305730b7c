"""Camera and stereo-rig models, checkerboard detection, mono and stereo calibration,
rectification, triangulation and rig file I/O (OpenCV FileStorage YAML / JSON).

May import numpy, scipy and OpenCV; never Rerun, never the other trajsig packages.
"""
