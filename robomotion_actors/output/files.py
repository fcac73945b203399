"""Writing result files atomically: nothing already written is lost, and no
half-written file ever stands under the final name; and never over anything but a
regular file (a device such as ``/dev/null``, a directory or a pipe is refused: a
rename would replace it, and this may run as root)."""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path


def file_kind(mode: int) -> str:
    """What a file of ``st_mode`` is, in words (``a device``, ``a directory``, ...)."""
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a named pipe"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "a regular file" if stat.S_ISREG(mode) else "not a regular file"


def refuse_special_file(path: str | os.PathLike[str]) -> None:
    """Raise ``OSError`` if ``path`` exists and is not a regular file."""
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return  # missing (it will be created), or unreadable metadata: opening says why
    if not stat.S_ISREG(mode):
        raise OSError(0, f"is {file_kind(mode)}, not a regular file", os.fspath(path))


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary path beside ``path``; renamed to ``path`` if the block succeeds.
    A symbolic link is followed (the file it names is replaced, not the link);
    ``OSError`` if ``path`` is there and is not a regular file."""
    path = Path(os.path.realpath(path))
    refuse_special_file(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes the file private; results are not
        os.replace(tmp, path)
    except BaseException:
        try:
            os.remove(tmp)
        except FileNotFoundError:
            pass
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask
