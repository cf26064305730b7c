"""Describe every row of a manifest (``trajsig learn``, ``trajsig classify``): in this process,
or as Dask tasks on a local or remote cluster (``--workers`` / ``--scheduler``).

One rule for both: a row whose trajectory cannot be described (too short, degenerate) is
skipped with its reason (or, with ``strict``, stops the command naming the file); a missing or
malformed trajectory file always stops it. The signatures do not depend on where they were
computed (one BLAS thread per worker; the estimator is deterministic).
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from typing import TYPE_CHECKING

from trajsig.cli_common import CommandError
from trajsig.importers import ManifestEntry
from trajsig.signature.classes.classify import describe_for_class
from trajsig.signature.estimation.options import DescribeOptions
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory_io import load_trajectory

if TYPE_CHECKING:
    from distributed import Client

    from trajsig.distributed import ClusterOptions

Described = tuple[Signature | None, str]
"""(signature, "") or (None, why it could not be described)."""


def describe_entry(entry: ManifestEntry, options: DescribeOptions) -> Described:
    """Load and describe one manifest row; a file error raises (``FileFormatError``)."""
    traj = load_trajectory(entry.resolve())
    try:
        return describe_for_class(traj, options), ""
    except ValueError as ex:
        return None, " ".join(str(ex).split()) or type(ex).__name__


def _describe_chunk(entries: Sequence[ManifestEntry], options: DescribeOptions) -> list[Described]:
    from trajsig.distributed import single_threaded

    with single_threaded():
        return [describe_entry(e, options) for e in entries]


def describe_entries(entries: Sequence[ManifestEntry], options: DescribeOptions, *, strict: bool = False,
                     what: str = "describe", client: Client | None = None
                     ) -> tuple[list[Signature | None], list[tuple[str, str]]]:
    """Every manifest row described: (signatures with None for the skipped rows, the skipped
    (path, reason) pairs in manifest order). ``client``: run as Dask tasks (chunks of rows,
    progress per chunk); None: in this process. With ``strict`` the first row (in manifest
    order) that cannot be described raises a one-line error naming its file."""
    from trajsig.progress import Progress

    results: list[Described | None] = [None] * len(entries)
    with Progress(len(entries), what, "trajectories") as prog:
        if client is None:
            for i, e in enumerate(entries):
                results[i] = describe_entry(e, options)
                if strict and results[i][0] is None:
                    break
                prog.update(1)
        else:
            _describe_on(client, entries, options, results, prog)
    sigs: list[Signature | None] = []
    skipped: list[tuple[str, str]] = []
    for e, res in zip(entries, results, strict=True):
        if res is None:  # after a strict stop
            break
        sig, why = res
        if sig is None:
            if strict:
                raise CommandError(f"{e.resolve()}: {why}")
            skipped.append((e.path, why))
        sigs.append(sig)
    return sigs, skipped


def _describe_on(client: Client, entries: Sequence[ManifestEntry], options: DescribeOptions,
                 results: list[Described | None], prog) -> None:
    """Fill ``results`` from Dask tasks of contiguous chunks (4 per worker, at most 64 rows)."""
    from trajsig.distributed import TaskFailure, chunked, stream_tasks

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    parts = chunked(list(range(len(entries))), max(4 * n_workers, -(-len(entries) // 64)))
    chunks = [[entries[i] for i in part] for part in parts]
    for k, res in stream_tasks(client, _describe_chunk, chunks, options, key_prefix="trajsig-describe"):
        if isinstance(res, TaskFailure):
            raise CommandError(res.message)
        for i, r in zip(parts[k], res, strict=True):
            results[i] = r
        prog.update(len(res))


def add_cluster_arguments(parser: argparse.ArgumentParser) -> None:
    """``--workers`` / ``--scheduler`` / ``--dashboard`` for commands that run in this process
    unless asked (``trajsig learn``)."""
    from trajsig.cli_common import positive_int

    d = parser.add_argument_group("Dask (default: everything in this process)")
    where = d.add_mutually_exclusive_group()
    where.add_argument("--workers", type=positive_int, default=None, metavar="N",
                       help="describe and fit on N local worker processes, one thread each")
    where.add_argument("--scheduler", default=None, metavar="ADDRESS",
                       help="use the running cluster of this `dask scheduler` (tcp://HOST:PORT); its "
                       "`dask worker`s must see the manifest's files at the same paths")
    d.add_argument("--dashboard", default=None, metavar="ADDRESS",
                   help="serve the local cluster's dashboard there, e.g. :8787 (needs bokeh; default off)")


def cluster_from_args(args: argparse.Namespace) -> ClusterOptions | None:
    """The cluster asked for by :func:`add_cluster_arguments`' options, None for this process."""
    if args.workers is None and args.scheduler is None:
        return None
    from trajsig.distributed import ClusterOptions

    try:
        return ClusterOptions(workers=args.workers, scheduler=args.scheduler, dashboard=args.dashboard)
    except ValueError as e:
        raise CommandError(str(e)) from None
