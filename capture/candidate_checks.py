"""The checks a palm candidate of :class:`capture.fg_tracker.ForegroundViewTracker` must pass (a
mixin: it uses the tracker's reference radius, palm-size memory, colour model, prediction and
whole-frame background model).

- **still**: while searching (lost, or no prediction), a candidate whose hand box has not changed
  within the last ``motion_frames`` frames (a still object put down, a background change that stays);
- **size**: a palm radius outside ``radius_band`` x the running reference (after a long loss:
  ``size_memory_band`` x the median of every paired radius); a blob's *second* palm (the peak
  within reach of its far end, :func:`capture.palm.palms_of_mask`) outside ``second_palm_size`` x
  (either way) the reference or that median: it is chosen over the blob's widest part, so it must
  have the palm's own size (a blob widened by a piece of the scene gives a second palm as wide as
  the widened blob, ~1.3-1.45 x the palm in the 80 deg cluttered room);
- **colour**: a colour score below ``skin_min`` x the hand's own;
- **jump**: farther from the prediction than ``gate_radii`` x the reference x (1 + lost frames),
  while the track is near (up to 2 lost frames).

:meth:`CandidateChecks.rejection_note` says which tests dropped this frame's candidates.
"""

from __future__ import annotations

import numpy as np
from trajsig.capture.hand_region import PalmCandidate


class CandidateChecks:
    """The candidate tests of :class:`capture.fg_tracker.ForegroundViewTracker` (see the module
    docstring)."""

    def _ranked(self, cands: list[PalmCandidate], pred: np.ndarray | None, ref: float) -> list[PalmCandidate]:
        """Plausible candidates (palm size, colour, jump from the prediction), nearest first."""
        c = self.config
        out = []
        searching = pred is None or not np.isfinite(ref) or self.n_lost > 2
        for cd in cands:
            if searching and self.motion(cd) < c.min_motion:
                self._rejected["still"] += 1
            elif not self._plausible_size(cd.radius, ref) or \
                    (cd.second and not self._palm_sized(cd.radius, ref)):
                self._rejected["size"] += 1
            elif self.colour.known and self.colour_score(cd) < c.skin_min * self.colour.reference:
                self._rejected["colour"] += 1
            elif pred is not None and np.isfinite(ref) and self.n_lost <= 2 and \
                    np.hypot(*(cd.centre - pred)) > c.gate_radii * ref * (1 + self.n_lost):
                self._rejected["jump"] += 1
            else:
                out.append(cd)
                continue
            self._rejected_palms.append((float(cd.centre[0]), float(cd.centre[1]), float(cd.radius)))
        if pred is not None:
            out.sort(key=lambda cd: float(np.hypot(*(cd.centre - pred))))
        return out

    def _plausible_size(self, radius: float, ref: float) -> bool:
        """A palm radius (px) within ``radius_band`` x the running reference ``ref`` (px), or,
        with no reference (lost for long), within ``size_memory_band`` x the median of every palm
        radius paired so far (any radius before the first)."""
        c = self.config
        if np.isfinite(ref):
            return c.radius_band[0] * ref <= radius <= c.radius_band[1] * ref
        if not self._sizes:
            return True
        return c.size_memory_band[0] <= radius / float(np.median(self._sizes)) <= c.size_memory_band[1]

    def _palm_sized(self, radius: float, ref: float) -> bool:
        """A second palm's radius (px) within ``second_palm_size`` x (either way) the reference
        ``ref`` (px), or without one the median of every palm radius paired so far (any radius
        before the first)."""
        size = ref if np.isfinite(ref) else float(np.median(self._sizes)) if self._sizes else np.nan
        k = self.config.second_palm_size
        return not np.isfinite(size) or 1 / k <= radius / size <= k

    def motion(self, cd: PalmCandidate) -> float:
        """Fraction of the candidate's hand box (half resolution) that changed within the last
        ``motion_frames`` frames."""
        x, y, w, h = (int(v * self.scale) for v in cd.box)
        return self.small.recently_changed((x, y, max(w, 1), max(h, 1)), self.config.motion_frames)

    def rejection_note(self) -> str:
        """Why this frame's blobs were not candidates, e.g. ``"no moving blob"`` or
        ``"rejected 2 size, 1 still"`` (size: palm radius out of the band about the running
        reference; colour: unlike the hand's colour model; jump: too far from the prediction;
        still: not moving while searching)."""
        if self._cur is None:
            return "unreadable frame"
        counts = +self._rejected  # tests that dropped nothing this frame are not reasons
        if not counts:
            return "no moving blob"
        ref = self.reference_radius
        note = "rejected " + ", ".join(f"{n} {why}" for why, n in counts.most_common())
        return note + (f" (ref r {ref:.1f} px)" if np.isfinite(ref) else "")
