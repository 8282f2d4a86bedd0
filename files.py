"""Files the user names: inputs read within bounds, outputs replaced atomically.

Every input file (a domain and what it includes, an RDDL domain or
instance, observations, the IR's JSON, a robot file) is read by
:func:`read_input`: a FIFO, a device (``/dev/zero``), a directory or a
socket is refused before anything blocks or streams, and a file larger
than :data:`MAX_INPUT_BYTES` is a :class:`~symbio.errors.LimitError` naming
the file and the cap. The refusals are :class:`NotAFile`, an ``OSError``,
so each caller's ``except OSError`` turns them into its own message
(``cannot read PATH: ...`` on the command line, a located error at an
``include``).

Outputs (``compile -o``) go through :func:`write_atomic`: a temporary
file next to the target, renamed over it, so a reader sees the old file or
the new one; only a regular file (or nothing) is replaced; a signal
removes the temporary file (:mod:`symbio.interrupts`), and one left by a
``SIGKILL`` is removed by the next write to the same target.
"""

from __future__ import annotations

import errno
import os
import secrets
import stat
import time

from . import interrupts
from .errors import LimitError, Location, UsageError

MAX_INPUT_BYTES = 64 << 20  # 64 MiB: far above any domain or observation file, far below what parsing it would take
STALE_AFTER = 10.0          # seconds without a write after which a dead writer's temporary file is removed
_TMP_PREFIX, _TMP_SUFFIX = ".symbio-", ".tmp"


class NotAFile(OSError):
    """An input path that is not a regular file (a FIFO, a device, a directory, a socket)."""


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link")):
        if test(mode):
            return name
    return "not a regular file"


def _size(n: int) -> str:
    for unit in ("bytes", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n} {unit}" if unit == "bytes" else f"{n:.1f} {unit}".replace(".0 ", " ")
        n /= 1024
    return str(n)


def read_input(path: str, limit: int = MAX_INPUT_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them.

    Anything but a regular file is refused before it is opened, and checked
    again on the descriptor (opened without blocking, so a FIFO swapped in
    meanwhile cannot hang the read). Raises :class:`NotAFile` (an
    ``OSError``) for anything but a regular file, ``OSError`` when it cannot
    be opened, and :class:`~symbio.errors.LimitError` past ``limit``.
    """
    fd, st = _open_regular(path)
    try:
        if st.st_size > limit:
            raise _too_big(path, st.st_size, limit)
        chunks, total = [], 0
        while True:  # the file may grow while it is read: stop one byte past the cap
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise _too_big(path, total, limit)
        return b"".join(chunks)
    finally:
        os.close(fd)


def read_head(path: str, n: int = 4096) -> bytes:
    """The first ``n`` bytes of the regular file ``path`` (to recognise its language)."""
    fd, _ = _open_regular(path)
    try:
        return os.read(fd, n)
    finally:
        os.close(fd)


def _open_regular(path: str) -> tuple[int, os.stat_result]:
    _refuse_unless_regular(path, os.stat(path))  # a device is never opened: opening some has effects
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    try:
        st = os.fstat(fd)
        _refuse_unless_regular(path, st)
    except BaseException:
        os.close(fd)
        raise
    return fd, st


def _refuse_unless_regular(path: str, st: os.stat_result) -> None:
    if not stat.S_ISREG(st.st_mode):
        raise NotAFile(errno.EINVAL, f"it is {_kind(st.st_mode)}, not a regular file", path)


def _too_big(path: str, size: int, limit: int) -> LimitError:
    shown = f" (it has {_size(size)})" if size > limit + 1 else ""  # limit + 1: read past the cap, size unknown
    return LimitError(f"the file is larger than the {_size(limit)} an input file may have{shown}", Location(path))


# --- output --------------------------------------------------------------------------------------


def check_output(path: str, flag: str = "-o") -> None:
    """Refuse an output path that names nothing, or something other than a regular file."""
    if not path:
        raise UsageError(f"{flag} needs a file name (got an empty one)")
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise UsageError(f"cannot write {path}: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise UsageError(f"cannot write {path}: it is {_kind(st.st_mode)}; {flag} replaces only a regular file")


def write_atomic(path: str, text: str, flag: str = "-o") -> None:
    """Write ``text`` to ``path`` all at once: a reader sees the old file or the new one.

    ``path`` must be a regular file or not exist (:func:`check_output`). A
    full disk or a file size limit is a :class:`~symbio.errors.LimitError`
    (exit 7), any other failure to write a :class:`~symbio.errors.UsageError`
    (exit 2), both naming ``path``; the temporary file never stays behind.
    """
    check_output(path, flag)
    directory = os.path.dirname(os.path.abspath(path))
    name = os.path.basename(path)
    remove_stale_temps(directory, name)
    tmp = os.path.join(directory, f"{_TMP_PREFIX}{name[:160]}.{os.getpid()}.{secrets.token_hex(4)}{_TMP_SUFFIX}")
    data = text.encode("utf-8")
    with interrupts.temp_file(tmp):  # registered before it exists: a signal between creating and renaming removes it
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0), 0o600)
        except OSError as exc:
            raise _write_error(path, exc) from None
        try:
            try:
                os.fchmod(fd, _file_mode(path))  # what open() would give: the old file's mode, or 0666 & ~umask
                view = memoryview(data)
                while view:
                    view = view[os.write(fd, view):]
                os.fsync(fd)  # the data on disk before the rename makes it the file
            finally:
                os.close(fd)
            check_output(path, flag)  # still a regular file (or nothing) at the moment it is replaced
            os.replace(tmp, path)
        except BaseException as exc:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            if isinstance(exc, OSError):
                raise _write_error(path, exc) from None
            raise


def _write_error(path: str, exc: OSError):
    message = f"cannot write {path}: {exc.strerror or exc}"
    if exc.errno in (errno.ENOSPC, errno.EDQUOT, errno.EFBIG):
        return LimitError(message)
    return UsageError(message)


def _file_mode(path: str) -> int:
    """The existing file's permissions, or a new file's under the umask."""
    try:
        return stat.S_IMODE(os.stat(path).st_mode)
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        return 0o666 & ~umask


def remove_stale_temps(directory: str, name: str) -> list[str]:
    """Remove temporary files of writes to ``directory/name`` whose writer is gone; the removed paths.

    A temporary file's name carries its writer's pid; it is stale when no
    such process exists and it has not been written for :data:`STALE_AFTER`
    seconds (a process in another pid namespace, sharing the directory,
    looks gone but is still writing). Files of older symbio versions
    (``.symbio-XXXXXXXX.tmp``, no pid) are removed after an hour.
    """
    removed = []
    try:
        entries = os.listdir(directory)
    except OSError:
        return removed
    now = time.time()
    mine = name[:160]
    for entry in entries:
        if not (entry.startswith(_TMP_PREFIX) and entry.endswith(_TMP_SUFFIX)):
            continue
        middle = entry[len(_TMP_PREFIX):-len(_TMP_SUFFIX)]
        parts = middle.rsplit(".", 2)  # name, writer's pid, random token
        if len(parts) == 3 and parts[0] == mine and parts[1].isdigit():
            if _alive(int(parts[1])):
                continue
            age = STALE_AFTER
        elif len(middle) == 8 and all(c.isalnum() or c == "_" for c in middle):  # tempfile.mkstemp's names
            age = 3600.0
        else:
            continue
        full = os.path.join(directory, entry)
        try:
            st = os.lstat(full)
            if stat.S_ISREG(st.st_mode) and now - st.st_mtime > age:
                os.unlink(full)
                removed.append(full)
        except OSError:
            pass
    return removed


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError, OSError):
        return True  # another user's process (or a pid we cannot ask about): not ours to judge
    return True
