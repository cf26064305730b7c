"""Signature estimation: the polyfit and joint estimators, noise and window choice, degeneracy flags."""
