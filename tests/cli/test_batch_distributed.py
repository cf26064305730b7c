"""trajsig.distributed: chunking, ordered mapping on a real LocalCluster, failures as data,
progress lines."""

from __future__ import annotations

import io
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from trajsig.signature.errors import InputError

from trajsig import distributed as td


@given(st.lists(st.integers(), max_size=60), st.integers(min_value=1, max_value=20))
def test_chunked_keeps_order_and_balances(items: list[int], n: int) -> None:
    parts = td.chunked(items, n)
    assert [x for p in parts for x in p] == items
    assert len(parts) == (min(n, len(items)) if items else 0)
    if parts:
        sizes = [len(p) for p in parts]
        assert min(sizes) >= 1 and max(sizes) - min(sizes) <= 1


def _fails_on_three(x: int) -> float:
    if x == 3:
        raise ValueError("three is   not allowed\nhere")
    return math.sqrt(x)


def test_map_and_stream_on_a_local_cluster() -> None:
    items = list(range(10))
    want = [math.sqrt(x) for x in items]
    assert td.map_ordered(math.sqrt, items) == want  # serial, in process
    with td.dask_client(td.ClusterOptions(workers=1)) as client:
        assert td.map_ordered(math.sqrt, items, client=client, chunks_per_worker=3) == want
        got = dict(td.stream_tasks(client, _fails_on_three, items))
        assert sorted(got) == items
        assert got[3] == td.TaskFailure("three is not allowed here")  # one line
        assert got[4] == 2.0
        with pytest.raises(RuntimeError, match="three is not allowed"):
            td.map_ordered(_fails_on_three, items, client=client)


def test_cluster_options() -> None:
    assert td.ClusterOptions(workers=3).n_local_workers == 3
    assert td.ClusterOptions().n_local_workers >= 1
    with pytest.raises(InputError, match="at least 1"):
        td.ClusterOptions(workers=0)
    with pytest.raises(InputError, match="tcp://HOST:PORT"):
        td.ClusterOptions(scheduler="localhost:8786")


def test_progress_without_terminal_prints_a_line_per_task() -> None:
    buf = io.StringIO()
    with td.Progress(2, "trajsig batch: ", stream=buf) as p:
        p.advance("a ok (1.0 s)")
        p.say("note")
        p.advance("b error: missing")
    assert buf.getvalue().splitlines() == ["trajsig batch: [1/2] a ok (1.0 s)", "trajsig batch: note",
                                           "trajsig batch: [2/2] b error: missing"]


def test_single_threaded_limits_blas_and_restores() -> None:
    import cv2
    from threadpoolctl import threadpool_info

    before = cv2.getNumThreads()
    with td.single_threaded():
        assert cv2.getNumThreads() == 1
        assert all(p["num_threads"] == 1 for p in threadpool_info())
    assert cv2.getNumThreads() == before
