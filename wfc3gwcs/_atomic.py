"""One atomic file writer for every file wfc3gwcs writes (ASDF files, FITS write-back).

:func:`atomic_write` writes to a hidden temporary file next to the target
(``.NAME.pid<PID>.XXXX.part``), flushes and fsyncs it, moves it into place and fsyncs the
directory, so the target is either the old file or the complete new one, never a partial
file, even after a power cut. A failure (an exception, ``KeyboardInterrupt``) removes the
temporary file. A writer killed outright (SIGKILL, power cut) cannot clean up; its
temporary file names its process id, and the next write to the same target removes the
temporary files of processes that no longer run.

Without ``overwrite`` the new file is hard-linked into place, which fails if the target
appeared meanwhile and so never clobbers another writer's file. On a filesystem without
hard links (some network, FAT and FUSE filesystems) the name is reserved instead with an
exclusive create (``O_CREAT | O_EXCL``) and the complete file then moved over the
reservation.
"""

from __future__ import annotations

import contextlib
import errno
import logging
import os
import re
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

__all__ = ["atomic_write", "remove_stale_parts"]

log = logging.getLogger(__name__)

#: ``errno`` values of ``os.link`` meaning "this filesystem has no hard links".
_NO_HARD_LINKS = frozenset(
    getattr(errno, name) for name in ("EPERM", "ENOTSUP", "EOPNOTSUPP", "ENOSYS", "EXDEV",
                                      "EMLINK", "EACCES") if hasattr(errno, name))


def _part_prefix(path: Path) -> str:
    return f".{path.name}.pid"


def _running(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):  # exists but not ours, or cannot tell: keep it
        return True
    return True


def remove_stale_parts(path: str | os.PathLike[str]) -> list[Path]:
    """Remove the temporary files left next to ``path`` by killed writers; return them.

    Only files named ``.NAME.pid<PID>.*.part`` whose process ``PID`` no longer runs on this
    machine are removed; a write in progress in another process is left alone.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    pattern = re.compile(re.escape(_part_prefix(path)) + r"(\d+)\..*\.part\Z")
    removed = []
    try:
        names = os.listdir(directory)
    except OSError:
        return removed
    for name in names:
        match = pattern.match(name)
        if match and not _running(int(match.group(1))):
            with contextlib.suppress(FileNotFoundError):
                (directory / name).unlink()
                removed.append(directory / name)
    if removed:
        log.warning("removed %d temporary file(s) left by an interrupted write of %s: %s",
                    len(removed), path, ", ".join(p.name for p in removed))
    return removed


def _fsync_directory(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # e.g. Windows: directories cannot be opened
        return
    try:
        with contextlib.suppress(OSError):
            os.fsync(fd)
    finally:
        os.close(fd)


def _exists_error(path: Path, hint: str) -> FileExistsError:
    return FileExistsError(f"{path} exists; {hint} to replace it")


def atomic_write(path: str | os.PathLike[str], write: Callable[[BinaryIO], object], *,
                 overwrite: bool = False, hint: str = "pass overwrite=True") -> Path:
    """Write a file atomically: ``write(stream)`` fills a temporary file moved into place.

    Parameters
    ----------
    path : str or path-like
        Target file; its directory must exist.
    write : callable
        Called with a binary stream open for writing; writes the whole content.
    overwrite : bool
        Replace an existing file (default False: raise ``FileExistsError``).
    hint : str
        How the caller's user asks to overwrite, for the error message (e.g.
        ``"pass --overwrite"`` on the command line).

    Returns
    -------
    pathlib.Path
        ``path``.

    Raises
    ------
    FileExistsError
        If ``path`` exists and ``overwrite`` is False; nothing is written.
    """
    path = Path(path)
    if path.exists() and not overwrite:
        raise _exists_error(path, hint)
    directory = path.parent if str(path.parent) else Path(".")
    remove_stale_parts(path)
    fd, tmp_name = tempfile.mkstemp(prefix=f"{_part_prefix(path)}{os.getpid()}.",
                                    suffix=".part", dir=directory)
    tmp = Path(tmp_name)
    reserved = False
    try:
        with os.fdopen(fd, "wb") as stream:
            write(stream)
            stream.flush()
            os.fsync(stream.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        if overwrite:
            os.replace(tmp, path)
        else:
            try:
                os.link(tmp, path)  # fails if path appeared meanwhile: never clobbers
            except FileExistsError:
                raise _exists_error(path, hint) from None
            except OSError as exc:
                if exc.errno not in _NO_HARD_LINKS:
                    raise
                # No hard links here: reserve the name exclusively, then move over it.
                try:
                    os.close(os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600))
                except FileExistsError:
                    raise _exists_error(path, hint) from None
                reserved = True
                os.replace(tmp, path)
                reserved = False
            else:
                tmp.unlink()
        _fsync_directory(directory)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if reserved:
            with contextlib.suppress(FileNotFoundError):
                path.unlink()
        raise
    return path
