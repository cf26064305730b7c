"""Entity names, channels, colours and the per-view 2-D track of a trajsig recording."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

APP_ID = "trajsig"
VIEWS = ("left", "right")
SIGNATURE_CHANNELS = ("kappa", "kappa_s", "tau", "tau_s", "speed")
CHANNEL_LABELS = {"kappa": "κ (1/L)", "kappa_s": "κ_s (1/L²)", "tau": "τ (1/L)",
                  "tau_s": "τ_s (1/L²)", "speed": "speed (L/s)"}
ERROR_COLUMNS = ("reproj_err_px", "epipolar_err_px")

# Colours (RGB): tracked, smoothed, then a palette for reproduction variants (Tableau 10).
TRACKED_COLOR = (230, 230, 230)
SMOOTHED_COLOR = (255, 160, 40)
FRAME_COLORS = {"T": (230, 60, 60), "N": (60, 200, 60), "B": (70, 110, 255)}
PALETTE = ((31, 119, 180), (44, 160, 44), (214, 39, 40), (148, 103, 189), (23, 190, 207),
           (227, 119, 194), (188, 189, 34), (140, 86, 75), (127, 127, 127))
PALETTE_NAMES = ("blue", "green", "red", "purple", "cyan", "pink", "olive", "brown", "grey")


def camera_entity(view: str) -> str:
    """Entity of camera ``view`` ('left' or 'right')."""
    return f"world/cam_{view}"


def variant_color(index: int) -> tuple[int, int, int]:
    """Colour of the ``index``-th reproduction variant."""
    return PALETTE[index % len(PALETTE)]


@dataclass(frozen=True, eq=False)
class ViewTrack:
    """Per-frame 2-D track of one view, as logged over the images.

    Attributes:
        frame: (N,) source frame indices.
        centre: (N, 2) tracked centre in raw image pixels; NaN rows where lost.
        window: (N, 4) tracked window ``x, y, w, h`` in pixels; NaN rows where lost.
    """

    frame: np.ndarray
    centre: np.ndarray
    window: np.ndarray

    def __post_init__(self) -> None:
        f = np.asarray(self.frame, dtype=np.int64).reshape(-1)
        c = np.asarray(self.centre, dtype=np.float64).reshape(-1, 2)
        w = np.asarray(self.window, dtype=np.float64).reshape(-1, 4)
        if not (f.shape[0] == c.shape[0] == w.shape[0]):
            raise ValueError(f"view track has {f.shape[0]} frames, {c.shape[0]} centres, "
                             f"{w.shape[0]} windows")
        for name, a in (("frame", f), ("centre", c), ("window", w)):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def row(self, frame: int) -> int | None:
        """Index of ``frame`` in this track, or None."""
        k = int(np.searchsorted(self.frame, frame))
        return k if k < self.frame.shape[0] and self.frame[k] == frame else None

    def at(self, frame: int) -> tuple[np.ndarray, np.ndarray | None]:
        """(centre (2,), window (4,) or None) at ``frame``; NaN centre when absent or lost."""
        k = self.row(frame)
        if k is None:
            return np.full(2, np.nan), None
        return self.centre[k], self.window[k]
