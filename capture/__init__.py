"""Frame sources (two videos, two image folders, synthetic renders), the CamShift hand tracker
and stereo tracking into 3-D trajectories.

May import calibration, signature (for the trajectory type) and OpenCV; never Rerun.
"""
