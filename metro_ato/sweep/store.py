"""The results of a sweep on disk, safe against a kill at any moment.

    DIR/sweep.json        the study: spec digest, kind of run, number of points, varied fields
    DIR/spec.yaml         a copy of the spec
    DIR/journal/*.arrows  one Arrow IPC stream per run of `sweep`: each finished row is
                          written as its own record batch the moment it comes back
    DIR/references/       the shared reference profiles of a track study (<id>.npz)
    DIR/results.parquet   the table: every row, one per point, sorted by point
    DIR/results.csv       the same table as CSV (--csv)

A SIGKILL leaves the journal with every row written before it (a torn last batch is
ignored), so a re-run reads them back and runs only the points without a row. The table is
rewritten from the journal at the end of every run (and at the start, from a killed run's
journal); a row that is both in the table and a journal is read once. One `sweep` at a time
works in DIR (an flock on DIR/.lock, released by the kernel when its process dies).
"""
from __future__ import annotations

import fcntl
import json
import os
import time
from pathlib import Path
from typing import Any, Iterable

import pyarrow as pa
import pyarrow.csv as pa_csv
import pyarrow.ipc as ipc
import pyarrow.parquet as pq

from metro_ato.errors import MetroAtoError
from metro_ato.sweep.params import ERROR_COLUMN, columns
from metro_ato.sweep.spec import SweepSpec

RESULTS = "results.parquet"
RESULTS_CSV = "results.csv"
STUDY = "sweep.json"
JOURNAL = "journal"
REFERENCES = "references"
_ARROW_TYPES = {float: pa.float64(), int: pa.int64(), bool: pa.bool_(), str: pa.string()}


class StoreError(MetroAtoError):
    """An output folder that cannot take this sweep."""


def schema(run: str) -> pa.Schema:
    """The Arrow schema of a run kind's results."""
    return pa.schema([(name, _ARROW_TYPES[kind]) for name, kind in columns(run).items()])


def study_record(spec: SweepSpec, n_points: int) -> dict[str, Any]:
    """What results.parquet records about the study that wrote it."""
    return {"study": spec.name, "spec": str(spec.path), "digest": spec.digest, "run": spec.run,
            "points": n_points, "varied": spec.varied, "drawn": list(spec.draws)}


def check_out_dir(out_dir: Path, spec: SweepSpec) -> None:
    """Raise StoreError when `out_dir` is not a folder or holds another study's results."""
    if out_dir.exists() and not out_dir.is_dir():
        raise StoreError(f"--out {out_dir}: a file, not a folder: expected a folder for the "
                         "results")
    record = out_dir / STUDY
    if not record.exists():
        return
    try:
        held = json.loads(record.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise StoreError(f"{record}: unreadable ({exc}): not a sweep folder; choose another "
                         "--out") from None
    if held.get("digest") != spec.digest:
        raise StoreError(f"--out {out_dir} holds the results of another spec (study "
                         f"{held.get('study')!r}, {held.get('spec')}): choose another --out "
                         "(a folder holds one study; the same spec resumes there)")


def missing_points(out_dir: Path, run: str, point_ids: Iterable[str],
                   retry_failed: bool = False) -> int:
    """How many of `point_ids` have no row in `out_dir` (or only a failed one, when
    `retry_failed`)."""
    ids = list(point_ids)
    if not (out_dir / STUDY).exists():
        return len(ids)
    table = read_rows(out_dir, schema(run))
    rows = zip(table.column("point_id").to_pylist(), table.column(ERROR_COLUMN).to_pylist())
    done = {pid for pid, error in rows if error is None or not retry_failed}
    return sum(pid not in done for pid in ids)


class ResultStore:
    """Rows of one study in `out_dir`: `append` each finished row, `finish` writes the table."""

    def __init__(self, out_dir: Path, spec: SweepSpec, n_points: int, spec_text: str) -> None:
        check_out_dir(out_dir, spec)
        self.out_dir, self.run = out_dir, spec.run
        self.schema = schema(spec.run)
        try:
            (out_dir / JOURNAL).mkdir(parents=True, exist_ok=True)
            (out_dir / REFERENCES).mkdir(exist_ok=True)
            self._lock = open(out_dir / ".lock", "w")
        except OSError as exc:
            raise StoreError(f"--out {out_dir}: cannot write there ({exc.strerror or exc})") \
                from None
        try:
            fcntl.flock(self._lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._lock.close()
            raise StoreError(f"--out {out_dir} is in use by another sweep; wait for it or "
                             "choose another --out") from None
        (out_dir / "spec.yaml").write_text(spec_text, encoding="utf-8")
        _write_atomic(out_dir / STUDY, json.dumps(study_record(spec, n_points), indent=1))
        self.compact()  # a killed run's journal into the table
        self._journal_path = out_dir / JOURNAL / f"run-{time.time_ns()}-{os.getpid()}.arrows"
        self._sink = pa.OSFile(str(self._journal_path), "wb")
        self._writer = ipc.new_stream(self._sink, self.schema)

    @property
    def references_dir(self) -> Path:
        return self.out_dir / REFERENCES

    def finished_ids(self, retry_failed: bool = False) -> set[str]:
        table = read_rows(self.out_dir, self.schema)
        ids = table.column("point_id").to_pylist()
        if not retry_failed:
            return set(ids)
        errors = table.column(ERROR_COLUMN).to_pylist()
        return {i for i, e in zip(ids, errors) if e is None}

    def append(self, row: dict[str, Any]) -> None:
        """Write one finished row to the journal (on disk when this returns)."""
        self._writer.write_batch(pa.RecordBatch.from_pylist([row], schema=self.schema))
        self._sink.flush()

    def finish(self, csv: bool = False) -> pa.Table:
        """Close the journal and write the table (and its CSV copy); returns the table."""
        if self._writer is not None:
            self._writer.close()
            self._sink.close()
            self._writer, self._journal_path = None, None
        table = self.compact()
        if csv:
            tmp = self.out_dir / f".{RESULTS_CSV}.tmp"
            pa_csv.write_csv(table, str(tmp))
            os.replace(tmp, self.out_dir / RESULTS_CSV)
        self._lock.close()
        return table

    def compact(self) -> pa.Table:
        """Rewrite the table from itself and every closed journal, then drop those journals."""
        journals = [p for p in sorted((self.out_dir / JOURNAL).glob("*.arrows"))
                    if p != getattr(self, "_journal_path", None)]
        table = read_rows(self.out_dir, self.schema, journals)
        tmp = self.out_dir / f".{RESULTS}.tmp"
        pq.write_table(table, str(tmp))
        os.replace(tmp, self.out_dir / RESULTS)
        for path in journals:
            path.unlink()
        return table


def read_rows(out_dir: Path, table_schema: pa.Schema | None = None,
              journals: Iterable[Path] | None = None) -> pa.Table:
    """Every row of a sweep folder (the table and the journals), one per point (the latest
    row of a point wins: a --retry-failed run replaces failed rows), sorted by point."""
    out_dir = Path(out_dir)
    if table_schema is None:
        record = json.loads((out_dir / STUDY).read_text(encoding="utf-8"))
        table_schema = schema(record["run"])
    parts = []
    if (out_dir / RESULTS).exists():
        parts.append(_conform(pq.read_table(out_dir / RESULTS), table_schema))
    if journals is None:
        journals = sorted((out_dir / JOURNAL).glob("*.arrows"))
    for path in journals:
        batches = _read_journal(path)
        if batches:
            parts.append(_conform(pa.Table.from_batches(batches), table_schema))
    if not parts:
        return table_schema.empty_table()
    table = pa.concat_tables(parts)
    ids = table.column("point_id").to_pylist()
    last = {pid: k for k, pid in enumerate(ids)}
    keep = sorted(last.values())
    if len(keep) < len(ids):
        table = table.take(pa.array(keep, type=pa.int64()))
    return table.sort_by("point")


def _read_journal(path: Path) -> list[pa.RecordBatch]:
    """The complete batches of a journal; a batch torn by a kill ends it."""
    batches = []
    try:
        with pa.OSFile(str(path), "rb") as source:
            reader = ipc.open_stream(source)
            while True:
                try:
                    batches.append(reader.read_next_batch())
                except StopIteration:
                    break
    except (pa.ArrowInvalid, OSError):
        pass  # a torn header (nothing written yet) or a torn last batch
    return batches


def _conform(table: pa.Table, table_schema: pa.Schema) -> pa.Table:
    """`table` with the columns of `table_schema` (missing ones null)."""
    arrays = []
    for f in table_schema:
        if f.name in table.column_names:
            arrays.append(table.column(f.name).cast(f.type))
        else:
            arrays.append(pa.nulls(len(table), f.type))
    return pa.Table.from_arrays(arrays, schema=table_schema)


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    os.replace(tmp, path)
