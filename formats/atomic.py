"""Atomic, durable file output, for every writer: write beside the target, fsync it, rename
it over the target, fsync the folder.

One function does it for every file mocap writes (formats, previews, calibrations,
take manifests): the temporary file gets the user's umask like any new file,
is removed on any failure, and replaces an existing target only when asked.
A failed write (a full disk, a read-only folder) raises ``FormatError`` naming
the target, never the temporary file.
"""

from __future__ import annotations

import contextlib
import errno
import glob
import os
import sys
import tempfile
from pathlib import Path

from formats.errors import FormatError


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _failure(path: Path, e: OSError) -> FormatError:
    if e.errno == errno.ENOSPC or e.errno == errno.EDQUOT:
        return FormatError(path, "the disk is full; nothing was written")
    if e.errno in (errno.EACCES, errno.EPERM, errno.EROFS):
        return FormatError(path, f"cannot write here ({os.strerror(e.errno)}); nothing was written")
    return FormatError(path, f"{e.strerror or e}; nothing was written")


@contextlib.contextmanager
def quiet_native_output(fds=(2,)):
    """Keep what native libraries (pxr, OpenCV, FFmpeg) print on the process's stderr (and
    the other file descriptors ``fds``) off the terminal; yields a function returning what
    they printed, for an error message."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(fd) for fd in fds]
    except OSError:  # nothing to protect
        yield lambda: ""
        return
    with tempfile.TemporaryFile() as sink:
        for fd in fds:
            os.dup2(sink.fileno(), fd)
        try:
            yield lambda: (sink.seek(0), sink.read(4000).decode("utf-8", "replace"))[1]
        finally:
            for fd, copy in zip(fds, saved):
                os.dup2(copy, fd)
                os.close(copy)


def partial_files(path) -> list[Path]:
    """Temporary files ``atomic_path`` left beside ``path`` when its process was killed
    (SIGKILL, power loss) before it could remove them."""
    path = Path(path)
    return sorted(path.parent.glob(f".{glob.escape(path.name)}.*.part*"))


def _sync(path, folder: bool = False) -> None:
    """fsync a file (whoever wrote it: our code, pxr, OpenCV) or a folder's entries."""
    fd = os.open(path, os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if folder else 0))
    try:
        os.fsync(fd)
    except OSError as e:
        if not folder or e.errno not in (errno.EINVAL, errno.ENOTSUP, errno.EBADF):
            raise  # some filesystems cannot sync a folder: the rename is then as durable as they allow
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path, suffix: str | None = None, replace: bool = True):
    """Yield a temporary path in the target's directory; on success it becomes ``path``,
    on any failure it is removed and ``path`` is untouched.

    ``suffix`` defaults to the target's own extension, for writers that choose
    their encoding by extension. ``replace=False`` refuses an existing target
    (checked again at the rename, so a file that appears meanwhile is kept).
    """
    path = Path(path)
    suffix = path.suffix if suffix is None else suffix
    if not replace and path.exists():
        raise FormatError(path, "exists; pass --force to replace it")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=f".part{suffix}", dir=path.parent or ".")
    except OSError as e:
        raise _failure(path, e) from None
    os.close(fd)
    os.chmod(tmp, 0o666 & ~_umask())
    try:
        yield Path(tmp)
        _sync(tmp)  # the bytes are on disk before the name points at them
        if replace:
            os.replace(tmp, path)
        else:
            os.link(tmp, path)  # fails if the target appeared meanwhile
            os.unlink(tmp)
        _sync(path.parent or ".", folder=True)  # and so is the new name
    except BaseException as e:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        if isinstance(e, FileExistsError):
            raise FormatError(path, "exists; pass --force to replace it") from None
        if isinstance(e, OSError):
            raise _failure(path, e) from None
        raise


@contextlib.contextmanager
def atomic_open(path, mode: str = "w", replace: bool = True, **kwargs):
    """Open a temporary file beside ``path`` for writing; see ``atomic_path``."""
    with atomic_path(path, replace=replace) as tmp:
        with open(tmp, mode, **kwargs) as fh:
            yield fh
