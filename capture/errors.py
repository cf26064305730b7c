"""Error type of the capture package."""

from __future__ import annotations


class CaptureError(ValueError):
    """Bad capture input: unreadable stream, mismatched streams, bad ROI, rig/stream mismatch."""
