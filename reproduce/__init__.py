"""Trajectory reproduction from a signature (Wu & Li 2010, Sections 3-4): Frenet-frame
integrators, speed recovery, invariant variants, GMR class reproduction and metrics.

Pure numerics on top of ``signature``: numpy and scipy. Never imports OpenCV or Rerun.
"""
