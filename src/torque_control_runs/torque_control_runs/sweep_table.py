"""The sweep's table: one CSV file, a row per run, appended one whole line at a time.

Each row is written with one `write` of its full line, then flushed and fsync'ed, so a crash
leaves at most a last line without its newline; `open` cuts such a line off before
appending. The finished runs are the run_ids already in the file: a re-run skips them, so a
run is never in the table twice. Floats are written as Python's repr (exact round trip).
"""

from __future__ import annotations

import csv
import io
import os

from torque_control.errors import TorqueControlError


class Table:
    """`Table(path, columns)`: the rows so far (`rows`, `done` run_ids), `append(row)`."""

    def __init__(self, path: str, columns: tuple):
        self.path, self.columns = path, tuple(columns)
        self.rows: list[dict] = []
        if os.path.exists(path):
            self._read_existing()
        else:
            with open(path, "w", encoding="utf-8", newline="") as f:
                f.write(self._line(dict(zip(self.columns, self.columns))))
                f.flush()
                os.fsync(f.fileno())
        self.done = {r["run_id"] for r in self.rows}

    def _read_existing(self) -> None:
        with open(self.path, "rb") as f:
            data = f.read()
        if data and not data.endswith(b"\n"):  # a line cut by a crash: cut it off
            keep = data.rfind(b"\n") + 1
            with open(self.path, "r+b") as f:
                f.truncate(keep)
            data = data[:keep]
        reader = csv.DictReader(io.StringIO(data.decode("utf-8")))
        if tuple(reader.fieldnames or ()) != self.columns:
            raise TorqueControlError(f"table {self.path}: other columns than a sweep table's "
                                     "(not written by this version?); give another --out")
        self.rows = list(reader)

    def _line(self, row: dict) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow([_text(row.get(c, ""))
                                                       for c in self.columns])
        return buf.getvalue()

    def append(self, row: dict) -> None:
        if row["run_id"] in self.done:  # a retried task's second answer
            return
        with open(self.path, "a", encoding="utf-8", newline="") as f:
            f.write(self._line(row))
            f.flush()
            os.fsync(f.fileno())
        self.done.add(row["run_id"])
        self.rows.append({c: _text(row.get(c, "")) for c in self.columns})


def _text(value) -> str:
    return repr(value) if isinstance(value, float) else str(value)


def read(path: str) -> list[dict]:
    """The rows of a sweep table, as strings."""
    with open(path, encoding="utf-8", newline="") as f:
        return list(csv.DictReader(f))
