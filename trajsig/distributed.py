"""Reusable Dask machinery: a client from ``--workers`` / ``--scheduler``, tasks streamed back as
they finish, and a progress display.

Used by ``trajsig batch`` (one task per stereo recording) and meant for any other command that
maps an independent, pure function over many inputs (describing many trajectories, DTW 1-NN
over many queries: partition the inputs into chunks with :func:`chunked`, one task per chunk).

Typical use::

    from trajsig.distributed import ClusterOptions, dask_client, stream_tasks

    with dask_client(ClusterOptions(workers=2)) as client:
        for index, result in stream_tasks(client, my_function, items, extra_arg):
            ...  # results arrive in completion order; index is the item's position

Rules the tasks must follow (all checked by ``tests/cli/test_batch*.py`` for ``trajsig batch``):

* a task is a top-level function of picklable arguments (cloudpickle sends it by reference);
* it must be idempotent: Dask re-runs a task whose worker died (``distributed.scheduler.
  allowed-failures``, default 3), so write outputs atomically (stage, then rename);
* it should catch its own expected errors and return them as data, so one bad input does not
  stop the others; an exception that escapes is delivered as a :class:`TaskFailure`;
* call :func:`single_threaded` inside it, so BLAS/OpenCV use one thread per worker process
  (the worker processes already have one Dask thread each): the cores are shared out by Dask,
  and the results do not depend on the thread count.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, TextIO, TypeVar

from trajsig.signature.errors import InputError

if TYPE_CHECKING:
    from distributed import Client

T = TypeVar("T")
"""An item handed to a task."""
R = TypeVar("R")
"""What a task returns."""

#: Environment of the local worker processes (set before they start; ``dask worker`` processes
#: get the same from Dask's ``distributed.nanny.pre-spawn-environ`` defaults).
WORKER_ENV: dict[str, str] = {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1",
                              "NUMBA_NUM_THREADS": "1", "MALLOC_TRIM_THRESHOLD_": "65536"}


@dataclass(frozen=True)
class ClusterOptions:
    """Where the tasks run.

    Attributes:
        workers: number of local worker processes (one thread each); None = the number of cores.
            Ignored with ``scheduler``.
        scheduler: address of a running ``dask scheduler`` (``tcp://HOST:PORT``); its workers
            must see the same files at the same paths (a shared file system).
        dashboard: address of the local cluster's dashboard (e.g. ``":8787"``; needs the
            ``bokeh`` package); None = no dashboard.
        timeout: seconds to wait for a remote scheduler to answer.
    """

    workers: int | None = None
    scheduler: str | None = None
    dashboard: str | None = None
    timeout: float = 20.0

    def __post_init__(self) -> None:
        if self.workers is not None and self.workers < 1:
            raise InputError(f"--workers must be at least 1, got {self.workers}")
        if self.scheduler is not None:
            addr = self.scheduler
            if "://" not in addr or not addr.split("://", 1)[1]:
                raise InputError(f"--scheduler: expected an address like tcp://HOST:PORT, got {addr!r}")

    @property
    def n_local_workers(self) -> int:
        """Worker processes a local cluster gets."""
        return self.workers if self.workers is not None else max(1, os.cpu_count() or 1)


def _quiet_dask_logs() -> None:
    import logging

    for name in ("distributed", "distributed.nanny", "distributed.scheduler", "distributed.worker",
                 "distributed.core", "distributed.http.proxy"):
        logging.getLogger(name).setLevel(logging.ERROR)


@contextlib.contextmanager
def dask_client(options: ClusterOptions | None = None) -> Iterator[Client]:
    """A ``distributed.Client``: connected to ``options.scheduler``, or to a new
    ``LocalCluster`` of ``options.n_local_workers`` processes with one thread each (closed on
    exit, also after Ctrl-C)."""
    import dask
    from distributed import Client, LocalCluster

    opts = options or ClusterOptions()
    _quiet_dask_logs()
    if opts.scheduler is not None:
        try:
            client = Client(opts.scheduler, timeout=opts.timeout)
        except (OSError, TimeoutError) as e:
            raise InputError(f"--scheduler {opts.scheduler}: cannot connect ({' '.join(str(e).split())})"
                             ) from None
        try:
            yield client
        finally:
            client.close()
        return
    env = {**dask.config.get("distributed.nanny.pre-spawn-environ", {}), **WORKER_ENV}
    with dask.config.set({"distributed.nanny.pre-spawn-environ": env,
                          "distributed.worker.daemon": False}):
        cluster = LocalCluster(n_workers=opts.n_local_workers, threads_per_worker=1, processes=True,
                               dashboard_address=opts.dashboard or ":0", host="127.0.0.1",
                               silence_logs=40)
    try:
        client = Client(cluster)
        try:
            yield client
        finally:
            client.close()
    finally:
        cluster.close()


def _scheduler_has_bokeh() -> bool:
    import importlib.util

    return importlib.util.find_spec("bokeh") is not None


def dashboard_link(client: Client) -> str | None:
    """The dashboard address of the client's scheduler, or None when it serves no dashboard
    (the scheduler always runs an HTTP server; the dashboard itself needs ``bokeh`` there)."""
    try:
        if not client.run_on_scheduler(_scheduler_has_bokeh):
            return None
        return str(client.dashboard_link)
    except Exception:  # pragma: no cover - scheduler gone or refusing
        return None


@dataclass(frozen=True)
class TaskFailure:
    """A task whose exception escaped it (or whose workers kept dying): the one-line message."""

    message: str


def one_line(exc: BaseException) -> str:
    """An exception as one line (its message; the type name for a message-less one)."""
    msg = " ".join(str(exc).split())
    return msg or type(exc).__name__


def stream_tasks(client: Client, fn: Callable[..., R], items: Sequence[T], *args: object,
                 key_prefix: str = "trajsig", **kwargs: object) -> Iterator[tuple[int, R | TaskFailure]]:
    """Submit ``fn(item, *args, **kwargs)`` for every item; yield ``(index, result)`` as each
    finishes (completion order). A task that raised, or whose worker died more often than Dask
    allows, yields a :class:`TaskFailure`. Leaving the loop early cancels the rest."""
    from distributed import as_completed

    if not items:
        return
    token = os.urandom(4).hex()
    futures = [client.submit(fn, item, *args, key=f"{key_prefix}-{token}-{i}", pure=False, **kwargs)
               for i, item in enumerate(items)]
    index = {f.key: i for i, f in enumerate(futures)}
    try:
        for fut in as_completed(futures):
            i = index[fut.key]
            try:
                res = fut.result()
            except Exception as e:  # the task raised, or KilledWorker
                name = type(e).__name__
                res = TaskFailure(f"{name}: {one_line(e)}" if name == "KilledWorker" else one_line(e))
            fut.release()
            yield i, res
    finally:
        client.cancel([f for f in futures if not f.done()])


def chunked(items: Sequence[T], n_chunks: int) -> list[list[T]]:
    """``items`` in at most ``n_chunks`` contiguous, nearly equal chunks (order kept); for
    tasks much shorter than Dask's per-task overhead (~ms), submit chunks instead of items."""
    n = max(1, min(int(n_chunks), len(items)))
    bounds = [round(k * len(items) / n) for k in range(n + 1)]
    return [list(items[a:b]) for a, b in itertools.pairwise(bounds) if b > a]


def map_ordered(fn: Callable[..., R], items: Sequence[T], *args: object,
                options: ClusterOptions | None = None, client: Client | None = None,
                chunks_per_worker: int = 4, **kwargs: object) -> list[R]:
    """``[fn(item, *args, **kwargs) for item in items]`` on a Dask cluster, in input order.

    The items go in ``chunks_per_worker`` chunks per worker (one task each), on ``client`` or
    on a cluster made from ``options`` for this call. Neither: in this process without Dask
    (the fastest for short work on few cores: see bench/results/batch.md). An exception in
    ``fn`` is raised here as :class:`RuntimeError` with its message.
    """
    if client is None and options is None:
        return [fn(item, *args, **kwargs) for item in items]
    with contextlib.ExitStack() as stack:
        if client is None:
            client = stack.enter_context(dask_client(options))
        n_workers = max(1, len(client.scheduler_info().get("workers", {})))
        parts = chunked(items, n_workers * chunks_per_worker)
        out: list[list[R] | None] = [None] * len(parts)
        for i, res in stream_tasks(client, _apply_chunk, parts, fn, args, kwargs, key_prefix="trajsig-map"):
            if isinstance(res, TaskFailure):
                raise RuntimeError(res.message)
            out[i] = res
    return [r for part in out for r in (part or [])]


def _apply_chunk(part: Sequence[T], fn: Callable[..., R], args: tuple[object, ...],
                 kwargs: dict[str, object]) -> list[R]:
    with single_threaded():
        return [fn(item, *args, **kwargs) for item in part]


@contextlib.contextmanager
def single_threaded() -> Iterator[None]:
    """BLAS/OpenMP pools and OpenCV limited to one thread while the block runs."""
    from threadpoolctl import threadpool_limits

    try:
        import cv2

        before = cv2.getNumThreads()
        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover - cv2 is a dependency
        cv2, before = None, 0
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        if cv2 is not None:
            cv2.setNumThreads(before)


class Progress:
    """Progress over finished tasks: one tqdm bar with ETA on a terminal, otherwise one plain
    line per finished task on ``stream`` (``prefix`` starts each line)."""

    def __init__(self, total: int, prefix: str, stream: TextIO | None = None, bar: bool | None = None,
                 unit: str = "recording") -> None:
        self.total, self.prefix, self.done = total, prefix, 0
        self.stream = stream if stream is not None else sys.stderr
        use_bar = self.stream.isatty() if bar is None else bar
        self._bar = None
        if use_bar and total:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit=unit, desc=prefix.rstrip(": "), file=self.stream,
                             dynamic_ncols=True)
        self._t0 = time.perf_counter()

    def say(self, msg: str) -> None:
        """A message line that does not break the bar."""
        if self._bar is not None:
            self._bar.write(f"{self.prefix}{msg}", file=self.stream)
        else:
            print(f"{self.prefix}{msg}", file=self.stream, flush=True)

    def advance(self, line: str) -> None:
        """One more task finished; ``line`` describes it (printed without a terminal)."""
        self.done += 1
        if self._bar is not None:
            self._bar.set_postfix_str(line[:40], refresh=False)
            self._bar.update(1)
        else:
            print(f"{self.prefix}[{self.done}/{self.total}] {line}", file=self.stream, flush=True)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

