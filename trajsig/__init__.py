"""trajsig: stereo hand-trajectory capture, generalized signatures and invariant reproduction.

This package holds the command line, the end-to-end pipeline and the Rerun logging; the math
lives in the ``signature`` and ``reproduce`` packages, the vision in ``calibration`` and
``capture``.
"""

__version__ = "0.1.0"
