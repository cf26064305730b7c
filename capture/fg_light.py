"""Light frames of the foreground tracker: the window alone while the track is confident.

A whole frame of :class:`capture.fg_tracker.ForegroundViewTracker` computes the half-resolution
whole-frame background model (gain, difference, morphology, ghosts, blends), searches the whole
frame's blobs for palms, learns a band of the full-resolution background and then searches a
full-resolution window about each palm near the prediction. While the track is **confident** most
of that finds what the window alone finds. A **light** frame does only this:

- the gain (the same sparse grid, sampled from the full-resolution frame);
- the half-resolution foreground of the window about the prediction alone (the hysteresis of the
  full-resolution window; the whole-frame model is neither updated nor searched);
- the full-resolution window about the prediction (4 palm radii + 16 px, as on whole frames) and
  its palm, the palm template near the prediction, the usual tests (size, colour, jump);
- the commit as on whole frames (the window's full-resolution background is learnt every frame);
  the forearm beyond the window stays kept out of the background where the last whole frame saw it.

**Confident** (:attr:`LightFrames.confident`): the last :attr:`LightConfig.light_after` commits
were *steady*: paired with the other view's hand (the stereo test passed), a palm of the
foreground or a template match confirmed by the other view's foreground, within
:attr:`LightConfig.steady_radii` palm radii of the prediction and with a radius within
:attr:`LightConfig.steady_size` of the reference. **Any doubt ends it at once**: a lost view, an
unconfirmed template match, no pair, a jump, a size change all reset the count, so the next frames
are whole frames until the track is steady again. Even on a light frame, when the window's palm is
not steady (none found, rejected by a test, off the prediction, another size: a jump, an occluder
entering the window), the **same frame** is redone as a whole frame, so the hand is searched for
everywhere at once, as before.

The whole-frame model is updated at least every :attr:`LightConfig.full_every` frames (its
background learning, its per-pixel frame-to-frame counts, which count the skipped frames too:
:meth:`capture.foreground.BackgroundModel.foreground`'s ``frames``). The foreground a light frame
hands to the debug video is the window's only.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass

import cv2
import numpy as np
from trajsig.capture.blob_geometry import small_box
from trajsig.capture.hand_region import PalmCandidate
from trajsig.capture.tracker_types import clip_rect


@dataclass(frozen=True)
class LightConfig:
    """When a frame may be a light one (see the module docstring).

    Attributes:
        light_after: steady commits in a row after which light frames are allowed; 0: never.
        full_every: at most this many frames from one whole-frame model update to the next.
        steady_radii: largest distance of a steady palm from the prediction (palm radii).
        steady_size: largest ratio of a steady palm's radius to the reference (either way).
        template: a light frame tries the palm template near the prediction too.
    """

    light_after: int = 3
    full_every: int = 4
    steady_radii: float = 0.5
    steady_size: float = 1.2
    template: bool = True


class LightFrames:
    """The light-frame part of :class:`capture.fg_tracker.ForegroundViewTracker` (a mixin: it
    uses the tracker's models, window search and tests)."""

    _confident: int = 0      # steady commits in a row
    _last_full: int = -1     # frame number of the last whole-frame model update
    _n_read: int = 0         # frames read so far (unreadable ones not counted)
    _read_at_full: int = -1  # _n_read at the last whole-frame model update
    light: bool = False      # this frame is a light one
    n_light: int = 0         # light frames so far

    @property
    def confident(self) -> bool:
        """Light frames are allowed: the last ``light_after`` commits were steady (see the module
        docstring) and the view is tracking."""
        c = self.config.light
        return c.light_after > 0 and self._confident >= c.light_after and self.n_lost == 0

    def light_allowed(self, pred: np.ndarray | None) -> bool:
        """This frame may be a light one: confident, a prediction, the whole-frame model updated
        fewer than ``full_every`` frames ago, and a whole-frame model whose pixels are blocks of
        an integer number of full-resolution pixels (the light gain samples one pixel of each
        block; another scale gets whole frames only)."""
        inv = 1.0 / self.scale
        return (self.confident and pred is not None and abs(inv - round(inv)) < 1e-9
                and self._frame_no - self._last_full < self.config.light.full_every)

    def whole_frame_step(self) -> int:
        """Frames read since the last whole-frame model update (1 at the first), which this
        frame's update covers; an unreadable frame was not seen and is not counted. Records
        this frame as the last whole one."""
        step = self._n_read - self._read_at_full if self._read_at_full >= 0 else 1
        self._last_full, self._read_at_full = self._frame_no, self._n_read
        return step

    def steady(self, cd: PalmCandidate, confirmed: bool) -> bool:
        """Whether the palm ``cd`` about to be committed is steady (called before the commit: the
        prediction and the reference radius are this frame's). A template match is only when
        ``confirmed`` (the other view's hand was seen in its foreground)."""
        pred, ref = self.predict(), self.reference_radius
        if (cd.from_template and not confirmed) or pred is None or not np.isfinite(ref) or self.n_lost > 0:
            return False
        return self._near_and_sized(cd, pred, ref)

    def _near_and_sized(self, cd: PalmCandidate, pred: np.ndarray, ref: float) -> bool:
        c = self.config.light
        return bool(np.hypot(*(cd.centre - pred)) <= c.steady_radii * ref
                    and 1 / c.steady_size <= cd.radius / ref <= c.steady_size)

    def count_commit(self, cd: PalmCandidate | None, paired: bool, confirmed: bool) -> None:
        """Count a commit (before it changes the track): steady ones in a row, any other resets."""
        steady = cd is not None and paired and self.steady(cd, confirmed)
        self._confident = self._confident + 1 if steady else 0

    def observe_light(self, img: np.ndarray, pred: np.ndarray, ref: float) -> list[PalmCandidate] | None:
        """A light frame's candidates (the window about the prediction only), or None when the
        window leaves any doubt: no palm of the foreground there passes the tests steady (the
        caller then redoes the frame as a whole one, its rejections forgotten). ``img``: the
        frame as the view sees it."""
        got = self._light_candidates(img, pred, ref)
        if got is None:
            self._hsv, self._rejected, self._rejected_palms = {}, Counter(), []
        else:
            self.light = True
            self.n_light += 1
        return got

    def _light_candidates(self, img: np.ndarray, pred: np.ndarray, ref: float) -> list[PalmCandidate] | None:
        """The candidates of :meth:`observe_light` (``img`` the frame as the view sees it, ``pred``
        (2,) the predicted palm centre in px, ``ref`` the reference palm radius in px), or None."""
        t = self
        c = t.config
        k = t.scale
        gain = t.small.gain(img, step=max(round(1 / k), 1))   # 1 / k an integer (light_allowed)
        half = c.window_radii * ref + 16
        rect = clip_rect(pred[0] - half, pred[1] - half, pred[0] + half, pred[1] + half, *t.size)
        if rect[2] < 8 or rect[3] < 8:
            return None
        t._cur = (img, gain, self._window_foreground(img, rect, gain))
        got = t._refined(rect, t._entry, (pred, 1.5 * ref))
        cands = [min(got, key=lambda cd: float(np.hypot(*(cd.centre - pred))))] if got else []
        tm = t._template_candidate(img, pred, max(ref, 8.0)) if c.light.template else None
        if tm is not None:
            cands.append(tm)
        out = t._ranked(cands, pred, ref)
        if not any(not cd.from_template and self._near_and_sized(cd, pred, ref) for cd in out):
            return None
        return out

    def _window_foreground(self, img: np.ndarray, rect: tuple[int, int, int, int], gain: np.ndarray
                           ) -> np.ndarray:
        """(H, W) uint8 0/1 half-resolution whole-frame mask, zero but for the foreground of the
        half-resolution pixels that the full-resolution window ``rect`` = (x, y, w, h) covers
        (the part :meth:`capture.fg_tracker.ForegroundViewTracker._refined` reads)."""
        k = self.scale
        model = self.small
        sh, sw = model.shape
        W, H = self.size
        sx0, sy0, sx1, sy1 = small_box(rect, k, (sh, sw))   # the pixels _refined reads
        crop = img[round(sy0 / k):min(round(sy1 / k), H), round(sx0 / k):min(round(sx1 / k), W)]
        small = cv2.resize(crop, (sx1 - sx0, sy1 - sy0), interpolation=cv2.INTER_AREA)
        fg = np.zeros((sh, sw), np.uint8)
        fg[sy0:sy1, sx0:sx1] = model.foreground_crop(small, (sx0, sy0, sx1 - sx0, sy1 - sy0), gain)
        return fg
