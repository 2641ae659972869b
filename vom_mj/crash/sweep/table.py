"""The results table: its columns (units in the names, angles in degrees: table_column,
table_row), the journal each row is fsync'ed to as its case ends (`.<table>.partial.jsonl`,
what --resume continues), and TableWriter, which writes the table from the journal in case
order to a temporary file renamed into place; is_sweep_table recognises an earlier table (the
only existing file a sweep may replace)."""

from __future__ import annotations

import contextlib
import csv
import functools
import itertools
import json
import math
import os
import tempfile
import time
from collections.abc import Iterable, Iterator
from pathlib import Path

import click
import numpy as np

from ...report import outputs

# Seconds between fsyncs of the journal: rows reach the file (and survive a kill) as each case
# ends; a power loss can lose at most the last SYNC_INTERVAL s of them (resume reruns those).
SYNC_INTERVAL = 1.0

TABLE_HEAD = ("case", "status", "reason")  # the first columns of every table this writes
ROW_BYTES = 4096          # disk estimate per case: its journal line and its table row
JOURNAL = "vom-mj sweep journal"
JOURNAL_FORMAT = 1

# Summary keys (summarize: SI, radians) -> table columns '<what>.<quantity> (<unit>)', named as
# `vom run` names the quantity (docs/outputs.md: head_omega, head_omega_dot, head_alpha/beta/
# gamma on the head's i, j, k, head_rel_<angle>, neck_extension, <joint>_M_<law>,
# neck_F_<law>), angles in degrees. peak.X is the largest |X| over every step, t_peak.X its
# time; min.X and max.X are signed extremes.
_FIXED_COLUMNS = {
    "head_omega_peak": ("peak.head_omega", "rad/s"),
    "head_omega_peak_t": ("t_peak.head_omega", "s"),
    "head_omega_roll_peak": ("peak.head_alpha", "rad/s"),
    "head_omega_pitch_peak": ("peak.head_beta", "rad/s"),
    "head_omega_yaw_peak": ("peak.head_gamma", "rad/s"),
    "head_alpha_peak": ("peak.head_omega_dot", "rad/s^2"),
    "head_alpha_peak_t": ("t_peak.head_omega_dot", "s"),
    "neck_extension_peak": ("peak.neck_extension", "m"),
    "neck_extension_peak_t": ("t_peak.neck_extension", "s"),
    "neck_compression_peak": ("peak.neck_compression", "m"),
    "neck_compression_peak_t": ("t_peak.neck_compression", "s"),
    **{f"head_rel_{a}_{e}": (f"{e}.head_rel_{a}", "deg") for a in ("yaw", "pitch", "roll")
       for e in ("min", "max")},
}


@functools.lru_cache(maxsize=4096)
def table_column(key: str) -> tuple[str, bool]:
    """(table column name with its unit, whether the value is an angle in radians to turn into
    degrees) of a row key; case, status, reason and the 'in.' columns are kept as they are."""
    if key in _FIXED_COLUMNS:
        name, unit = _FIXED_COLUMNS[key]
        return f"{name} ({unit})", unit == "deg"
    if key.startswith("muscle_") and key.endswith("_peak"):
        element = key[len("muscle_"):-len("_peak")]
        return f"peak.muscle_{element} ({'N' if element == 'neck_length' else 'N*m'})", False
    if ".M_" in key and key.endswith("_peak"):
        joint, law = key[:-len("_peak")].split(".M_", 1)
        if joint.endswith("length"):  # the neck length's laws are forces
            return f"peak.{joint[:-len('length')]}neck_F_{law} (N)", False
        return f"peak.{joint}_M_{law} (N*m)", False
    return key, False


def table_row(row: dict) -> dict:
    """A case's row (run_case: summary keys, SI) as the table holds it: columns with units,
    angles in degrees."""
    out = {}
    for key, value in row.items():
        name, angle = table_column(key)
        if angle and isinstance(value, float):
            value = math.degrees(value)
        out[name] = value
    return out


def journal_path(out: str | Path) -> Path:
    """Where the rows of a sweep into `out` are kept while it runs: `.<name>.partial.jsonl`
    beside it (what --resume reads; removed when the table is written)."""
    out = Path(out)
    return out.with_name(f".{out.name}.partial.jsonl")


def is_sweep_table(path: Path) -> bool:
    """An earlier `vom sweep` table (may be replaced): a CSV whose header starts with
    case,status,reason, or a Parquet file whose first columns are those."""
    try:
        if path.suffix == ".parquet":
            import pyarrow.parquet as pq

            return pq.read_schema(path).names[:3] == list(TABLE_HEAD)
        with open(path, "rb") as fh:
            return fh.read(64).startswith(",".join(TABLE_HEAD).encode() + b",")
    except Exception:  # noqa: BLE001 (unreadable, not Parquet, no pyarrow: not ours)
        return False


def _check_suffix(out: Path) -> None:
    if out.suffix not in (".csv", ".parquet"):
        raise click.BadParameter(f"{out}: the table is written as .csv or .parquet",
                                 param_hint="--out")
    if out.suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise click.BadParameter(f"{out}: Parquet needs pyarrow (pip install pyarrow); "
                                     "use a .csv name", param_hint="--out") from None


def _umask() -> int:
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return 0o022


def _fsync_dir(folder: Path) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view):]


def _scan_journal(path: Path) -> tuple[dict, Iterator[tuple[int, dict]]]:
    """(header, iterator of (byte offset, row)) of a journal; the iterator stops before a last
    line cut short by a kill. OutputError when it is not a journal or a line is damaged."""
    with open(path, "rb") as fh:
        first = fh.readline()
    try:
        header = json.loads(first) if first.endswith(b"\n") else None
    except ValueError:
        header = None
    if not isinstance(header, dict) or header.get("journal") != JOURNAL:
        raise outputs.OutputError(f"{path}: not a vom-mj sweep journal (or its first line is "
                                  "damaged); remove it to start the sweep over")

    def rows():
        with open(path, "rb") as fh:
            fh.seek(len(first))
            offset, number = len(first), 1
            for line in fh:
                number += 1
                if not line.endswith(b"\n"):
                    return  # the write a kill interrupted: that case runs again
                try:
                    row = json.loads(line)
                    case = row["case"]
                    if isinstance(case, bool) or not isinstance(case, int) or case < 0:
                        raise ValueError(case)
                except (ValueError, KeyError, TypeError):
                    raise outputs.OutputError(f"{path}: line {number} is damaged; remove the "
                                              "file to start the sweep over") from None
                yield offset, row
                offset += len(line)

    return header, rows()


class TableWriter:
    """Rows journaled as they come, the table written from the journal at the end.

    Every row goes at once to the journal `.<table>.partial.jsonl` beside the table (one JSON
    line written to the file as the case ends; fsync'ed at most every SYNC_INTERVAL s), whose first line names the sweep (`identity`). `close` writes
    the table (CSV, or Parquet by the suffix) in case order with the union of all columns in
    order of first appearance (so the table does not depend on the order the cases finished
    in, nor on interruptions), to a temporary file renamed into place, and then removes the
    journal. resume: continue an existing journal of the same identity (its rows are kept, a
    last line cut short by a kill is dropped); without it an existing journal is refused.
    total: the number of cases (0..total-1) the table must hold, or None: whatever was written.
    The caller holds the output's lock (run_sweep)."""

    def __init__(self, out: Path, identity: str = "", total: int | None = None,
                 resume: bool = False, spec: str = ""):
        self.out = Path(out)
        _check_suffix(self.out)
        self.journal = journal_path(self.out)
        self.identity, self.total = identity, total
        self.count = 0      # rows in the journal (resumed and this run's)
        self.resumed = 0    # of which read back from an earlier run
        self.failed = 0     # failed cases in the table (after close)
        self._done = np.zeros(total or 0, dtype=bool)
        self._fd: int | None = None
        self._synced = -math.inf   # monotonic time of the journal's last fsync
        self.out.parent.mkdir(parents=True, exist_ok=True)
        if os.path.lexists(self.journal):
            self._reopen(resume, spec)
        else:
            self._create(spec)

    # the journal

    def _create(self, spec: str) -> None:
        header = {"journal": JOURNAL, "format": JOURNAL_FORMAT, "identity": self.identity,
                  "spec": spec, "cases": self.total}
        try:
            self._fd = os.open(self.journal, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_CLOEXEC,
                               0o644)
            _write_all(self._fd, json.dumps(header).encode() + b"\n")
            os.fsync(self._fd)
        except OSError as exc:
            self._abandon_fd()
            with contextlib.suppress(OSError):
                os.unlink(self.journal)
            raise OSError(exc.errno, exc.strerror, str(self.journal)) from None
        _fsync_dir(self.journal.parent)

    def _reopen(self, resume: bool, spec: str) -> None:
        header, rows = _scan_journal(self.journal)
        same = header.get("identity") == self.identity
        if not resume:
            which = ("this sweep" if same else
                     f"a different sweep ({header.get('spec') or 'another spec'})")
            raise outputs.OutputError(
                f"--out {self.out}: an interrupted run of {which} into this table left its "
                f"finished cases in {self.journal}; "
                + ("pass --resume to continue it, or remove that file to start over" if same
                   else "remove that file to start over, or choose another --out"))
        if not same:
            raise outputs.OutputError(
                f"--resume: {self.journal} belongs to a different sweep "
                f"({header.get('spec') or 'another spec'}: the sweep file's text, its "
                "scenario file, --path, float32 MuJoCo Warp against float64 or the vom-mj "
                "version differ), so its rows cannot be "
                "part of this table; remove it to start over, or choose another --out")
        with contextlib.closing(rows):
            for _, row in rows:
                case = row["case"]
                if case < len(self._done) and not self._done[case]:
                    self._done[case] = True
                    self.count += 1
        size = self._complete_size()  # every complete line: a last one cut short is dropped
        self.resumed = self.count
        try:
            self._fd = os.open(self.journal, os.O_WRONLY | os.O_CLOEXEC)
            os.ftruncate(self._fd, size)
            os.lseek(self._fd, 0, os.SEEK_END)
        except OSError as exc:
            self._abandon_fd()
            raise OSError(exc.errno, exc.strerror, str(self.journal)) from None

    def _complete_size(self) -> int:
        """The length of the journal up to its last newline."""
        with open(self.journal, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            pos = size
            while pos > 0:
                step = min(65536, pos)
                fh.seek(pos - step)
                block = fh.read(step)
                k = block.rfind(b"\n")
                if k >= 0:
                    return pos - step + k + 1
                pos -= step
        return 0

    def todo(self) -> list[int]:
        """The cases still to run (all of 0..total-1 not in the journal)."""
        return [int(i) for i in np.flatnonzero(~self._done)]

    def write(self, rows: Iterable[dict]) -> None:
        """Journal `rows` (run_case rows; stored in table form) and make them durable."""
        data = []
        for row in rows:
            data.append(json.dumps(table_row(row)).encode() + b"\n")
            case = row["case"]
            if case < len(self._done):
                self._done[case] = True
        try:
            # os.write hands the rows to the kernel at once: they survive any end of this
            # process (SIGKILL included). fsync, which makes them survive a power loss too,
            # costs ~3.5 ms here and so runs at most every SYNC_INTERVAL s (and at close).
            _write_all(self._fd, b"".join(data))
            now = time.monotonic()
            if now - self._synced >= SYNC_INTERVAL:
                os.fsync(self._fd)
                self._synced = now
        except OSError as exc:
            raise OSError(exc.errno, exc.strerror, str(self.journal)) from None
        self.count += len(data)

    def _abandon_fd(self) -> None:
        if self._fd is not None:
            with contextlib.suppress(OSError):
                os.fsync(self._fd)
            with contextlib.suppress(OSError):
                os.close(self._fd)
            self._fd = None

    def discard(self) -> None:
        """After a failure: close the journal; remove it if it holds no row (nothing to
        resume). The rows of finished cases stay for --resume."""
        self._abandon_fd()
        if self.count == 0:
            with contextlib.suppress(OSError):
                os.unlink(self.journal)

    # the table

    def _index(self) -> tuple[list[str], np.ndarray]:
        """Columns in order of first appearance in case order, and the journal offset of
        every case's row in case order (the first, if a case was journaled twice): 8 bytes a
        case, whatever order the rows came in."""
        _, rows = _scan_journal(self.journal)
        first: dict[str, tuple[int, int]] = {}
        where = np.full(self.total or 0, -1, dtype=np.int64)
        with contextlib.closing(rows):
            for offset, row in rows:
                case = row["case"]
                if self.total is not None and case >= self.total:
                    continue  # a case beyond this run's --limit
                if case >= len(where):  # total None: grow
                    where = np.concatenate([where, np.full(max(case + 1 - len(where),
                                                               len(where)), -1, np.int64)])
                if where[case] >= 0:
                    continue
                where[case] = offset
                for pos, key in enumerate(row):
                    if key not in first or (case, pos) < first[key]:
                        first[key] = (case, pos)
        missing = np.flatnonzero(where < 0)
        if self.total is not None and len(missing):
            raise RuntimeError(f"{self.journal}: {len(missing)} cases missing (first: case "
                               f"{int(missing[0])})")
        columns = sorted(first, key=first.__getitem__)
        return columns, where[where >= 0]

    def _rows(self, where: np.ndarray) -> Iterator[dict]:
        with open(self.journal, "rb") as fh:
            for offset in where:
                fh.seek(int(offset))
                yield json.loads(fh.readline())

    def close(self) -> Path:
        """Write the table from the journal (temporary file, fsync, rename), then remove the
        journal; returns the table's path."""
        self._abandon_fd()
        cols, where = self._index()
        fd, name = tempfile.mkstemp(prefix=f".{self.out.name}.tmp-", dir=self.out.parent)
        tmp = Path(name)
        try:
            with os.fdopen(fd, "w", newline="", encoding="utf-8") as f:
                os.fchmod(f.fileno(), 0o666 & ~_umask())  # as open() makes it (mkstemp: 0600)
                self.failed = self._write_table(f, tmp, cols, where)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, self.out)
        except OSError as exc:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise OSError(exc.errno, exc.strerror, exc.filename or str(self.out)) from None
        except BaseException:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise
        _fsync_dir(self.out.parent)
        self.count = len(where)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(self.journal)
        _fsync_dir(self.out.parent)
        return self.out

    def _write_table(self, f, tmp: Path, cols: list[str], where: np.ndarray) -> int:
        failed = 0
        if self.out.suffix == ".csv":
            w = csv.DictWriter(f, fieldnames=cols, restval="")
            w.writeheader()
            for row in self._rows(where):
                failed += row["status"] != "ok"
                w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v)
                            for k, v in row.items()})
            return failed
        import pyarrow as pa
        import pyarrow.parquet as pq

        writer = None
        rows = self._rows(where)
        while batch := list(itertools.islice(rows, 1024)):
            failed += sum(r["status"] != "ok" for r in batch)
            table = pa.Table.from_pylist([{c: r.get(c) for c in cols} for r in batch])
            if writer is None:
                schema = table.schema
                writer = pq.ParquetWriter(str(tmp), schema)
            writer.write_table(table.cast(schema))
        if writer is not None:
            writer.close()
        return failed
