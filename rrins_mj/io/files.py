"""Writing result files so that a crash, a full disk or a second writer never leaves a
truncated file: everything goes to a unique temporary name in the target's directory and is
renamed over the target only once complete (``os.replace`` is atomic on POSIX and Windows).
The file gets the mode any other new file would get (``0o666`` less the process's umask), or
keeps the mode of the file it replaces.
"""

from __future__ import annotations

import contextlib
import os
import stat
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import TypeAlias

from rrins_mj.core.exceptions import ConfigurationError

__all__ = [
    "PathArg", "atomic_path", "write_text_atomic", "write_bytes_atomic", "output_dir",
    "output_file",
]

#: What a function taking a file or directory name accepts: a string or a path-like object.
PathArg: TypeAlias = str | os.PathLike[str]


@contextlib.contextmanager
def atomic_path(path: PathArg, *, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; rename it to ``path`` if the block succeeds.

    Parameters
    ----------
    path : path-like
        The final file.
    suffix : str, optional
        Suffix of the temporary name (default: the target's own suffix, so that writers
        that choose a format by the name, such as ``savefig`` or ``np.savez``, still do).

    Raises
    ------
    ConfigurationError
        When the directory cannot be written (the message names it and the reason).
    """
    target = Path(path)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        fd, name = tempfile.mkstemp(prefix=f".{target.name}.",
                                    suffix=target.suffix if suffix is None else suffix,
                                    dir=parent)
    except OSError as exc:
        raise ConfigurationError(f"cannot write {target}: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        os.chmod(tmp, _file_mode(target))
        os.replace(tmp, target)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise ConfigurationError(f"cannot write {target}: {exc.strerror or exc}") from None
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _file_mode(target: Path) -> int:
    """The mode ``open(target, "w")`` would leave: the existing file's, else 0o666 less the
    umask (a temporary file is created 0o600 whatever the umask)."""
    try:
        return stat.S_IMODE(target.stat().st_mode)
    except OSError:
        pass
    umask = os.umask(0o022)      # reading the umask means setting it; put it back at once
    os.umask(umask)
    return 0o666 & ~umask


def write_text_atomic(path: PathArg, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    target = Path(path)
    with atomic_path(target) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return target


def write_bytes_atomic(path: PathArg, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    target = Path(path)
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return target


def output_dir(path: PathArg, *, option: str = "--out") -> Path:
    """Create (if needed) and check an output directory; returns it.

    Raises
    ------
    ConfigurationError
        One line naming ``option``: the path is a file, a parent is a file, it cannot be
        created or it is not writable (permissions, a read-only file system).
    """
    if not str(path).strip():
        raise ConfigurationError(f"{option} needs a directory name")
    directory = Path(path)
    if directory.exists() and not directory.is_dir():
        raise ConfigurationError(f"{option} {directory}: exists and is not a directory; give a "
                                 "directory (it is created if needed)")
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):
        raise ConfigurationError(f"{option} {directory}: a parent of it is a file, not a "
                                 "directory") from None
    except OSError as exc:
        raise ConfigurationError(f"{option} {directory}: cannot create it "
                                 f"({exc.strerror or exc})") from None
    _check_writable(directory, option)
    return directory


def output_file(path: PathArg, *, option: str) -> Path:
    """Check an output file's path (not a directory; its directory creatable and writable)."""
    if not str(path).strip():
        raise ConfigurationError(f"{option} needs a file name")
    file = Path(path)
    if file.is_dir():
        raise ConfigurationError(f"{option} {file}: is a directory; give a file name")
    parent = file.parent if str(file.parent) else Path(".")
    output_dir(parent, option=option)
    return file


def _check_writable(path: Path, option: str) -> None:
    try:
        fd, probe = tempfile.mkstemp(prefix=".write-test.", dir=path)
    except OSError as exc:
        raise ConfigurationError(f"{option} {path}: cannot write there "
                                 f"({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)
