"""Epipolar tolerance from the rig's RMS and each view's palm-centre uncertainty (capture.gating)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from trajsig.capture.gating import CENTRE_FRACTION, K_SIGMA, centre_sigma_px, epipolar_gate_px


def _rig(rms: float) -> SimpleNamespace:
    return SimpleNamespace(rms=rms)


def test_tolerance_is_k_sigmas_of_the_rig_and_both_views_in_quadrature() -> None:
    # rig RMS 0.3 px, palms of 20 and 40 px: sigma^2 = 0.09 + 1 + 4
    assert epipolar_gate_px(_rig(0.3), (20.0, 40.0)) == pytest.approx(K_SIGMA * math.sqrt(5.09))
    # no palm measured: the rig alone; a rig without RMS: 0.5 px
    assert epipolar_gate_px(_rig(0.3), ()) == pytest.approx(K_SIGMA * 0.3)
    assert epipolar_gate_px(_rig(float("nan")), ()) == pytest.approx(K_SIGMA * 0.5)
    # a lost view (NaN radius) adds nothing
    assert epipolar_gate_px(_rig(0.3), (20.0, np.nan)) == pytest.approx(K_SIGMA * math.sqrt(1.09))
    assert centre_sigma_px(20.0) == pytest.approx(CENTRE_FRACTION * 20.0)


def test_the_measured_pair_of_grey_frame_27_passes_and_a_palm_on_the_fingers_does_not() -> None:
    """Grey forearm scene frame 27 (bench_tracking --scenes arm): both palms right (4.3 and
    2.4 px off the true centres, radii 22.5 and 26.9 px), epipolar distance 6.51 px, rejected
    by the former 3 sigma + 0.2 r = 6.44 px. The nearest wrong pair measured: 0.236 sqrt(rL² + rR²)."""
    rig = _rig(float("nan"))
    assert epipolar_gate_px(rig, (22.5, 26.9)) > 6.51
    assert epipolar_gate_px(rig, (25.0, 25.0)) < 0.236 * math.hypot(25.0, 25.0)


@given(st.floats(0.05, 3.0), st.floats(0.0, 200.0), st.floats(0.0, 200.0), st.floats(0.1, 10.0))
def test_tolerance_scales_with_the_image(rms: float, rl: float, rr: float, s: float) -> None:
    """Symmetric in the views, and in pixels: an image s times larger (rig RMS and palms s times
    larger) has an s times larger tolerance; it never falls below the rig's own k sigma."""
    t = epipolar_gate_px(_rig(rms), (rl, rr))
    assert t == pytest.approx(epipolar_gate_px(_rig(rms), (rr, rl)))
    assert epipolar_gate_px(_rig(s * rms), (s * rl, s * rr)) == pytest.approx(s * t, rel=1e-9)
    assert t >= K_SIGMA * rms * (1 - 1e-12)
