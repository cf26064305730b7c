"""The atomic writer's streamed form (trajsig._fileio.atomic_write_bytes with an iterable of
buffers): written in order while the next buffer is made, nothing left behind on an error."""

from __future__ import annotations

import io
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from trajsig.signature.atomic import atomic_write_bytes
from trajsig.signature.csv_io import numeric_csv_bytes, write_numeric_csv


def _partial(target: Path) -> Path:
    (found,) = target.parent.glob(f".{target.name}.*.partial*")
    return found


def test_parts_written_in_order_while_made(tmp_path: Path) -> None:
    """When part k + 2 is asked for, parts up to k are already in the file: the writer does
    not collect the parts first (it did, and held the whole body in memory)."""
    target = tmp_path / "out.bin"
    parts = [bytes([65 + i % 26]) * (io.DEFAULT_BUFFER_SIZE + 37 * i) for i in range(40)]  # unbuffered
    seen: list[int] = []

    def made() -> Iterator[bytes]:
        for i, p in enumerate(parts):
            if i >= 2:
                seen.append(_partial(target).stat().st_size)
                assert seen[-1] >= sum(len(q) for q in parts[:i - 1])
            yield p

    atomic_write_bytes(target, made())
    assert target.read_bytes() == b"".join(parts)
    assert seen == sorted(seen) and seen[-1] > seen[0]


def test_error_while_making_leaves_nothing(tmp_path: Path) -> None:
    target = tmp_path / "out.csv"
    target.write_bytes(b"old\n")

    def broken() -> Iterator[bytes]:
        yield b"a" * 10_000
        yield b"b" * 10_000
        raise RuntimeError("formatter failed")

    with pytest.raises(RuntimeError, match="formatter failed"):
        atomic_write_bytes(target, broken())
    assert target.read_bytes() == b"old\n"
    assert not list(tmp_path.glob(".out.csv.*"))


def test_streamed_csv_is_the_joined_bytes(tmp_path: Path, monkeypatch) -> None:
    """A table of several orjson chunks written through the stream equals its joined bytes."""
    from trajsig.signature import csv_format

    monkeypatch.setattr(csv_format, "MIN_ROWS", 0)
    monkeypatch.setattr(csv_format, "_CHUNK_ROWS", 64)
    rng = np.random.default_rng(3)
    cols = [rng.normal(size=1000) * 10.0 ** rng.integers(-9, 9, 1000) for _ in range(3)]
    cols[1][::7] = np.nan
    flags = {"valid": np.isfinite(cols[1])}
    write_numeric_csv(tmp_path / "s.csv", ["a", "b", "c"], cols, flags)
    body = numeric_csv_bytes(["a", "b", "c"], cols, flags)
    assert (tmp_path / "s.csv").read_bytes() == body
    assert body.count(b"\n") == 1001


def test_failed_write_closes_the_generator(tmp_path: Path, monkeypatch) -> None:
    """A write error (here: disk full) stops the generator making the parts at once."""
    import builtins

    closed = []

    def made() -> Iterator[bytes]:
        try:
            while True:
                yield b"x" * 100_000
        finally:
            closed.append(True)

    real_open = builtins.open

    class Full:
        def __init__(self, fh) -> None:
            self.fh = fh

        def write(self, _: bytes) -> int:
            raise OSError(28, "No space left on device")

        def __getattr__(self, name):
            return getattr(self.fh, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc) -> None:
            self.fh.close()

    monkeypatch.setattr(builtins, "open", lambda *a, **k: Full(real_open(*a, **k)))
    with pytest.raises(OSError, match="No space left"):
        atomic_write_bytes(tmp_path / "full.bin", made())
    monkeypatch.undo()
    assert closed == [True]
    assert not list(tmp_path.iterdir())


def test_large_parts_flushed_to_disk_as_written(tmp_path: Path, monkeypatch) -> None:
    """Every part of SYNC_PART_BYTES or more is fdatasync'ed on the writer thread after its
    write (so the final fsync has little left to flush), with its bytes already in the file at
    that moment; smaller parts (a header line) are not synced on their own."""
    import trajsig._fileio as fileio

    target = tmp_path / "out.bin"
    monkeypatch.setattr(fileio, "SYNC_PART_BYTES", 5000)
    parts = [b"header\n"] + [bytes([97 + i]) * 5000 for i in range(5)] + [b"tail"]
    sizes: list[int] = []
    monkeypatch.setattr(fileio, "_fdatasync", lambda fd: sizes.append(os.fstat(fd).st_size))
    atomic_write_bytes(target, iter(parts))
    assert sizes == [7 + 5000 * (i + 1) for i in range(5)]
    assert target.read_bytes() == b"".join(parts)
