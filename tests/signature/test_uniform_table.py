"""polyfit.uniform_table built column by column (polyfit._uniform_column_table, cached per column
and span) against the rows of polyfit.uniform_rows for the whole set, and against the explicit
pseudo-inverse filters of the main and edge fits."""

from __future__ import annotations

import numpy as np
from trajsig.signature.estimation import polyfit as P


def test_table_is_the_rows_of_the_set() -> None:
    specs = ((3, 4, 0), (6, 5, 2, 4, 4), (2, 4, 1), (9, 7, 3, 5, 4))  # spans differ: R = 9
    big = P.span(specs)
    n0 = 2 * big + 2
    rows = np.concatenate([np.arange(big + 1), np.arange(n0 - big, n0)])
    main, edge = P.uniform_table(specs)
    ref_main, ref_edge = P.uniform_rows(specs, n0, rows)
    np.testing.assert_array_equal(main, ref_main)
    np.testing.assert_array_equal(edge, ref_edge)
    # the interior row of column 2 is the centred (m = 2, p = 4) first-derivative filter
    w = P.uniform_weights(2, 4, P.MAX_DERIV)[2, 1]
    np.testing.assert_allclose(main[big, 2, big - 2:big + 3], w, rtol=0, atol=1e-15)
    assert not main[big, 2, :big - 2].any() and not main[big, 2, big + 3:].any()
    # sample 0 of column 1 takes its edge fit (4, 4) from the first window
    np.testing.assert_allclose(edge[0, 1, :9], P.uniform_weights(4, 4, P.MAX_DERIV)[0, 2], rtol=0, atol=1e-15)


def test_a_column_recurs_across_tables(monkeypatch) -> None:
    """The same column in two sets of the same span is built once: three one-column builds for
    the two two-column sets (a per-set build would make two two-column ones)."""
    P._uniform_column_table.cache_clear()
    P.uniform_table.cache_clear()
    built: list[int] = []
    real = P.uniform_rows

    def spy(specs, *args, **kwargs):
        built.append(len(specs))
        return real(specs, *args, **kwargs)

    monkeypatch.setattr(P, "uniform_rows", spy)
    a = P.uniform_table(((5, 6, 2), (4, 4, 0)))
    b = P.uniform_table(((5, 6, 2), (5, 5, 1)))
    assert built == [1, 1, 1]
    np.testing.assert_array_equal(a[0][:, 0], b[0][:, 0])
