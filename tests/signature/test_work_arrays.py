"""Per-thread work arrays (signature/estimation/work_arrays.py) and the window choice's use of them:
the same memory reused per name and thread, grown when needed, never shared between threads;
the window samples written into one are the same as a fresh array's."""

from __future__ import annotations

import threading

import numpy as np
from trajsig.signature.estimation.ortho import windows
from trajsig.signature.estimation.work_arrays import work_array


def test_work_array_reused_grown_and_per_thread() -> None:
    a = work_array("test_a", (3, 4))
    assert a.shape == (3, 4) and a.dtype == np.float64 and a.flags.c_contiguous
    a[:] = 7.0
    b = work_array("test_a", (2, 5))  # smaller: the same memory
    assert np.shares_memory(a, b)
    c = work_array("test_a", (10, 10))  # larger: a new array, kept from now on
    assert not np.shares_memory(a, c)
    assert np.shares_memory(c, work_array("test_a", (4,)))
    assert not np.shares_memory(c, work_array("test_b", (4,)))  # another name
    other = []
    t = threading.Thread(target=lambda: other.append(work_array("test_a", (10, 10))))
    t.start()
    t.join()
    assert not np.shares_memory(c, other[0])  # another thread


def test_windows_into_a_given_array_are_the_same() -> None:
    x = np.random.default_rng(0).normal(size=(40, 3))
    centres = np.array([5, 6, 20, 30])
    out = work_array("test_windows", (11, 4, 3))
    out[:] = np.nan
    np.testing.assert_array_equal(windows(x, centres, 5, out), windows(x, centres, 5))
    np.testing.assert_array_equal(windows(x, centres, 5)[:, 3 * 2 + 1], x[20 - 5:20 + 6, 1])
