"""The hand's colour model of one view: hue-saturation histograms of the hand and of its scene.

Learnt from the palm pixels actually found (no fixed hue range) and adapted slowly; a candidate
is scored by the mean ``p(hand | colour) = H_hand / (H_hand + H_scene)`` of its palm pixels, so a
moving object of another colour (a card held in front of the hand) is not taken for it. The
crops given are HSV (OpenCV: H 0..180, S and V 0..255) of frames already divided by their gain
against the background (white balance and exposure drift cancelled).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

_RANGES = [0, 180, 0, 256]


@dataclass(frozen=True)
class ColourConfig:
    """Colour-model parameters.

    Attributes:
        rate: rate at which the model follows the palm pixels found (0..1].
        hue_bins, sat_bins: histogram size.
        s_min, v_min: pixels greyer or darker than these are not coloured (not counted).
    """

    rate: float = 0.1
    hue_bins: int = 30
    sat_bins: int = 32
    s_min: int = 30
    v_min: int = 25


class HandColour:
    """The hand's and the scene's colour histograms (see the module docstring); empty until
    :meth:`learn` is first given a palm of the foreground."""

    def __init__(self, config: ColourConfig | None = None) -> None:
        self.config = config or ColourConfig()
        self.hand: np.ndarray | None = None       # (hue_bins, sat_bins) float32, sums to 1
        self.scene: np.ndarray | None = None
        self.reference = float("nan")             # running score of the hand found
        self._lut: np.ndarray | None = None       # 255 p(hand | colour), float32 (cached)

    @property
    def known(self) -> bool:
        """Whether a model has been learnt."""
        return self.hand is not None

    def forget(self) -> None:
        """Drop the model (what was learnt may have been something else)."""
        self.hand = self.scene = self._lut = None
        self.reference = float("nan")

    def _histogram(self, hsv: np.ndarray, mask: np.ndarray) -> np.ndarray:
        c = self.config
        valid = cv2.inRange(hsv, (0, c.s_min, c.v_min), (180, 255, 255)) & (mask * 255)
        h = cv2.calcHist([hsv], [0, 1], valid, [c.hue_bins, c.sat_bins], _RANGES)
        h = cv2.GaussianBlur(h, (3, 3), 0)
        return h / max(float(h.sum()), 1.0)

    def likelihood(self, hsv: np.ndarray) -> np.ndarray:
        """(h, w) float32 ``255 p(hand | colour)`` of an HSV crop (the model must be known)."""
        if self._lut is None:
            self._lut = (255 * (self.hand / (self.hand + self.scene + 1e-9))).astype(np.float32)
        return cv2.calcBackProject([hsv], [0, 1], self._lut, _RANGES, 1)

    def score(self, hsv: np.ndarray, hand: np.ndarray) -> float:
        """Mean ``p(hand | colour)`` (0..1) of the pixels of an HSV crop under the (h, w) 0/1
        ``hand`` mask (1 without a model, 0 for an empty mask)."""
        if self.hand is None:
            return 1.0
        return float(self.likelihood(hsv)[hand > 0].mean()) / 255.0 if np.any(hand) else 0.0

    def learn(self, hsv: np.ndarray, hand: np.ndarray, blob: np.ndarray, scene_too: bool = True) -> None:
        """Follow the hand's colour (``hand`` mask of the HSV crop) and, with ``scene_too``, the
        scene's (the crop outside the ``blob`` mask). The first model needs the scene."""
        if self.hand is None and not scene_too:
            return
        h = self._histogram(hsv, hand)
        if self.hand is None:
            self.hand, self.scene = h, self._histogram(hsv, 1 - blob)
        else:
            r = self.config.rate
            self.hand = (1 - r) * self.hand + r * h
            if scene_too:
                self.scene = (1 - r) * self.scene + r * self._histogram(hsv, 1 - blob)
        self._lut = None
        s = self.score(hsv, hand)
        self.reference = s if not np.isfinite(self.reference) else 0.9 * self.reference + 0.1 * s
