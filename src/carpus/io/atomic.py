"""Atomic file writes: a destination is either replaced whole or left untouched.

Data is written to a temporary file ``.<name>.<random>.tmp`` in the destination's
folder, which is then :func:`os.replace`-d onto the destination (atomic on POSIX
and Windows when both are on the same file system). Every :class:`OSError` is
turned into a :class:`~carpus.errors.CarpusError` naming the file.
"""

from __future__ import annotations

import os
import secrets
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from carpus.errors import CarpusError

__all__ = ["atomic_path", "atomic_write_text", "atomic_write_bytes", "ensure_writable_dir"]

StrPath = str | os.PathLike[str]


def _reason(exc: OSError) -> str:
    return exc.strerror or str(exc)


def _write_error(path: Path, exc: OSError) -> CarpusError:
    return CarpusError(f"cannot write {path}: {_reason(exc)}")


def _create_exclusive(path: Path) -> None:
    """Create an empty file at ``path``; fail if it exists. Honours the umask."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    os.close(fd)


def _remove_quietly(path: Path) -> None:
    try:
        os.unlink(path)
    except OSError:
        pass


@contextmanager
def atomic_path(path: StrPath) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success.

    The temporary file already exists (empty) when yielded. If the body raises,
    the temporary file is deleted and the exception re-raised (an
    :class:`OSError` becomes a :class:`~carpus.errors.CarpusError` naming
    ``path``); the destination is never left partially written.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its folder must exist.

    Yields
    ------
    pathlib.Path
        Temporary file ``.<name>.<random>.tmp`` in the same folder.
    """
    target = Path(path)
    tmp = target.with_name(f".{target.name}.{secrets.token_hex(6)}.tmp")
    try:
        _create_exclusive(tmp)
    except OSError as exc:
        raise _write_error(target, exc) from exc
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException as exc:
        _remove_quietly(tmp)
        if isinstance(exc, OSError):
            raise _write_error(target, exc) from exc
        raise


def atomic_write_bytes(path: StrPath, data: bytes) -> Path:
    """Atomically replace the file ``path`` with ``data``; return ``Path(path)``."""
    target = Path(path)
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return target


def atomic_write_text(path: StrPath, text: str, *, encoding: str = "utf-8") -> Path:
    """Atomically replace the file ``path`` with ``text`` (no newline translation)."""
    return atomic_write_bytes(path, text.encode(encoding))


def ensure_writable_dir(path: StrPath) -> Path:
    """Create the folder ``path`` (and its parents) and check that it is writable.

    Writability is checked by creating and deleting a probe file.

    Raises
    ------
    CarpusError
        ``"cannot write to folder <path>: <reason>"``.
    """
    folder = Path(path)
    if folder.exists() and not folder.is_dir():
        raise CarpusError(f"cannot write to folder {path}: it exists and is not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / f".carpus-probe.{secrets.token_hex(6)}.tmp"
        _create_exclusive(probe)
        os.unlink(probe)
    except OSError as exc:
        raise CarpusError(f"cannot write to folder {path}: {_reason(exc)}") from exc
    return folder
