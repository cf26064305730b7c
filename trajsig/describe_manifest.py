"""Describe every row of a manifest (``trajsig learn``, ``trajsig classify``): in this process,
or as Dask tasks on a local or remote cluster (``--workers`` / ``--scheduler``).

One rule for both: a row whose trajectory cannot be described (too short, degenerate) is
skipped with its reason (or, with ``strict``, stops the command naming the file); a missing or
malformed trajectory file always stops it. The signatures do not depend on where they were
computed (one BLAS thread per worker; the estimator is deterministic).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from trajsig.cli_common import CommandError
from trajsig.importers import ManifestEntry
from trajsig.signature.classes.classify import describe_for_class
from trajsig.signature.errors import InputError
from trajsig.signature.estimation.options import DescribeOptions
from trajsig.signature.signature_type import Signature
from trajsig.signature.trajectory_io import load_trajectory

if TYPE_CHECKING:
    from distributed import Client

Described = tuple[Signature | None, str, bool]
"""(signature, "", False); (None, why it could not be described, False); or (None, the file's
one-line error, True) for a missing or malformed file."""


def describe_entry(entry: ManifestEntry, options: DescribeOptions) -> Described:
    """Load and describe one manifest row; problems are returned, not raised, so that every
    path reports the first one in manifest order."""
    try:
        traj = load_trajectory(entry.resolve())
    except (InputError, OSError) as ex:
        return None, str(ex) or type(ex).__name__, True
    try:
        return describe_for_class(traj, options), "", False
    except ValueError as ex:
        return None, " ".join(str(ex).split()) or type(ex).__name__, False


def _describe_chunk(entries: Sequence[ManifestEntry], options: DescribeOptions) -> list[Described]:
    from trajsig.distributed import single_threaded

    with single_threaded():
        return [describe_entry(e, options) for e in entries]


def describe_entries(entries: Sequence[ManifestEntry], options: DescribeOptions, *, strict: bool = False,
                     what: str = "describe", client: Client | None = None
                     ) -> tuple[list[Signature | None], list[tuple[str, str]]]:
    """Every manifest row described: (signatures with None for the skipped rows, the skipped
    (path, reason) pairs in manifest order). ``client``: run as Dask tasks (chunks of rows,
    progress per chunk); None: in this process (stopping at the first problem). Either way the
    first problem in manifest order decides: a missing or malformed file, or with ``strict`` a
    row that cannot be described, raises a one-line error naming the file."""
    from trajsig.progress import Progress

    results: list[Described | None] = [None] * len(entries)
    with Progress(len(entries), what, "trajectories") as prog:
        if client is None:
            for i, e in enumerate(entries):
                results[i] = res = describe_entry(e, options)
                prog.update(1)
                if res[2] or (strict and res[0] is None):
                    break
        else:
            _describe_on(client, entries, options, results, prog)
    sigs: list[Signature | None] = []
    skipped: list[tuple[str, str]] = []
    for e, res in zip(entries, results, strict=True):
        assert res is not None  # the serial loop stops only at a problem, raised below
        sig, why, fatal = res
        if fatal:
            raise CommandError(why)
        if sig is None:
            if strict:
                raise CommandError(f"{e.resolve()}: {why}")
            skipped.append((e.path, why))
        sigs.append(sig)
    return sigs, skipped


def _describe_on(client: Client, entries: Sequence[ManifestEntry], options: DescribeOptions,
                 results: list[Described | None], prog) -> None:
    """Fill ``results`` from Dask tasks of contiguous chunks (4 per worker, at most 64 rows);
    a task that failed as a whole (its worker died) raises."""
    from trajsig.distributed import TaskFailure, chunked, stream_tasks

    n_workers = max(1, len(client.scheduler_info().get("workers", {})))
    parts = chunked(list(range(len(entries))), max(4 * n_workers, -(-len(entries) // 64)))
    chunks = [[entries[i] for i in part] for part in parts]
    for k, res in stream_tasks(client, _describe_chunk, chunks, options, key_prefix="trajsig-describe"):
        if isinstance(res, TaskFailure):
            raise CommandError(f"describing {len(chunks[k])} trajectories from {chunks[k][0].path}: "
                               f"{res.message}")
        for i, r in zip(parts[k], res, strict=True):
            results[i] = r
        prog.update(len(res))
