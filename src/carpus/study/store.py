"""The study folder: a lock, a manifest, the samples and one Parquet file per completed chunk.

Layout of ``DIR``::

    run.lock                 held while a `study run` writes the folder (PID, host, start)
    manifest.json            format, study fingerprint, definition, sizes, column names,
                             and one record (row count, SHA-256) per completed chunk
    study.toml               copy of the definition file (when run from a file)
    samples.parquet          sample_id and every parameter value (the whole design)
    chunks/chunk-000000.parquet ...   sample_id, parameters, status, outputs of one chunk

Rules
-----
* One writer. :class:`StudyLock` creates ``run.lock`` (complete, by hard-linking a
  written temporary file) before anything else is written; a second ``study run``
  on the folder is refused with the holder's PID, host and start time. A lock whose
  process is gone (no such PID on this host, a zombie, or a PID reused by a process
  started later) is stale: it is taken over with one warning.
* Creation order: lock, ``manifest.json`` (no chunk record), ``chunks/``,
  ``study.toml``, ``samples.parquet``. A folder without a manifest that holds only
  what an interrupted creation leaves (the lock, temporary files, an empty
  ``chunks/``) is initialised again; any other file makes it "not a study" and it is
  refused.
* A chunk is complete when the manifest records it. Its file is written to a
  temporary file, fsync-ed, hard-linked to its final name (which fails if that name
  exists, so a result is never overwritten), then its row count and SHA-256 are
  recorded by an atomic rewrite of the manifest. A kill between the two leaves an
  unrecorded file, which is removed and recomputed on resume.
* Resuming (under the lock) re-verifies every recorded chunk: a missing file, or a
  file whose SHA-256 or row count differs from its record (truncated, replaced by a
  foreign file), is moved aside to ``chunk-NNNNNN.parquet.corrupt`` with a warning
  and recomputed; stale temporary files (``.NAME.<hex>.tmp``) are removed. Readers
  (:meth:`StudyStore.status`, :meth:`StudyStore.results`) verify the same way and
  raise a one-line :class:`~carpus.errors.CarpusError` advising to run again.
* A folder whose manifest holds another study (another fingerprint: any change to
  the samples, parameters, settings or chunk size) is refused. Chunk ``k`` always
  holds the samples ``k * chunk_size ...``, so no sample is lost or computed twice.

Departures: the manifest is rewritten once per completed chunk (O(chunks) bytes
each time: about 0.1 kB per recorded chunk), which stays cheap for the few thousand
chunks of a 10^6-sample study.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import re
import secrets
import socket
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Self

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from carpus.errors import CarpusError
from carpus.io.outputs import json_text
from carpus.study.definition import StudyDefinition

__all__ = ["FORMAT", "LOCK_NAME", "ChunkRecord", "StudyLock", "StudyStore", "StudyWarning"]

FORMAT = "carpus-study/2"
LOCK_NAME = "run.lock"
_CHUNK = re.compile(r"^chunk-(\d{6})\.parquet$")
_TMP = re.compile(r"^\..+\.[0-9a-f]{12}\.tmp$")
_STALE_LOCK = re.compile(r"^" + re.escape(LOCK_NAME) + r"\.stale-[0-9a-f]+$")
_HEX64 = r"^[0-9a-f]{64}$"

Warn = Callable[[str], None]


class StudyWarning(UserWarning):
    """Something was repaired in a study folder (a stale lock, a corrupt chunk)."""


def _default_warn(message: str) -> None:
    warnings.warn(message, StudyWarning, stacklevel=3)


def _pa() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # pragma: no cover
        raise CarpusError("studies need pyarrow: pip install 'carpus[study]'") from None
    return pa, pq


def _fsync(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _output_names(definition: StudyDefinition) -> tuple[str, ...]:
    from carpus.study.workflows import output_names

    return output_names(definition)


def _unlink(path: Path) -> None:
    with contextlib.suppress(OSError):
        path.unlink()


# ----------------------------------------------------------------------------- lock
def _process_start(pid: int) -> int | None:
    """Start time of ``pid`` in clock ticks since boot (Linux ``/proc``), else None."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (OSError, ValueError):
        return None
    fields = text[text.rfind(")") + 2:].split()
    try:
        return int(fields[19])  # field 22 of proc(5): starttime
    except (IndexError, ValueError):  # pragma: no cover
        return None


def _is_zombie(pid: int) -> bool:
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
    except (OSError, ValueError):
        return False
    return text[text.rfind(")") + 2:].split()[:1] == ["Z"]


def _pid_alive(pid: int, start: int | None) -> bool:
    """Whether ``pid`` is the live process that was started at ``start`` (this host)."""
    if pid <= 0:
        return False
    if os.name == "nt":  # pragma: no cover - os.kill(pid, 0) would send CTRL_C_EVENT
        return True  # cannot tell: the lock is kept, the message says to delete it
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass
    except OSError:  # pragma: no cover
        return False
    if _is_zombie(pid):
        return False
    now = _process_start(pid)
    return not (start is not None and now is not None and now != start)


class _LockFile(BaseModel):
    model_config = ConfigDict(extra="ignore", strict=True)
    pid: int
    host: str
    started: str
    process_start: int | None = None
    token: str


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyLock:
    """The ``run.lock`` of a study folder, held by this process (a context manager).

    Attributes
    ----------
    path : Path
        ``DIR/run.lock``. Its JSON names the holder: ``pid``, ``host``, ``started``
        (UTC, ISO 8601), ``process_start`` (clock ticks since boot, Linux) and a
        random ``token``.
    token : str
    created_directory : bool
        True when :meth:`acquire` created the study folder.
    """

    path: Path
    token: str
    created_directory: bool = False

    @classmethod
    def acquire(cls, directory: str | os.PathLike[str], on_warning: Warn | None = None) -> StudyLock:
        """Create the folder if needed and take its lock.

        Raises
        ------
        CarpusError
            Another live process holds the lock (its PID, host and start time are
            named), or the folder cannot be written.
        """
        warn = on_warning or _default_warn
        d = Path(directory)
        created = not d.exists()
        try:
            d.mkdir(parents=True, exist_ok=True)
        except FileExistsError:
            raise CarpusError(f"{d} exists and is not a folder; choose another output folder") from None
        except OSError as exc:
            raise CarpusError(f"cannot create {d}: {exc.strerror or exc}") from None
        if not d.is_dir():
            raise CarpusError(f"{d} exists and is not a folder; choose another output folder")
        token = secrets.token_hex(8)
        pid = os.getpid()
        me = {"pid": pid, "host": socket.gethostname(),
              "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
              "process_start": _process_start(pid), "token": token}
        path = d / LOCK_NAME
        for _ in range(8):
            tmp = d / f".{LOCK_NAME}.{secrets.token_hex(6)}.tmp"
            try:
                tmp.write_text(json.dumps(me) + "\n", encoding="utf-8")
                _fsync(tmp)
                os.link(tmp, path)  # complete or absent; fails if held
                return cls(path=path, token=token, created_directory=created)
            except FileExistsError:
                pass
            except OSError as exc:
                raise CarpusError(f"cannot write {path}: {exc.strerror or exc}") from None
            finally:
                _unlink(tmp)
            raw, holder = cls._read(path)
            if raw is None:  # released meanwhile
                continue
            if holder is not None and (holder.host != me["host"]
                                       or _pid_alive(holder.pid, holder.process_start)):
                where = "" if holder.host == me["host"] else f" on host {holder.host}"
                raise CarpusError(
                    f"{d} is in use by another `carpus study run` (PID {holder.pid}{where}, "
                    f"started {holder.started}); wait for it to end, or delete {path} if that "
                    "process is gone")
            aside = d / f"{LOCK_NAME}.stale-{secrets.token_hex(6)}"
            try:
                os.rename(path, aside)
            except FileNotFoundError:
                continue
            try:
                if aside.read_bytes() != raw:  # someone took it over meanwhile: give it back
                    with contextlib.suppress(OSError):
                        os.link(aside, path)
                    continue
            finally:
                _unlink(aside)
            who = ("an unreadable lock file" if holder is None else
                   f"PID {holder.pid}, started {holder.started}, is gone")
            warn(f"{d}: took over a stale lock ({who})")
        raise CarpusError(f"{path}: cannot take the lock (contended); try again")

    @staticmethod
    def _read(path: Path) -> tuple[bytes | None, _LockFile | None]:
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            return None, None
        except OSError as exc:
            raise CarpusError(f"cannot read {path}: {exc.strerror or exc}") from None
        try:
            return raw, _LockFile.model_validate_json(raw)
        except ValidationError:
            return raw, None

    @classmethod
    def holder(cls, directory: str | os.PathLike[str]) -> dict[str, Any] | None:
        """The live holder of the folder's lock (pid, host, started), or None."""
        raw, h = cls._read(Path(directory) / LOCK_NAME)
        if raw is None or h is None:
            return None
        if h.host == socket.gethostname() and not _pid_alive(h.pid, h.process_start):
            return None
        return {"pid": h.pid, "host": h.host, "started": h.started}

    def release(self) -> None:
        """Remove the lock if this process still holds it."""
        _, h = self._read(self.path)
        if h is not None and h.token == self.token:
            _unlink(self.path)

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.release()


# ----------------------------------------------------------------------------- manifest
class _Record(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True)
    rows: int = Field(ge=1)
    sha256: str = Field(pattern=_HEX64)


class _Manifest(BaseModel):
    model_config = ConfigDict(extra="ignore", strict=True)
    format: Literal["carpus-study/2"]
    fingerprint: str = Field(pattern=_HEX64)
    name: str
    workflow: str
    n_runs: int = Field(ge=1)
    n_chunks: int = Field(ge=1)
    chunk_size: int = Field(ge=1)
    parameters: list[str]
    outputs: list[str]
    definition: dict[str, Any]
    chunks: dict[str, _Record] = Field(default_factory=dict)


@dataclass(frozen=True, slots=True, kw_only=True)
class ChunkRecord:
    """What the manifest knows of a completed chunk.

    Attributes
    ----------
    rows : int
        Number of samples (rows) in the file.
    sha256 : str
        SHA-256 of the file's bytes (hex).
    """

    rows: int
    sha256: str


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyStore:
    """An opened study folder (see the module docstring).

    Attributes
    ----------
    directory : Path
    definition : StudyDefinition
    manifest : mapping
        The decoded ``manifest.json`` (its ``chunks`` entry is kept up to date by
        :meth:`write_chunk`).
    records : dict of int to ChunkRecord
        The completed chunks. Grows as chunks are written (the only mutable part of
        the handle: only the process holding the lock writes).
    """

    directory: Path
    definition: StudyDefinition
    manifest: Mapping[str, Any]
    records: dict[int, ChunkRecord] = field(default_factory=dict)

    # ------------------------------------------------------------------ opening
    @classmethod
    def create_or_open(cls, directory: str | os.PathLike[str], definition: StudyDefinition,
                       source_text: str | None = None, on_warning: Warn | None = None) -> StudyStore:
        """Open ``directory`` for ``definition``, creating or repairing it (call it
        while holding the folder's :class:`StudyLock`).

        Raises
        ------
        CarpusError
            The folder holds a different study, or files that are not a study, or
            cannot be written.
        """
        from carpus.study.workflows import output_names

        warn = on_warning or _default_warn
        d = Path(directory)
        fp = definition.fingerprint()
        if (d / "manifest.json").exists():
            store = cls.open(d)
            if store.manifest["fingerprint"] != fp:
                raise CarpusError(
                    f"{d} holds a different study ({store.definition.name!r}, fingerprint "
                    f"{store.manifest['fingerprint'][:12]}; this one is {fp[:12]}): its results are "
                    "kept; choose another output folder")
            if list(store.manifest["outputs"]) != list(definition.outputs or output_names(definition)):
                raise CarpusError(f"{d / 'manifest.json'}: garbled manifest: outputs differ from "
                                  "the study's")
            from carpus.io import ensure_writable_dir

            store._clean_temporary()
            ensure_writable_dir(d / "chunks")  # a kill right after the manifest leaves none
            store._repair(warn)
            if source_text is not None and not (d / "study.toml").exists():
                from carpus.io.atomic import atomic_write_text

                atomic_write_text(d / "study.toml", source_text)
            if not store._samples_ok():
                store._write_samples()
            return store
        if d.exists() and not d.is_dir():
            raise CarpusError(f"{d} is not a folder; choose an empty or new output folder")
        foreign = cls._foreign_entries(d)
        if foreign:
            raise CarpusError(f"{d} is not empty and holds no study (no manifest.json; found "
                              f"{foreign[0]}); choose an empty or new output folder")
        from carpus.io import ensure_writable_dir
        from carpus.io.atomic import atomic_write_text

        outputs = list(definition.outputs or output_names(definition))
        manifest = {
            "format": FORMAT,
            "fingerprint": fp,
            "name": definition.name,
            "workflow": definition.workflow,
            "n_runs": definition.n_runs,
            "n_chunks": definition.n_chunks,
            "chunk_size": definition.chunk_size,
            "parameters": list(definition.parameter_paths),
            "outputs": outputs,
            "definition": definition.to_dict(),
            "chunks": {},
        }
        store = cls(directory=d, definition=definition, manifest=manifest)
        store._clean_temporary()
        ensure_writable_dir(d)
        atomic_write_text(d / "manifest.json", json_text(manifest))
        ensure_writable_dir(d / "chunks")
        if source_text is not None:
            atomic_write_text(d / "study.toml", source_text)
        store._write_samples()
        return store

    @staticmethod
    def _foreign_entries(d: Path) -> list[str]:
        """Entries of a manifest-less folder that an interrupted creation cannot leave."""
        if not d.is_dir():
            return []
        found = []
        for p in sorted(d.iterdir()):
            name = p.name
            if name == LOCK_NAME or _TMP.match(name) \
                    or _STALE_LOCK.match(name):
                continue
            if name == "chunks" and p.is_dir() and all(_TMP.match(q.name) for q in p.iterdir()):
                continue
            found.append(name)
        return found

    @classmethod
    def open(cls, directory: str | os.PathLike[str]) -> StudyStore:
        """Open an existing study folder (for status, report or resume).

        Raises
        ------
        CarpusError
            No manifest, or a manifest that is not valid JSON, does not follow the
            schema, or whose definition does not match its fingerprint.
        """
        d = Path(directory)
        path = d / "manifest.json"
        try:
            raw = path.read_bytes()
        except FileNotFoundError:
            if (d / LOCK_NAME).exists() or (d / "chunks").is_dir():
                raise CarpusError(f"{d} holds no manifest.json yet: a run is starting, or was "
                                  "killed before writing it; run `carpus study run <definition> "
                                  f"-o {d}` (again) to start it") from None
            raise CarpusError(f"{d} is not a study folder (no manifest.json)") from None
        except (OSError, ValueError) as exc:
            raise CarpusError(f"{path}: cannot read: {getattr(exc, 'strerror', None) or exc}") from None
        try:
            data = json.loads(raw.decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError):
            raise CarpusError(f"{path}: garbled (not UTF-8 JSON); the study cannot be resumed "
                              "from this folder") from None
        if isinstance(data, dict) and data.get("format") == "carpus-study/1":
            raise CarpusError(f"{path}: written by an older carpus (carpus-study/1, without chunk "
                              "checksums); run the study again into a new folder")
        try:
            m = _Manifest.model_validate(data)
        except ValidationError as exc:
            e = exc.errors(include_url=False)[0]
            where = ".".join(str(p) for p in e["loc"]) or "(document)"
            raise CarpusError(f"{path}: garbled manifest: {where}: {e['msg']}; the study cannot "
                              "be resumed from this folder") from None
        try:
            definition = StudyDefinition.from_dict(m.definition)
            fingerprint = definition.fingerprint()
        except (TypeError, ValueError, KeyError, AttributeError):
            raise CarpusError(f"{path}: garbled manifest: the definition cannot be read") from None
        if fingerprint != m.fingerprint:
            raise CarpusError(f"{path}: the definition does not match its fingerprint (edited?)")
        if (m.n_runs, m.n_chunks, m.chunk_size) != (definition.n_runs, definition.n_chunks,
                                                    definition.chunk_size):
            raise CarpusError(f"{path}: garbled manifest: sizes differ from its definition")
        if (m.name, m.workflow, m.parameters) != (definition.name, definition.workflow,
                                                   list(definition.parameter_paths)):
            raise CarpusError(f"{path}: garbled manifest: name, workflow or parameters differ "
                              "from its definition")
        if definition.outputs is not None and m.outputs != list(definition.outputs) or (
                definition.outputs is None and definition.workflow != "emg"
                and m.outputs != list(_output_names(definition))):
            raise CarpusError(f"{path}: garbled manifest: outputs differ from its definition's")
        records: dict[int, ChunkRecord] = {}
        for key, r in m.chunks.items():
            if not key.isdigit() or int(key) >= m.n_chunks:
                raise CarpusError(f"{path}: garbled manifest: chunks.{key}: no such chunk")
            records[int(key)] = ChunkRecord(rows=r.rows, sha256=r.sha256)
        manifest = {**data, "chunks": {str(k): {"rows": r.rows, "sha256": r.sha256}
                                       for k, r in sorted(records.items())}}
        store = cls(directory=d, definition=definition, manifest=manifest, records=records)
        for k, r in records.items():
            a, b = store.chunk_rows(k)
            if r.rows != b - a:
                raise CarpusError(f"{path}: garbled manifest: chunk {k} records {r.rows} rows; "
                                  f"it holds {b - a}")
        return store

    # ------------------------------------------------------------------ samples
    def _samples_ok(self) -> bool:
        _, pq = _pa()
        try:
            meta = pq.read_metadata(self.directory / "samples.parquet")
        except Exception:  # noqa: BLE001 - pyarrow raises several types for a bad file
            return False
        return meta.num_rows == self.definition.n_runs

    def _write_samples(self) -> None:
        from carpus.study.sampling import draw_samples

        pa, _ = _pa()
        values = draw_samples(self.definition)
        cols = {"sample_id": pa.array(np.arange(len(values), dtype=np.int64))}
        cols.update({p: pa.array(values[:, k]) for k, p in enumerate(self.definition.parameter_paths)})
        self._write_new(self.directory / "samples.parquet", pa.table(cols), replace=True)

    def samples(self) -> NDArray[np.float64]:
        """The design, ``(n_runs, d)``, regenerated from the definition (deterministic)."""
        from carpus.study.sampling import draw_samples

        return draw_samples(self.definition)

    def chunk_rows(self, index: int) -> tuple[int, int]:
        """Sample ids ``[start, stop)`` of chunk ``index``."""
        c = self.definition.chunk_size
        return index * c, min((index + 1) * c, self.definition.n_runs)

    # ------------------------------------------------------------------ chunks
    def _chunk_path(self, index: int) -> Path:
        return self.directory / "chunks" / f"chunk-{index:06d}.parquet"

    def completed(self) -> list[int]:
        """Indices of the recorded chunks whose file is present, sorted (no hashing:
        :meth:`verify` checks the contents)."""
        return sorted(i for i in self.records if self._chunk_path(i).is_file())

    def pending(self) -> list[int]:
        """Indices of the chunks still to compute, in order."""
        done = set(self.completed())
        return [i for i in range(self.definition.n_chunks) if i not in done]

    def verify(self) -> dict[str, list[int]]:
        """Check every chunk file against the manifest.

        Returns
        -------
        dict
            ``corrupt``: recorded chunks whose file is missing or whose SHA-256 or row
            count differs; ``unrecorded``: chunk files the manifest does not record (a
            run killed between writing and recording them); ``foreign``: chunk-named
            files of indices the study does not have.
        """
        _, pq = _pa()
        folder = self.directory / "chunks"
        present = {}
        for p in folder.iterdir() if folder.is_dir() else ():
            if m := _CHUNK.match(p.name):
                present[int(m.group(1))] = p
        corrupt, unrecorded, foreign = [], [], []
        for i, r in sorted(self.records.items()):
            p = present.get(i)
            if p is None:
                corrupt.append(i)
                continue
            try:
                ok = _sha256(p) == r.sha256 and pq.read_metadata(p).num_rows == r.rows
            except Exception:  # noqa: BLE001 - unreadable: corrupt
                ok = False
            if not ok:
                corrupt.append(i)
        for i in sorted(present):
            if i >= self.definition.n_chunks:
                foreign.append(i)
            elif i not in self.records:
                unrecorded.append(i)
        return {"corrupt": corrupt, "unrecorded": unrecorded, "foreign": foreign}

    def check(self) -> None:
        """Raise a one-line error advising to run again when a chunk is corrupt.

        Raises
        ------
        CarpusError
            A recorded chunk is missing, truncated or replaced, or a chunk file of an
            index the study does not have is present.
        """
        v = self.verify()
        bad = [("corrupt", i) for i in v["corrupt"]] + [("foreign", i) for i in v["foreign"]]
        if bad:
            kind, i = bad[0]
            more = f" (and {len(bad) - 1} more)" if len(bad) > 1 else ""
            what = ("is missing, truncated or not the file the manifest records (SHA-256 or row "
                    "count differs)" if kind == "corrupt" else "is not a chunk of this study")
            raise CarpusError(f"{self.directory}: chunks/chunk-{i:06d}.parquet {what}{more}; run "
                              f"`carpus study run <definition> -o {self.directory}` again to "
                              "recompute it")

    def _repair(self, warn: Warn) -> None:
        """Move corrupt and foreign chunk files aside, remove unrecorded ones (resume)."""
        v = self.verify()
        dropped = False
        for i in v["corrupt"] + v["foreign"]:
            p = self._chunk_path(i)
            what = "is missing"
            if p.exists():
                try:
                    os.replace(p, p.with_name(p.name + ".corrupt"))
                except OSError as exc:
                    raise CarpusError(f"cannot move {p} aside: {exc.strerror or exc}") from None
                what = f"is corrupt or foreign (moved to {p.name}.corrupt)"
            if i in self.records:
                del self.records[i]
                dropped = True
            warn(f"{self.directory}: chunks/{p.name} {what}; recomputing it")
        for i in v["unrecorded"]:
            _unlink(self._chunk_path(i))
        if dropped:
            self._write_manifest()

    def _clean_temporary(self) -> None:
        for folder in (self.directory, self.directory / "chunks"):
            for p in folder.iterdir() if folder.is_dir() else ():
                if _TMP.match(p.name) or (folder == self.directory and _STALE_LOCK.match(p.name)):
                    _unlink(p)

    def _write_manifest(self) -> None:
        from carpus.io.atomic import atomic_write_text

        manifest = dict(self.manifest)
        manifest["chunks"] = {str(k): {"rows": r.rows, "sha256": r.sha256}
                              for k, r in sorted(self.records.items())}
        atomic_write_text(self.directory / "manifest.json", json_text(manifest))
        self.manifest["chunks"] = manifest["chunks"]  # type: ignore[index]

    def _write_new(self, final: Path, table: Any, replace: bool = False) -> str:
        """Write ``table`` to ``final`` through a fsync-ed temporary file; its SHA-256."""
        _, pq = _pa()
        tmp = final.with_name(f".{final.name}.{secrets.token_hex(6)}.tmp")
        try:
            pq.write_table(table, tmp)
            _fsync(tmp)
            digest = _sha256(tmp)
            if replace:
                os.replace(tmp, final)
            else:
                os.link(tmp, final)  # fails if ``final`` exists: never overwrite
        except FileExistsError:
            raise CarpusError(f"{final} already exists; study results are never overwritten") from None
        except OSError as exc:
            raise CarpusError(f"cannot write {final}: {exc.strerror or exc}") from None
        finally:
            if tmp.exists():
                tmp.unlink()
        return digest

    def write_chunk(self, result: Mapping[str, Any]) -> Path:
        """Write the result of :func:`carpus.study.workflows.evaluate_chunk` atomically
        and record its row count and SHA-256 in the manifest."""
        pa, _ = _pa()
        index = int(result["chunk"])
        start, stop = self.chunk_rows(index)
        ids = np.asarray(result["sample_id"], dtype=np.int64)
        if not np.array_equal(ids, np.arange(start, stop)):
            raise CarpusError(f"chunk {index}: expected samples {start}..{stop - 1}")
        cols: dict[str, Any] = {"sample_id": pa.array(ids)}
        values = np.asarray(result["values"], dtype=np.float64)
        for k, p in enumerate(self.definition.parameter_paths):
            cols[p] = pa.array(values[:, k])
        outputs = result["outputs"]
        cols["status"] = pa.array(np.asarray(outputs["status"], dtype=np.int64))
        for name in self.manifest["outputs"]:
            cols[name] = pa.array(np.asarray(outputs[name], dtype=np.float64))
        path = self._chunk_path(index)
        if index in self.records:
            raise CarpusError(f"{path} already exists; study results are never overwritten")
        digest = self._write_new(path, pa.table(cols))
        self.records[index] = ChunkRecord(rows=stop - start, sha256=digest)
        self._write_manifest()
        return path

    # ------------------------------------------------------------------ reading
    def _empty(self) -> Any:
        pa, _ = _pa()
        names = ["sample_id", *self.definition.parameter_paths, "status", *self.manifest["outputs"]]
        return pa.table({n: pa.array([], type=pa.int64() if n in ("sample_id", "status")
                                     else pa.float64()) for n in names})

    def _read_chunk(self, index: int, columns: list[str] | None = None) -> Any:
        _, pq = _pa()
        path = self._chunk_path(index)
        try:
            return pq.read_table(path, columns=columns)
        except Exception as exc:  # noqa: BLE001 - pyarrow's several error types
            raise CarpusError(f"{self.directory}: chunks/{path.name} cannot be read "
                              f"({type(exc).__name__}); run `carpus study run <definition> -o "
                              f"{self.directory}` again to recompute it") from None

    def results(self) -> Any:
        """Every completed sample as one ``pyarrow.Table`` sorted by ``sample_id``.

        Raises
        ------
        CarpusError
            A chunk is corrupt (see :meth:`check`) or a sample appears twice.
        """
        pa, _ = _pa()
        self.check()
        tables = [self._read_chunk(i) for i in self.completed()]
        if not tables:
            return self._empty()
        expected = self._empty().schema
        for i, t in zip(self.completed(), tables, strict=True):
            if t.schema.names != expected.names:
                raise CarpusError(f"{self.directory}: chunks/chunk-{i:06d}.parquet has other "
                                  "columns than the manifest; run the study again to recompute it")
        table = pa.concat_tables(tables)
        ids = table.column("sample_id").to_numpy()
        order = np.argsort(ids, kind="stable")
        if np.any(np.diff(ids[order]) == 0):
            raise CarpusError(f"{self.directory}: duplicated samples in the chunk files")
        return table.take(pa.array(order))

    def arrays(self) -> dict[str, NDArray[Any]]:
        """:meth:`results` as numpy columns."""
        table = self.results()
        return {n: table.column(n).to_numpy() for n in table.column_names}

    def status(self) -> dict[str, Any]:
        """Progress: chunks and samples done, failed samples, complete or not, and the
        live holder of the lock (None when no run is writing the folder).

        Raises
        ------
        CarpusError
            A chunk is corrupt (see :meth:`check`).
        """
        self.check()
        done = self.completed()
        n_done = sum(self.records[i].rows for i in done)
        failed = 0
        for i in done:
            st = self._read_chunk(i, ["status"]).column("status").to_numpy()
            failed += int(np.count_nonzero(st))
        return {"name": self.definition.name, "workflow": self.definition.workflow,
                "fingerprint": self.manifest["fingerprint"], "chunks_done": len(done),
                "chunks": self.definition.n_chunks, "samples_done": n_done,
                "samples": self.definition.n_runs, "samples_flagged": failed,
                "complete": len(done) == self.definition.n_chunks,
                "running": StudyLock.holder(self.directory)}

