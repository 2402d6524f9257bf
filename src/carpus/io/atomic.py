"""Atomic file writes and atomic output folders: replaced whole or left untouched.

Files
    Data is written to a temporary file ``.<name>.<pid>.<random>.tmp`` in the
    destination's folder, which is then :func:`os.replace`-d onto the destination
    (atomic on POSIX and Windows when both are on the same file system). A writer
    killed mid-write leaves its temporary file; the next write of the same
    destination removes the temporaries whose process is no longer alive
    (:func:`stale_temporaries` lists them).

Output folders (:func:`output_folder`)
    A command's whole output set is written into a staging folder
    ``.<name>.carpus-new-<pid>-<random>.tmp`` beside ``-o DIR`` and moved into place
    at the end, so a reader sees either the previous complete ``DIR``, or the new
    complete one, never a mix of two runs. The rule for an existing ``DIR``:

    * it is **replaced whole**. The files in it that the command writes (its
      ``owns`` patterns, e.g. ``*summary.json``) are the previous run's and go with
      it; any other plain file in it (the user's own, e.g. the motion file the run
      read) is carried over into the new folder (hard link, else copy);
    * it is **refused** (:class:`~carpus.errors.CarpusError`, nothing touched) when
      it holds a sub-folder, or is the working folder or one of its parents: such a
      folder is not a command's output folder, and replacing it could lose data;
    * on Linux the swap is one ``renameat2(RENAME_EXCHANGE)`` call, so ``DIR`` never
      disappears; elsewhere (or on a file system without it) the old folder is first
      renamed aside to ``.<name>.carpus-old-<pid>-<random>.tmp``, leaving a short
      moment with no ``DIR``.

    A crash (SIGKILL, power loss) leaves the old ``DIR`` complete, or (rename-aside
    only, between its two renames) no ``DIR``, plus a staging folder whose name says
    it is stale; the next :func:`output_folder` beside the same ``DIR`` removes the
    staging and aside folders whose process is no longer alive.

Output files (:func:`output_files`)
    A set of files at paths of the user's choosing (``-o curves.csv`` and the PNG
    beside it), which may share a folder with anything, is written the same way, one
    staging folder ``.<name>.carpus-new-<pid>-<random>.tmp`` beside each file; the
    files are moved into place, one :func:`os.replace` each, only once all of them
    are written. A failure or a kill while writing leaves the previous set; only a
    kill between the final renames (microseconds apart) can leave a mix.

Every :class:`OSError` is turned into a :class:`~carpus.errors.CarpusError` naming the
file or folder.
"""

from __future__ import annotations

import ctypes
import fnmatch
import os
import re
import secrets
import shutil
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path

from carpus._types import StrPath
from carpus.errors import CarpusError

__all__ = [
    "atomic_path",
    "atomic_write_bytes",
    "atomic_write_text",
    "check_output_folder",
    "ensure_writable_dir",
    "output_files",
    "output_folder",
    "stale_temporaries",
]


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


_FILE_TEMP_RE = re.compile(r"\.(?P<name>.+)\.(?P<pid>[0-9]+)\.[0-9a-f]{12}\.tmp")


def _stale_file_temporaries(target: Path) -> list[Path]:
    """Temporary files of :func:`atomic_path` for ``target`` whose writer is dead."""
    out = []
    prefix = f".{target.name}."
    try:
        with os.scandir(target.parent if str(target.parent) else ".") as entries:
            for entry in entries:
                if not entry.name.startswith(prefix):
                    continue
                m = _FILE_TEMP_RE.fullmatch(entry.name)
                if m and m["name"] == target.name and not _pid_alive(int(m["pid"])):
                    out.append(target.with_name(entry.name))
    except OSError:
        return []
    return sorted(out)


@contextmanager
def atomic_path(path: StrPath) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` on success.

    The temporary file already exists (empty) when yielded. If the body raises,
    the temporary file is deleted and the exception re-raised (an
    :class:`OSError` becomes a :class:`~carpus.errors.CarpusError` naming
    ``path``); the destination is never left partially written. Temporary files of
    ``path`` left by writers that were killed (their process is gone) are removed on
    entry.

    Parameters
    ----------
    path : str or os.PathLike
        Destination file. Its folder must exist.

    Yields
    ------
    pathlib.Path
        Temporary file ``.<name>.<pid>.<random>.tmp`` in the same folder.
    """
    target = Path(path)
    for stale in _stale_file_temporaries(target):
        _remove_quietly(stale)
    tmp = target.with_name(f".{target.name}.{os.getpid()}.{secrets.token_hex(6)}.tmp")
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


# ---------------------------------------------------------------------------------------
# Atomic output folders

_TEMP_RE = re.compile(r"\.(?P<name>.+)\.carpus-(?P<kind>new|old)-(?P<pid>[0-9]+)-[0-9a-f]{12}\.tmp")
_RENAME_EXCHANGE = 2  # linux/fs.h


def _temp_name(target: Path, kind: str) -> Path:
    return target.with_name(f".{target.name}.carpus-{kind}-{os.getpid()}-{secrets.token_hex(6)}.tmp")


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # another user's live process
    except OSError:
        return False
    return True


def stale_temporaries(path: StrPath) -> list[Path]:
    """The temporaries beside ``path`` whose process is no longer alive (left by a
    killed run): staging and aside folders of :func:`output_folder` and temporary
    files of :func:`atomic_path`."""
    target = Path(path)
    parent = target.parent
    if not parent.is_dir():
        return []
    out = []
    for entry in parent.iterdir():
        m = _TEMP_RE.fullmatch(entry.name)
        if m and m["name"] == target.name and not _pid_alive(int(m["pid"])):
            out.append(entry)
    return sorted(out + _stale_file_temporaries(target))


def _remove_tree(path: Path) -> None:
    shutil.rmtree(path, ignore_errors=True)
    if path.exists() or path.is_symlink():  # a plain file of that name
        _remove_quietly(path)


def _owned(name: str, owns: Sequence[str]) -> bool:
    return any(fnmatch.fnmatchcase(name, pattern) for pattern in owns)


def check_output_folder(path: StrPath, owns: Sequence[str] = ()) -> Path:
    """Check that :func:`output_folder` may replace ``path``; return the real target.

    Call it before a long computation, so that a folder that would be refused is
    named at once. A symbolic link is followed (the folder it points to is replaced).

    Raises
    ------
    CarpusError
        ``path`` is a file, the working folder or one of its parents, or holds a
        sub-folder (``"-o DIR holds folders carpus does not write (a, b); choose
        another folder"``).
    """
    target = Path(path)
    if target.is_symlink():
        target = Path(os.path.realpath(target))
    if not target.exists():
        return target
    if not target.is_dir():
        raise CarpusError(f"cannot write to folder {path}: it exists and is not a folder")
    here = Path.cwd().resolve()
    real = target.resolve()
    if real == here or real in here.parents:
        raise CarpusError(f"cannot write to folder {path}: it is the working folder or one of "
                          "its parents, which an output set would replace; choose a new folder")
    try:
        entries = list(real.iterdir())
    except OSError as exc:
        raise CarpusError(f"cannot write to folder {path}: {_reason(exc)}") from exc
    folders = sorted(e.name for e in entries if e.is_dir() and not e.is_symlink()
                     and not _owned(e.name, owns))
    if folders:
        shown = ", ".join(folders[:3]) + (", ..." if len(folders) > 3 else "")
        raise CarpusError(f"cannot write to folder {path}: it holds folders carpus does not "
                          f"write there ({shown}), so it is not an output folder that can be "
                          "replaced; choose another folder")
    return target


def _exchange(a: Path, b: Path) -> bool:
    """Swap the folders ``a`` and ``b`` in one step (Linux ``renameat2``); False when
    the platform or the file system does not offer it."""
    if not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    renameat2.argtypes = [ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                          ctypes.c_uint]
    renameat2.restype = ctypes.c_int
    at_fdcwd = -100
    if renameat2(at_fdcwd, os.fsencode(a), at_fdcwd, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    err = ctypes.get_errno()
    if err in (22, 38, 95):  # EINVAL, ENOSYS, EOPNOTSUPP: not offered here
        return False
    raise OSError(err, os.strerror(err), str(b))


def _carry_over(old: Path, stage: Path, owns: Sequence[str]) -> None:
    """Hard-link (else copy) into ``stage`` the plain files of ``old`` that this run
    neither owns nor wrote."""
    for entry in old.iterdir():
        if _TEMP_RE.fullmatch(entry.name) or _FILE_TEMP_RE.fullmatch(entry.name) \
                or _owned(entry.name, owns):
            continue  # carpus's own temporaries are never the user's files
        dest = stage / entry.name
        if dest.exists() or dest.is_symlink():
            continue  # written by this run
        if entry.is_symlink():
            os.symlink(os.readlink(entry), dest)
        elif entry.is_file():
            try:
                os.link(entry, dest)
            except OSError:
                shutil.copy2(entry, dest)
        elif entry.is_dir():
            raise CarpusError(f"cannot replace folder {old}: {entry.name}/ appeared during "
                              "the run; nothing was changed")


@contextmanager
def output_folder(path: StrPath, owns: Sequence[str] = ()) -> Iterator[Path]:
    """Yield a staging folder for a command's output set; put it in place as ``path``
    when the body succeeds.

    Write every output into the yielded folder. On success the folder replaces
    ``path`` in one rename (see the module docstring for the rule on an existing
    folder); if the body raises, the staging folder is removed, ``path`` is left as it
    was, and folders created for it are removed. Stale staging folders of killed runs
    beside ``path`` are removed on entry.

    Parameters
    ----------
    path : str or os.PathLike
        The output folder (``-o DIR``). Its parents are created.
    owns : sequence of str
        Glob patterns of the file names the command writes (e.g. ``"*summary.json"``):
        files of an existing ``path`` that match are the previous run's and are
        dropped with it; other plain files are carried over.

    Yields
    ------
    pathlib.Path
        The empty staging folder ``.<name>.carpus-new-<pid>-<random>.tmp`` beside
        ``path``.

    Raises
    ------
    CarpusError
        The folder cannot be replaced (:func:`check_output_folder`) or written.
    """
    target = check_output_folder(path, owns)
    created: list[Path] = []
    parent = target.parent
    try:
        while not parent.exists():
            created.append(parent)
            parent = parent.parent
        target.parent.mkdir(parents=True, exist_ok=True)
        for stale in stale_temporaries(target):
            _remove_tree(stale)
        stage = _temp_name(target, "new")
        stage.mkdir()
    except OSError as exc:
        for folder in created:
            _rmdir_quietly(folder)
        raise CarpusError(f"cannot write to folder {path}: {_reason(exc)}") from exc
    try:
        yield stage
        check_output_folder(target, owns)  # unchanged rule at the end of a long run
        if target.exists():
            _carry_over(target, stage, owns)
            if _exchange(stage, target):
                _remove_tree(stage)  # now the old folder
            else:
                aside = _temp_name(target, "old")
                os.rename(target, aside)
                try:
                    os.rename(stage, target)
                except BaseException:
                    os.rename(aside, target)
                    raise
                _remove_tree(aside)
        else:
            os.rename(stage, target)
    except BaseException as exc:
        _remove_tree(stage)
        for folder in created:
            _rmdir_quietly(folder)
        if isinstance(exc, OSError):
            raise CarpusError(f"cannot write to folder {path}: {_reason(exc)}") from exc
        raise


def _rmdir_quietly(path: Path) -> None:
    try:
        os.rmdir(path)
    except OSError:
        pass


@contextmanager
def output_files(*paths: StrPath) -> Iterator[tuple[Path, ...]]:
    """Yield staging paths for a set of output files; move them all onto ``paths``
    when the body succeeds.

    Each staging path has its destination's name (so writers that read the suffix
    work), inside a staging folder beside the destination. If the body raises (or a
    staged file is missing), every staging folder is removed and the destinations are
    left as they were. Stale staging folders of killed runs are removed on entry.

    Parameters
    ----------
    *paths : str or os.PathLike
        The destination files. Their folders must exist (:func:`ensure_writable_dir`).

    Yields
    ------
    tuple of pathlib.Path
        One staging path per destination, in order.

    Raises
    ------
    CarpusError
        A staging folder or a destination cannot be written.
    """
    targets = [Path(p) for p in paths]
    stages: list[Path] = []
    try:
        for target in targets:
            if target.is_dir():
                raise CarpusError(f"cannot write {target}: it is a folder")
            for stale in stale_temporaries(target):
                _remove_tree(stale)
            try:
                stages.append(_temp_name(target, "new"))
                stages[-1].mkdir()
            except OSError as exc:
                raise _write_error(target, exc) from exc
        yield tuple(stage / t.name for stage, t in zip(stages, targets, strict=True))
        for stage, target in zip(stages, targets, strict=True):
            if not (stage / target.name).is_file():
                raise CarpusError(f"cannot write {target}: it was not written")
        for stage, target in zip(stages, targets, strict=True):
            try:
                os.replace(stage / target.name, target)
            except OSError as exc:
                raise _write_error(target, exc) from exc
    finally:
        for stage in stages:
            _remove_tree(stage)
