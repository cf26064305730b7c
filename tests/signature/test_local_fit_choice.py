"""Which non-uniform local fits run compiled (local_fit_kernels.runs_compiled, compile_for): by the call's
size and its describe() scope only, so a call's values never depend on what ran before."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature.estimation import local_fit_kernels, local_fit_lanes
from trajsig.signature.estimation.describe import describe
from trajsig.signature.estimation.weight_store import shared_weights
from trajsig.signature.signature_type import SE_CHANNELS
from trajsig.signature.trajectory import Trajectory

from tests.signature.test_weight_store import _jittered


def test_the_choice_is_the_size_of_the_call_or_a_marked_scope(monkeypatch: pytest.MonkeyPatch) -> None:
    """From MIN_WORK = windows × (2m+1) × (p+1) on (one formula, local_fit_kernels.work), or in a
    scope that compile_for or such a call marked; never because a kernel happens to be compiled
    already."""
    monkeypatch.setattr(local_fit_kernels, "MIN_WORK", 9 * 7 * 100)
    local_fit_lanes.lane_fits_kernel.compiled()  # compiled in this process: must not matter
    assert not local_fit_kernels.runs_compiled(99, 4, 6) and local_fit_kernels.runs_compiled(100, 4, 6)
    assert local_fit_kernels.work(np.arange(100), 4, 6) == local_fit_kernels.work(100, 4, 6) == 6300
    t = np.arange(50.0)
    with shared_weights(t) as store:
        assert not local_fit_kernels.compile_for(6299) and not store.compiled
        assert not local_fit_kernels.runs_compiled(1, 1, 1)
        assert local_fit_kernels.compile_for(6300) and store.compiled
        assert local_fit_kernels.runs_compiled(1, 1, 1)
    assert not local_fit_kernels.runs_compiled(1, 1, 1)
    with shared_weights(t) as store:  # a call of the compiled size marks its scope
        assert local_fit_kernels.runs_compiled(100, 4, 6) and store.compiled
        assert local_fit_kernels.runs_compiled(1, 1, 1)
    monkeypatch.setattr(local_fit_kernels, "ENABLED", False)
    assert not local_fit_kernels.runs_compiled(100, 4, 6) and not local_fit_kernels.compile_for(10**9)


def test_a_small_call_gives_the_same_bits_after_the_kernels_were_compiled() -> None:
    """describe() of 400 jittered samples (window 9 and the automatic window: below the compiled
    size) before and after every compiled kernel was loaded in this process: the same bits."""
    t, x = _jittered(400, 3)
    traj = Trajectory(t, x)
    before = [describe(traj, window=9, degree=6), describe(traj)]
    for kernel in (local_fit_lanes.lane_fits_kernel, local_fit_lanes.lane_gram_kernel,
                   local_fit_kernels.fits_kernel, local_fit_kernels.weights_kernel,
                   local_fit_kernels.rows_kernel, local_fit_kernels.increment_kernel):
        kernel.compiled()
    after = [describe(traj, window=9, degree=6), describe(traj)]
    for a, b in zip(before, after, strict=True):
        assert a.params == b.params
        for name in ("kappa", "kappa_s", "tau", "tau_s", "speed", *SE_CHANNELS):
            u, v = getattr(a, name), getattr(b, name)
            assert np.array_equal(u, v, equal_nan=True), name
