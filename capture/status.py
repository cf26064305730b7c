"""Per-frame stereo tracking status: one :class:`enum.IntEnum` with its labels.

The integer values are the ``status`` column of ``traj.csv`` (a file contract: never renumber).
"""

from __future__ import annotations

from enum import IntEnum


class TrackStatus(IntEnum):
    """Outcome of one stereo pair.

    ``TRACKED`` (0): both views measured and the pair agrees with the rig's epipolar geometry;
    ``LOST_LEFT`` (1) / ``LOST_RIGHT`` (2): no hand measurement in that view; ``LOST_BOTH`` (3);
    ``EPIPOLAR`` (4): both views measured but the two centres break the epipolar constraint
    (one view follows something else); ``UNREADABLE`` (5): a frame of the pair could not be decoded.
    Only ``TRACKED`` rows carry a 3-D point.
    """

    TRACKED = 0
    LOST_LEFT = 1
    LOST_RIGHT = 2
    LOST_BOTH = 3
    EPIPOLAR = 4
    UNREADABLE = 5

    @property
    def label(self) -> str:
        """Long human-readable label (reports, docs)."""
        return _LABELS[self][0]

    @property
    def short(self) -> str:
        """Short label (debug-video overlay)."""
        return _LABELS[self][1]

    @classmethod
    def of_views(cls, lost_left: bool, lost_right: bool) -> TrackStatus:
        """Status of a readable pair from which views lost the hand (``TRACKED`` if neither)."""
        if lost_left and lost_right:
            return cls.LOST_BOTH
        if lost_left:
            return cls.LOST_LEFT
        if lost_right:
            return cls.LOST_RIGHT
        return cls.TRACKED


_LABELS = {
    TrackStatus.TRACKED: ("tracked", "tracked"),
    TrackStatus.LOST_LEFT: ("lost in left view", "lost L"),
    TrackStatus.LOST_RIGHT: ("lost in right view", "lost R"),
    TrackStatus.LOST_BOTH: ("lost in both views", "lost"),
    TrackStatus.EPIPOLAR: ("epipolar constraint broken", "epipolar"),
    TrackStatus.UNREADABLE: ("frame unreadable", "unreadable"),
}
