"""Atomic file replacement, with the temporary-file and permission rules of the results folder.

A file is written to ``.<name>.<pid>@<host>.<token>.tmp`` in its destination folder,
flushed, given the mode ``0o666 & ~umask`` (what a plain ``open`` would give), then moved
over the destination with :func:`os.replace`; the folder is fsynced so the rename
survives a crash. An exception (or a kill) mid-write leaves any previous file untouched.

Stale temporary files: at each write into a folder, ``.*.tmp`` files there whose writer is
gone are removed. A name carrying this host and a pid is stale when that pid is not alive;
any other temporary name (another host, or an old ``mkstemp`` name without a pid) is stale
once its mtime is more than :data:`STALE_TMP_AGE_S` old.
"""

from __future__ import annotations

import contextlib
import errno
import os
import re
import secrets
import socket
import time
from collections.abc import Iterator
from pathlib import Path

from rlspaace.store.errors import ResultFileError

STALE_TMP_AGE_S = 600.0
_TMP_RE = re.compile(r"^\..+\.(?P<pid>\d+)@(?P<host>[A-Za-z0-9_-]+)\.[0-9a-f]+\.tmp$")
_LEGACY_TMP_RE = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.tmp$")  # tempfile.mkstemp names of earlier versions


#: errno -> the reason a write failed, in the words of every refusal
_WRITE_REASONS = {
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is exceeded",
    errno.EFBIG: "the file is too large for this file system",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied (a read-only folder or file?)",
    errno.EPERM: "not permitted (an immutable folder or file?)",
    errno.ENOTDIR: "a part of the path is a file, not a folder",
    errno.EEXIST: "a part of the path is a file, not a folder",
    errno.EISDIR: "it is a directory, but a file is to be written there",
    errno.ENOENT: "a folder on the path does not exist",
    errno.ENAMETOOLONG: "the name is too long",
    errno.EIO: "an input/output error of the disk",
}
#: errors that mean the location cannot take the data (converted even inside a writer's block)
_WRITE_ERRNOS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG, errno.EROFS, errno.EIO)


def os_errno(exc: OSError) -> int | None:
    """The errno of an OSError, also when h5py gives it only in its message ("errno = 28")."""
    if exc.errno is not None:
        return exc.errno
    m = re.search(r"errno = (\d+)", str(exc))
    return int(m.group(1)) if m else None


def write_reason(exc: OSError) -> str:
    """Plain words for why a write failed."""
    code = os_errno(exc)
    words = _WRITE_REASONS.get(code) if code is not None else None
    detail = exc.strerror or (os.strerror(code) if code is not None else str(exc))
    return f"{words} ({detail})" if words else detail


def write_refusal(path: str | Path, exc: OSError) -> ResultFileError:
    """The one refusal of the write layer: names the path and the reason (exit 2)."""
    return ResultFileError(
        path,
        f"cannot be written: {write_reason(exc)}",
        "choose another location or free the disk, then run the command again",
    )


def make_folder(folder: str | Path) -> Path:
    """Create ``folder`` (and its parents) or refuse naming it and the reason."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ResultFileError(
            folder,
            "cannot be made a folder for results: a file of that name is in the way",
            "choose another location or move that file",
        ) from None
    except OSError as exc:
        raise ResultFileError(folder, f"cannot be made a folder for results: {write_reason(exc)}") from None
    if not folder.is_dir():
        raise ResultFileError(folder, "cannot be made a folder for results: a file of that name is in the way")
    return folder


def host_tag() -> str:
    """This host's name reduced to [A-Za-z0-9_-] (it is part of file names)."""
    return re.sub(r"[^A-Za-z0-9_-]", "-", socket.gethostname() or "localhost")[:64]


def pid_alive(pid: int) -> bool:
    """True if a process with this pid exists on this host (signal 0 probes without sending)."""
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # exists, owned by someone else
        return True
    return True


def current_umask() -> int:
    """The process umask (Linux: read from /proc so the umask is never changed, even briefly)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _tmp_is_stale(p: Path, now_s: float) -> bool:
    m = _TMP_RE.match(p.name)
    if m and m["host"] == host_tag():
        return not pid_alive(int(m["pid"]))
    if m or _LEGACY_TMP_RE.match(p.name):
        try:
            return now_s - p.stat().st_mtime > STALE_TMP_AGE_S
        except FileNotFoundError:
            return False
    return False


def remove_stale_tmp(folder: str | Path) -> list[Path]:
    """Remove the stale ``.*.tmp`` files of ``folder`` (rule: module docstring); returns them."""
    removed = []
    now_s = time.time()
    try:
        entries = list(Path(folder).iterdir())
    except (FileNotFoundError, NotADirectoryError):
        return removed
    for p in entries:
        if p.name.startswith(".") and p.name.endswith(".tmp") and p.is_file() and _tmp_is_stale(p, now_s):
            with contextlib.suppress(FileNotFoundError):
                p.unlink()
                removed.append(p)
    return removed


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):  # not every file system lets a directory be opened
        fd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _new_tmp(dest: Path) -> Path:
    """Create the empty temporary file (O_EXCL; mode 0o666 filtered by the umask)."""
    while True:
        tmp = dest.parent / f".{dest.name}.{os.getpid()}@{host_tag()}.{secrets.token_hex(4)}.tmp"
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on normal exit move it over ``path``.

    The store's own steps (folder, temporary file, rename) raise ResultFileError on an
    OSError; errors of the caller's block pass through unchanged.
    """
    dest = Path(path)
    make_folder(dest.parent)
    if dest.is_dir():
        raise ResultFileError(
            dest, "is a directory, but a file is to be written there", "move or remove that directory"
        )
    try:
        remove_stale_tmp(dest.parent)
        tmp = _new_tmp(dest)
    except OSError as exc:
        raise write_refusal(dest, exc) from None
    try:
        try:
            yield tmp
        except OSError as exc:
            if os_errno(exc) in _WRITE_ERRNOS:  # the disk filled (or failed) under the writer
                raise write_refusal(dest, exc) from None
            raise
        try:
            fd = os.open(tmp, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
            # writers that recreate the file (h5py, savefig) keep the mode; set it again anyway
            os.chmod(tmp, 0o666 & ~current_umask())
            os.replace(tmp, dest)
        except OSError as exc:
            raise write_refusal(dest, exc) from None
        _fsync_dir(dest.parent)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (the write layer's refusals: :func:`atomic_path`)."""
    with atomic_path(path) as tmp:
        fd = os.open(tmp, os.O_WRONLY | os.O_TRUNC)
        try:
            view = memoryview(data)
            while view:
                view = view[os.write(fd, view) :]
        finally:
            os.close(fd)
    return Path(path)


def write_text(path: str | Path, text: str) -> Path:
    """Write ``text`` as UTF-8 (never the locale's encoding) to ``path`` atomically."""
    return write_bytes(path, text.encode("utf-8"))
