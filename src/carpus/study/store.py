"""The study folder: a manifest, the samples and one Parquet file per completed chunk.

Layout of ``DIR``::

    manifest.json            format, study fingerprint, definition, sizes, column names
    study.toml               copy of the definition file (when run from a file)
    samples.parquet          sample_id and every parameter value (the whole design)
    chunks/chunk-000000.parquet ...   sample_id, parameters, status, outputs of one chunk

Rules
-----
* A chunk file appears only when complete: it is written to a temporary file in
  ``chunks/`` and then hard-linked to its final name, which fails if that name
  exists, so an existing result is never overwritten (and a crash leaves at worst a
  temporary file, removed at the next open).
* A folder whose manifest holds another study (another fingerprint: any change to
  the samples, parameters, settings or chunk size) is refused, as is a non-empty
  folder without a manifest.
* Resuming computes only the chunks without a file; chunk ``k`` always holds the
  samples ``k * chunk_size ...``, so no sample is lost or computed twice.
"""

from __future__ import annotations

import json
import os
import re
import secrets
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from carpus.errors import CarpusError
from carpus.study.definition import StudyDefinition

__all__ = ["StudyStore", "FORMAT"]

FORMAT = "carpus-study/1"
_CHUNK = re.compile(r"^chunk-(\d{6})\.parquet$")
_TMP = re.compile(r"^\.chunk-\d{6}\.parquet\.[0-9a-f]+\.tmp$")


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


@dataclass(frozen=True, slots=True, kw_only=True)
class StudyStore:
    """An opened study folder (see the module docstring).

    Attributes
    ----------
    directory : Path
    definition : StudyDefinition
    manifest : mapping
        The decoded ``manifest.json``.
    """

    directory: Path
    definition: StudyDefinition
    manifest: Mapping[str, Any]

    # ------------------------------------------------------------------ opening
    @classmethod
    def create_or_open(cls, directory: str | os.PathLike[str], definition: StudyDefinition,
                       source_text: str | None = None) -> StudyStore:
        """Open ``directory`` for ``definition``, creating it if needed.

        Raises
        ------
        CarpusError
            The folder holds a different study, or files that are not a study, or
            cannot be written.
        """
        from carpus.study.workflows import output_names

        d = Path(directory)
        fp = definition.fingerprint()
        if (d / "manifest.json").exists():
            store = cls.open(d)
            if store.manifest["fingerprint"] != fp:
                raise CarpusError(
                    f"{d} holds a different study ({store.definition.name!r}, fingerprint "
                    f"{store.manifest['fingerprint'][:12]}; this one is {fp[:12]}): its results are "
                    "kept; choose another output folder")
            store._clean_temporary()
            if not (d / "samples.parquet").exists():
                store._write_samples()
            return store
        if d.exists() and (not d.is_dir() or any(d.iterdir())):
            raise CarpusError(f"{d} is not empty and holds no study (no manifest.json); choose an "
                              "empty or new output folder")
        from carpus.io import ensure_writable_dir
        from carpus.io.atomic import atomic_write_text

        ensure_writable_dir(d / "chunks")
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
        }
        if source_text is not None:
            atomic_write_text(d / "study.toml", source_text)
        atomic_write_text(d / "manifest.json", json.dumps(manifest, indent=2) + "\n")
        store = cls(directory=d, definition=definition, manifest=manifest)
        store._write_samples()
        return store

    @classmethod
    def open(cls, directory: str | os.PathLike[str]) -> StudyStore:
        """Open an existing study folder (for status, report or resume)."""
        d = Path(directory)
        path = d / "manifest.json"
        try:
            manifest = json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            raise CarpusError(f"{d} is not a study folder (no manifest.json)") from None
        except (OSError, ValueError) as exc:
            raise CarpusError(f"{path}: cannot read: {exc}") from None
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
            raise CarpusError(f"{path}: not a {FORMAT} manifest")
        definition = StudyDefinition.from_dict(manifest["definition"])
        if definition.fingerprint() != manifest["fingerprint"]:
            raise CarpusError(f"{path}: the definition does not match its fingerprint (edited?)")
        return cls(directory=d, definition=definition, manifest=manifest)

    # ------------------------------------------------------------------ samples
    def _write_samples(self) -> None:
        from carpus.study.sampling import draw_samples

        pa, pq = _pa()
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
        """Indices of the chunks with a result file, sorted."""
        folder = self.directory / "chunks"
        if not folder.is_dir():
            return []
        done = [int(m.group(1)) for p in folder.iterdir() if (m := _CHUNK.match(p.name))]
        return sorted(i for i in done if i < self.definition.n_chunks)

    def pending(self) -> list[int]:
        """Indices of the chunks still to compute, in order."""
        done = set(self.completed())
        return [i for i in range(self.definition.n_chunks) if i not in done]

    def _clean_temporary(self) -> None:
        folder = self.directory / "chunks"
        for p in folder.iterdir() if folder.is_dir() else ():
            if _TMP.match(p.name):
                try:
                    p.unlink()
                except OSError:  # pragma: no cover
                    pass

    def _write_new(self, final: Path, table: Any, replace: bool = False) -> None:
        _, pq = _pa()
        tmp = final.with_name(f".{final.name}.{secrets.token_hex(6)}.tmp")
        try:
            pq.write_table(table, tmp)
            _fsync(tmp)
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

    def write_chunk(self, result: Mapping[str, Any]) -> Path:
        """Write the result of :func:`carpus.study.workflows.evaluate_chunk` atomically."""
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
        self._write_new(path, pa.table(cols))
        return path

    # ------------------------------------------------------------------ reading
    def results(self) -> Any:
        """Every completed sample as one ``pyarrow.Table`` sorted by ``sample_id``.

        Raises
        ------
        CarpusError
            A sample appears twice (a corrupted folder).
        """
        pa, pq = _pa()
        tables = [pq.read_table(self._chunk_path(i)) for i in self.completed()]
        if not tables:
            names = ["sample_id", *self.definition.parameter_paths, "status", *self.manifest["outputs"]]
            return pa.table({n: pa.array([], type=pa.int64() if n in ("sample_id", "status")
                                         else pa.float64()) for n in names})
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
        """Progress: chunks and samples done, failed samples, complete or not."""
        done = self.completed()
        n_done = sum(self.chunk_rows(i)[1] - self.chunk_rows(i)[0] for i in done)
        failed = 0
        if done:
            _, pq = _pa()
            for i in done:
                st = pq.read_table(self._chunk_path(i), columns=["status"]).column("status").to_numpy()
                failed += int(np.count_nonzero(st))
        return {"name": self.definition.name, "workflow": self.definition.workflow,
                "fingerprint": self.manifest["fingerprint"], "chunks_done": len(done),
                "chunks": self.definition.n_chunks, "samples_done": n_done,
                "samples": self.definition.n_runs, "samples_flagged": failed,
                "complete": len(done) == self.definition.n_chunks}
