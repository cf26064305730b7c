"""The compiled edge table (signature/estimation/window_edge_kernel.py): the same window choices
and values to rounding as the numpy table, and the ski-rental rule that picks it."""

from __future__ import annotations

import numpy as np
import pytest
from trajsig.signature import curves
from trajsig.signature.estimation import window_choice as W
from trajsig.signature.estimation import window_edge as WE
from trajsig.signature.estimation import window_edge_kernel as WK
from trajsig.signature.estimation.noise import extent


@pytest.fixture
def restore_mode():
    yield
    WK.set_mode("auto")


@pytest.mark.parametrize(("family", "n", "noise"), [("viviani", 200, 0.0), ("trefoil", 100, 0.0),
                                                     ("helix", 60, 5e-4), ("brief_curve", 30, 1e-3)])
def test_same_window_choice_both_paths(family: str, n: int, noise: float, restore_mode) -> None:
    """Noise-free curves too, where the bias differences are smallest (rounding ties)."""
    c = getattr(curves, family)(n=n)
    x = c.xyz + np.random.default_rng(n).normal(0.0, noise * extent(c.xyz), c.xyz.shape)
    WK.set_mode("numpy")
    ref = W.choose_windows(c.t, x)
    WK.set_mode("compiled")
    got = W.choose_windows(c.t, x)
    assert got == ref
    # the measured edge rule chose something of its own (so the table was read)
    own = (ref.edge_half_widths, ref.edge_degrees) != (ref.half_widths, ref.degrees)
    assert own or ref.curvature_edge != (0, 0)


def test_orders_subset_and_short_input(restore_mode) -> None:
    """Orders (2, 3, 4) only, and rows past the end of a short input (zero taps), both paths."""
    n = 13
    c = curves.helix(n=n)
    x = c.xyz - c.xyz[0]
    ends = np.concatenate([x, x[::-1]], axis=1)
    use = ((1, 4), (2, 4), (3, 4), (3, 5))
    tab = WE._edge_tables(use, 3)
    out = {}
    for mode in ("numpy", "compiled"):
        WK.set_mode(mode)
        out[mode] = WE.edge_sq_table(ends, tab, 3, (2, 3, 4))
    assert out["numpy"].shape == out["compiled"].shape == (4, 3, 3)
    np.testing.assert_array_equal(np.isnan(out["numpy"]), np.isnan(out["compiled"]))
    fin = np.isfinite(out["numpy"])
    scale = np.max(np.abs(out["numpy"][fin]))
    assert np.max(np.abs(out["numpy"][fin] - out["compiled"][fin])) <= 1e-12 * scale


def test_ski_rental_switches_after_the_price(monkeypatch) -> None:
    """auto: numpy until the charged CPU reaches the price, then compiled; forced modes win."""
    monkeypatch.setitem(WK._state, "mode", "auto")
    monkeypatch.setitem(WK._state, "spent", 0.0)
    monkeypatch.setitem(WK._state, "price", WK.COMPILE_S)
    assert not WK.use_compiled()
    WK.charge(WK.COMPILE_S - 0.1)
    assert not WK.use_compiled()
    WK.charge(0.2)
    assert WK.use_compiled()
    WK.set_mode("numpy")
    assert not WK.use_compiled()
    with pytest.raises(ValueError, match="edge kernel mode"):
        WK.set_mode("fast")


def test_numpy_table_charges_its_time(monkeypatch) -> None:
    """Every numpy table adds its CPU time to the account the rule reads."""
    monkeypatch.setitem(WK._state, "mode", "auto")
    monkeypatch.setitem(WK._state, "spent", 0.0)
    monkeypatch.setitem(WK._state, "price", 1e9)
    c = curves.helix(n=120)
    W.choose_windows(c.t, c.xyz)
    assert WK._state["spent"] > 0.0


def test_price_from_the_disk_cache(monkeypatch) -> None:
    """The price is looked up (stat calls) only once the account reaches the smaller one."""
    monkeypatch.setitem(WK._state, "mode", "auto")
    monkeypatch.setitem(WK._state, "price", None)
    monkeypatch.setitem(WK._state, "spent", 0.5 * WK.LOAD_S)
    WK.use_compiled()
    assert WK._state["price"] is None
    monkeypatch.setitem(WK._state, "spent", WK.LOAD_S)
    monkeypatch.setattr(WK.edge_sq_kernel, "cache_index_exists", lambda: False)
    WK.use_compiled()
    assert WK._state["price"] == WK.COMPILE_S
    monkeypatch.setitem(WK._state, "price", None)
    monkeypatch.setattr(WK.edge_sq_kernel, "cache_index_exists", lambda: True)
    WK.use_compiled()
    assert WK._state["price"] == WK.LOAD_S
