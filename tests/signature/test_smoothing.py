"""Smoothers (paper Sec. 6.1): noise reduction on a known curve, corner preservation, NaN runs."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.errors import InputError
from trajsig.signature.smoothing import (
    MovingAverage,
    Wavelet,
    adaptive_half_widths,
    chain,
    make_step,
    moving_average,
    wavelet,
)
from trajsig.signature.trajectory import Trajectory

C = curves.helix(n=400)
RNG = np.random.default_rng(0)
NOISY = Trajectory(C.t, C.xyz + RNG.normal(0, 0.01, C.xyz.shape))


def _rms(xyz: np.ndarray, truth: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((xyz - truth) ** 2, axis=1))))


def _corner(noise: float = 0.002) -> tuple[Trajectory, np.ndarray]:
    s = np.linspace(0, 1, 101)
    p = np.zeros((201, 3))
    p[:101, 0] = s
    p[100:, 0] = 1
    p[100:, 1] = s
    rng = np.random.default_rng(1)
    return Trajectory(np.arange(201) / 25.0, p + rng.normal(0, noise, p.shape)), p


def test_moving_average_reduces_rms_error() -> None:
    raw = _rms(NOISY.xyz, C.xyz)
    assert _rms(moving_average(NOISY, 7).xyz, C.xyz) < raw / 1.5
    assert _rms(moving_average(NOISY, 7, adaptive=False).xyz, C.xyz) < raw / 2.0


def test_wavelet_reduces_rms_error_and_keeps_length() -> None:
    raw = _rms(NOISY.xyz, C.xyz)
    out = wavelet(NOISY)
    assert len(out) == len(NOISY)
    assert _rms(out.xyz, C.xyz) < raw / 1.6
    assert _rms(wavelet(NOISY, levels=(1, 2, 3, 4, 5)).xyz, C.xyz) < raw / 1.6
    # edges: no boundary blow-up in the first/last 10 samples
    e = np.linalg.norm(out.xyz - C.xyz, axis=1)
    assert e[:10].max() < 0.05 and e[-10:].max() < 0.05


def test_chain_beats_raw() -> None:
    out = chain(NOISY, [MovingAverage(span=7), Wavelet()])
    assert _rms(out.xyz, C.xyz) < _rms(NOISY.xyz, C.xyz) / 2.0


@pytest.mark.parametrize("span", [7, 11, 15])
def test_adaptive_window_keeps_the_corner(span: int) -> None:
    tr, truth = _corner()
    ada = moving_average(tr, span)
    plain = moving_average(tr, span, adaptive=False)
    # the corner sample moves by less than 2.5 noise sigmas; the plain average cuts it
    assert np.linalg.norm(ada.xyz[100] - truth[100]) < 0.005
    assert np.linalg.norm(plain.xyz[100] - truth[100]) > 0.01
    k = adaptive_half_widths(tr.xyz, span)
    assert k[100] == 0 and k[30] == (span - 1) // 2 and k[170] == (span - 1) // 2
    assert _rms(ada.xyz, truth) < _rms(tr.xyz, truth) / 1.5


def test_nan_rows_preserved_and_runs_independent() -> None:
    xyz = np.array(NOISY.xyz)
    xyz[100:110] = np.nan
    tr = Trajectory(C.t, xyz)
    for out in (moving_average(tr, 7), wavelet(tr)):
        assert np.array_equal(out.valid, tr.valid)
        # the run after the gap is smoothed exactly as if it stood alone
    alone = moving_average(tr.slice(110, 400), 7)
    np.testing.assert_allclose(moving_average(tr, 7).xyz[110:], alone.xyz)


def test_bad_parameters() -> None:
    with pytest.raises(InputError):
        moving_average(NOISY, 4)
    with pytest.raises(InputError):
        wavelet(NOISY, "nonsense")
    with pytest.raises(InputError):
        wavelet(NOISY, levels=(0,))
    with pytest.raises(InputError):
        make_step("gauss")
    with pytest.raises(InputError, match="unknown option"):
        make_step("wavelet", {"span": 3})
    with pytest.raises(InputError):
        chain(NOISY, [Wavelet(wavelet="nonsense")])


def test_wavelet_on_quantised_flat_coordinate_stays_finite():
    # a coordinate exactly 0 throughout (a planar sensor): all details and the threshold are 0
    t = np.arange(64) / 25.0
    xyz = np.column_stack([np.round(np.sin(t) * 128) / 128, np.cos(t), np.zeros(64)])
    out = wavelet(Trajectory(t, xyz))
    assert np.all(np.isfinite(out.xyz))
    np.testing.assert_array_equal(out.xyz[:, 2], 0.0)
