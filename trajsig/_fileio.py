"""The one atomic writer and the output rules every command follows (docs/safety.md).

A base-layer module: it imports nothing of ours, so every layer (``calibration``, ``signature``,
``capture``, ``reproduce``, ``trajsig``) may use it (tests/project/test_layering.py allows exactly this
module). It lives under ``trajsig/`` because ``trajsig`` is the one installed import name; the
package ``__init__`` imports nothing, so using it pulls in no upper layer.

Rules
-----
* Output is written to a hidden temporary file beside the target (``.NAME.PID.XXXXXXXX.partial``
  plus the target's suffix) and renamed onto it only when complete: a crash or an error leaves
  the target as it was, and nothing new behind. A process killed outright (SIGKILL, power cut)
  cannot clean up; the next write to the same target removes such a leftover when it is
  provably stale (:func:`stale_partial_files`: our own name pattern, a regular file, its writer's
  PID no longer running, and older than the process that finds it).
* Only a regular file, or nothing, may be replaced. A symbolic link, a directory, a device node,
  a FIFO or a socket at the target is refused whatever ``--force`` says (``-o /dev/stdout`` never
  replaces ``/dev/stdout``).
* Without ``--force`` creation is exclusive: the final step is ``os.link`` (which fails when the
  name exists) rather than ``os.replace``, so a file that appeared while the command ran is never
  replaced and two writers to one new path never both succeed. The command line sets this policy
  for the whole command (:func:`output_policy`); library callers get "replace regular files".
* Every file gets mode ``0o666 & ~umask`` (0644 under the usual umask).
* Write errors name the user's path, not the temporary one.
"""

from __future__ import annotations

import contextlib
import contextvars
import errno
import glob
import os
import shutil
import stat
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import BinaryIO

PARTIAL = ".partial"
"""Suffix of every temporary output (files: before the target's own suffix; folders: last)."""

_STARTED = time.time()
"""When this process loaded the module (s since the epoch): temporary files newer than this are
never treated as stale, whatever their PID says (a writer in another PID namespace)."""

_REPLACE_EXISTING: contextvars.ContextVar[bool] = contextvars.ContextVar("trajsig_replace_existing",
                                                                        default=True)


class OutputError(ValueError):
    """An output that must not be written (exists, not a regular file, collides with an input)."""


class OutputWriteError(OSError):
    """Writing an output failed (disk full, permission...); the message names the user's path."""


@contextlib.contextmanager
def output_policy(replace_existing: bool) -> Iterator[None]:
    """Within the block, writers replace an existing regular file only if ``replace_existing``
    (the command line passes ``--force``); otherwise creation is exclusive."""
    token = _REPLACE_EXISTING.set(replace_existing)
    try:
        yield
    finally:
        _REPLACE_EXISTING.reset(token)


def replace_allowed() -> bool:
    """Whether the current :func:`output_policy` lets writers replace existing regular files."""
    return _REPLACE_EXISTING.get()


def current_umask() -> int:
    """The process umask (read without changing it where the OS allows)."""
    try:
        with open("/proc/self/status", encoding="ascii") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def file_mode() -> int:
    """The mode of every output file: ``0o666 & ~umask``."""
    return 0o666 & ~current_umask()


def kind_of(mode: int) -> str:
    """A word for a non-regular file type (``st_mode``): 'directory', 'symbolic link', ..."""
    for test, word in ((stat.S_ISDIR, "a directory"), (stat.S_ISLNK, "a symbolic link"),
                       (stat.S_ISFIFO, "a FIFO (named pipe)"), (stat.S_ISSOCK, "a socket"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device")):
        if test(mode):
            return word
    return "not a regular file"


def check_replaceable(path: str | os.PathLike[str], replace: bool | None = None) -> None:
    """Raise :class:`OutputError` unless ``path`` may be written: it does not exist, or it is a
    regular file (not a symlink) and replacing is allowed (``replace``; default: the policy).

    The message for a non-regular file never suggests ``--force``: nothing makes it writable.
    """
    p = Path(path)
    if str(path).endswith(("/", os.sep)):
        raise OutputError(f"output {path} names a folder; give a file name")
    try:
        st = os.lstat(p)
    except FileNotFoundError:
        return
    except NotADirectoryError:
        raise OutputError(f"output {p}: a parent of it is not a folder") from None
    except OSError as e:
        raise OutputError(f"output {p}: cannot check it ({e.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise OutputError(f"output {p} is {kind_of(st.st_mode)}, not a regular file; refusing to "
                          f"write over it (choose another output name)")
    if not (replace_allowed() if replace is None else replace):
        raise OutputError(f"output {p} exists; pass --force to overwrite it")


def _commit(tmp: Path, target: Path) -> None:
    """Move the finished ``tmp`` onto ``target`` under the current policy."""
    if replace_allowed():
        check_replaceable(target, replace=True)  # it may have changed while we wrote
        os.replace(tmp, target)
        return
    try:
        os.link(tmp, target)  # fails with EEXIST if the name appeared meanwhile: exclusive
    except FileExistsError:
        raise OutputError(f"output {target} appeared while this command ran; not replacing it "
                          f"(pass --force to overwrite)") from None
    except OSError as e:
        if e.errno not in (errno.EPERM, errno.EOPNOTSUPP, errno.ENOTSUP, errno.EXDEV, errno.EMLINK,
                           errno.ENOSYS):
            raise
        # No hard links here (some FUSE/SMB mounts): reserve the name exclusively, then replace it.
        try:
            os.close(os.open(target, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
        except FileExistsError:
            raise OutputError(f"output {target} appeared while this command ran; not replacing it "
                              f"(pass --force to overwrite)") from None
        os.replace(tmp, target)
        return
    tmp.unlink()


def _make_partial_file(target: Path, suffix: str) -> Path:
    """Create the empty temporary ``.NAME.PID.XXXXXXXX.partial<suffix>`` beside ``target``
    (mode 0600 until committed), after removing stale ones of earlier killed writers."""
    try:
        target.parent.mkdir(parents=True, exist_ok=True)
        remove_stale_partial_files(target)
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.{os.getpid()}.", suffix=PARTIAL + suffix,
                                    dir=target.parent)
        os.close(fd)
    except OSError as e:
        raise _write_error(target, e) from None
    return Path(name)


def _write_error(target: Path, e: OSError) -> OutputWriteError:
    why = e.strerror or str(e)
    return OutputWriteError(f"cannot write {target}: {why}")


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; when the block ends without error it becomes
    ``path`` (see the module rules), otherwise it is removed and ``path`` is untouched.

    ``suffix`` defaults to the target's own, so libraries that choose a format by extension
    (``numpy.savez``, ``cv2.FileStorage``, ``cv2.VideoWriter``) see the right one.
    """
    target = Path(path)
    check_replaceable(path)
    tmp = _make_partial_file(target, target.suffix if suffix is None else suffix)
    try:
        try:
            yield tmp
        except OSError as e:
            if isinstance(e, OutputWriteError) or e.filename is None or Path(e.filename) != tmp:
                raise
            raise _write_error(target, e) from None
        try:
            if tmp.is_file():
                os.chmod(tmp, file_mode())  # mkstemp makes it private (0600)
            _commit(tmp, target)
        except OutputError:
            raise
        except OSError as e:
            raise _write_error(target, e) from None
    finally:
        with contextlib.suppress(OSError):
            if os.path.lexists(tmp):
                tmp.unlink()


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes | Iterable[bytes | memoryview]) -> None:
    """Write ``data`` to ``path`` atomically (rules above); flushed to disk before the rename.

    ``data`` is bytes, or an iterable of byte buffers written in order (which saves joining a
    large file in memory). An iterable's buffers are written on a writer thread while the
    next one is made (a file write releases the GIL), one write in flight at a time; an error
    while making one leaves no file behind."""
    target = Path(path)
    with atomic_path(target) as tmp:
        try:
            with open(tmp, "wb") as fh:
                if isinstance(data, bytes | bytearray | memoryview):
                    fh.write(data)
                else:
                    _write_in_order(fh, data)
                fh.flush()
                os.fsync(fh.fileno())
        except OSError as e:
            raise _write_error(target, e) from None


def _write_in_order(fh: BinaryIO, parts: Iterable[bytes | memoryview]) -> None:
    """Write ``parts`` to ``fh`` in order on one writer thread, each while the next is made.
    A generator of parts is closed when a write fails (its own threads stop at once).

    A part of :data:`SYNC_PART_BYTES` or more is flushed to disk (``fdatasync``) on the writer
    thread once written, while the next part is made, so the caller's final ``fsync`` has at
    most the small parts left to flush rather than the whole file (on this project's test
    machine: 0.2 s of wall time for a 110 MB file)."""
    from concurrent.futures import Future, ThreadPoolExecutor

    def write(part: bytes | memoryview) -> None:
        fh.write(part)
        if len(part) >= SYNC_PART_BYTES:
            fh.flush()
            _fdatasync(fh.fileno())

    try:
        with ThreadPoolExecutor(1) as ex:
            pending: Future[None] | None = None
            for part in parts:
                if pending is not None:
                    pending.result()
                pending = ex.submit(write, part)
            if pending is not None:
                pending.result()
    finally:
        close = getattr(parts, "close", None)
        if close is not None:
            close()


SYNC_PART_BYTES = 1 << 20
"""Streamed parts of this many bytes or more are synced as they are written
(:func:`_write_in_order`); smaller ones (a header line, a small file's one part) are left to the
final ``fsync``."""
_fdatasync = getattr(os, "fdatasync", os.fsync)
"""``os.fdatasync`` where the platform has it (not on macOS/Windows: ``os.fsync`` there)."""


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically (rules above)."""
    atomic_write_bytes(path, text.encode("utf-8"))


# --------------------------------------------------------------------------------------------
# Output folders (run, demo, import): staged in a hidden sibling, renamed when complete
# --------------------------------------------------------------------------------------------

def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _writer_pid(candidate: Path, out: Path) -> int | None:
    """The writer PID in ``candidate`` = ``.OUT.PID.XXXX.partial[suffix]`` (our own pattern for
    the output ``out``), or None when the name does not follow it exactly."""
    rest = candidate.name[len(out.name) + 2:]
    pid, _, rest = rest.partition(".")
    rand, _, rest = rest.partition(".")
    if not (candidate.name.startswith(f".{out.name}.") and pid.isdigit() and rand
            and ("." + rest).startswith(PARTIAL)):
        return None
    return int(pid)


def _stale(out: str | os.PathLike[str], want_dir: bool) -> list[Path]:
    p = Path(out)
    found = []
    try:
        siblings = list(p.parent.glob(f".{glob.escape(p.name)}.*{PARTIAL}*"))
    except OSError:
        return []
    for s in siblings:
        pid = _writer_pid(s, p)
        if pid is None or pid == os.getpid() or _pid_alive(pid):
            continue
        try:
            st = os.lstat(s)
        except OSError:
            continue
        if want_dir:
            ours = stat.S_ISDIR(st.st_mode) and s.name.endswith(PARTIAL)
        else:
            ours = stat.S_ISREG(st.st_mode) and st.st_mtime < _STARTED
        if ours:
            found.append(s)
    return sorted(found)


def stale_partials(out: str | os.PathLike[str]) -> list[Path]:
    """Staging folders ``.NAME.PID.XXXX.partial`` of ``out`` left by a process that no longer
    runs (killed with SIGKILL, or a power cut)."""
    return _stale(out, want_dir=True)


def stale_partial_files(out: str | os.PathLike[str]) -> list[Path]:
    """Temporary files ``.NAME.PID.XXXXXXXX.partial[suffix]`` of the output file ``out`` left by
    a killed writer: only names of exactly this pattern, only regular files (never a symlink,
    folder or device), only when that PID no longer runs and the file is older than this
    process. A user's own file cannot match by accident unless it imitates the pattern."""
    return _stale(out, want_dir=False)


def remove_stale_partial_files(out: str | os.PathLike[str]) -> list[Path]:
    """Remove (and return) :func:`stale_partial_files` of ``out``; one that cannot be removed
    is left (and not returned)."""
    gone = []
    for s in stale_partial_files(out):
        with contextlib.suppress(OSError):
            s.unlink()
            gone.append(s)
    return gone


def remove_stale_partials(out: str | os.PathLike[str]) -> list[Path]:
    """Remove (and return) the stale staging folders of ``out`` (see :func:`stale_partials`)."""
    gone = []
    for s in stale_partials(out):
        shutil.rmtree(s, ignore_errors=True)
        if not s.exists():
            gone.append(s)
    return gone


def make_staging_dir(out: str | os.PathLike[str]) -> Path:
    """Create the hidden staging sibling ``.NAME.PID.XXXX.partial`` of the folder ``out`` (mode
    ``0o777 & ~umask``); the PID lets a later run recognise it as stale."""
    p = Path(out)
    try:
        p.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{p.name}.{os.getpid()}.", suffix=PARTIAL, dir=p.parent))
        os.chmod(tmp, 0o777 & ~current_umask())
    except OSError as e:
        raise _write_error(p, e) from None
    return tmp


def commit_staging_dir(tmp: Path, out: str | os.PathLike[str], replace: bool) -> None:
    """Rename the complete staging folder ``tmp`` to ``out``. An existing ``out`` is replaced
    only if ``replace`` (and only if it is a real folder); otherwise a folder that appeared
    meanwhile makes this fail (``os.rename`` onto a non-empty folder does, and an empty one is
    checked first)."""
    p = Path(out)
    if os.path.lexists(p):
        st = os.lstat(p)
        if not stat.S_ISDIR(st.st_mode):
            raise OutputError(f"output {p} is {kind_of(st.st_mode)}, not a folder; not replacing it")
        if not replace and any(p.iterdir()):
            raise OutputError(f"output folder {p} appeared while this command ran; not replacing it")
        if replace:
            old = Path(tempfile.mkdtemp(prefix=f".{p.name}.", suffix=".old", dir=p.parent))
            os.replace(p, old / p.name)
            os.replace(tmp, p)
            shutil.rmtree(old, ignore_errors=True)
            return
    try:
        os.rename(tmp, p)
    except OSError as e:
        if e.errno in (errno.ENOTEMPTY, errno.EEXIST):
            raise OutputError(f"output folder {p} appeared while this command ran; not replacing it") \
                from None
        raise _write_error(p, e) from None


@contextlib.contextmanager
def staged_dir(out: str | os.PathLike[str], replace: bool) -> Iterator[Path]:
    """Yield a staging folder for ``out``; it becomes ``out`` when the block succeeds and is
    removed otherwise (also on Ctrl-C and, via the command line's handler, SIGTERM). Stale
    staging folders of earlier killed runs are removed first."""
    remove_stale_partials(out)
    tmp = make_staging_dir(out)
    try:
        yield tmp
        commit_staging_dir(tmp, out, replace)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def atomic_write_many(items: list[tuple[str | os.PathLike[str], bytes]]) -> None:
    """Write several files as one step: every temporary file is written first (a failure there
    leaves nothing), then each is renamed into place; if a rename fails, files this call created
    are removed again (an output that was replaced under ``--force`` stays replaced)."""
    with contextlib.ExitStack() as stack:
        staged: list[tuple[Path, Path]] = []
        for path, data in items:
            target = Path(path)
            check_replaceable(target)
            tmp = stack.enter_context(_staged_file(target))
            try:
                with open(tmp, "wb") as fh:
                    fh.write(data)
                    fh.flush()
                    os.fsync(fh.fileno())
                os.chmod(tmp, file_mode())
            except OSError as e:
                raise _write_error(target, e) from None
            staged.append((tmp, target))
        created: list[Path] = []
        try:
            for tmp, target in staged:
                existed = os.path.lexists(target)
                try:
                    _commit(tmp, target)
                except OutputError:
                    raise
                except OSError as e:
                    raise _write_error(target, e) from None
                if not existed:
                    created.append(target)
        except BaseException:
            for c in created:
                with contextlib.suppress(OSError):
                    c.unlink()
            raise


@contextlib.contextmanager
def _staged_file(target: Path) -> Iterator[Path]:
    """A temporary file beside ``target``, removed at the end if still there."""
    tmp = _make_partial_file(target, target.suffix)
    try:
        yield tmp
    finally:
        with contextlib.suppress(OSError):
            if os.path.lexists(tmp):
                tmp.unlink()


def not_regular_reason(path: str | os.PathLike[str]) -> str | None:
    """None if ``path`` is an existing regular file (symlinks followed); otherwise why it cannot be
    read as one ("no such file", "is a FIFO (named pipe)", "is a folder", ...). Readers refuse a
    FIFO (it would block forever) and devices (``/dev/zero`` never ends) before opening them."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return "no such file"
    except NotADirectoryError:
        return "no such file (a parent is not a folder)"
    except OSError as e:
        return f"cannot read it ({e.strerror})"
    if stat.S_ISREG(st.st_mode):
        return None
    return "is a folder" if stat.S_ISDIR(st.st_mode) else f"is {kind_of(st.st_mode)}"
