"""The durable per-case store of a campaign directory: :class:`Store` (SQLite) and ``runs.parquet``.

Owns ``DIR/store.sqlite`` (WAL, ``synchronous=FULL``) and the atomic compaction to ``DIR/runs.parquet``.
Imports only :mod:`fjms.campaign.config` and :mod:`fjms._io`; must not import the evaluators or the runners
(it stores rows, whatever computed them).
"""

from __future__ import annotations

import json
import os
import sqlite3
import tempfile
from pathlib import Path
from typing import Any, Iterable, Mapping, Sequence

from .._io import fsync_dir, jsonable
from ..errors import ParameterError, StateError
from .config import _integer


_STORE_NAME = "store.sqlite"

_RUNS_NAME = "runs.parquet"


def _prepare_dir(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".probe.", dir=out)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise ParameterError(f"out directory {str(out)!r} is not writable: {exc}") from None


class Store:
    """Durable per-case results of one campaign directory.

    ``DIR/store.sqlite`` (WAL journal, ``synchronous=FULL``: each commit is on disk when it returns) holds
    table ``cases(case_id PRIMARY KEY, row JSON)`` — a case id is stored at most once, so a rerun never
    duplicates a row — and ``attempts(case_id, n)``, the number of times a case was handed to a worker.
    Only the driver writes; workers return rows.
    """

    def __init__(self, out_dir: str | os.PathLike[str]):
        if not isinstance(out_dir, (str, os.PathLike)):
            raise ParameterError(f"out_dir must be a path, got {type(out_dir).__name__}")
        self.dir = Path(out_dir)
        if not self.dir.is_dir():
            raise ParameterError(f"out_dir {str(self.dir)!r} is not an existing directory")
        self.path = self.dir / _STORE_NAME
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
        except sqlite3.Error as exc:
            raise ParameterError(f"cannot open the campaign store {str(self.path)!r}: {exc}") from None
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")
            self._db.execute("CREATE TABLE IF NOT EXISTS cases (case_id INTEGER PRIMARY KEY, row TEXT NOT NULL)")
            self._db.execute(
                "CREATE TABLE IF NOT EXISTS attempts (case_id INTEGER PRIMARY KEY, n INTEGER NOT NULL)"
            )
        except sqlite3.Error as exc:
            self._db.close()
            raise ParameterError(
                f"{str(self.path)!r} is not a usable campaign store ({exc}); use another --out directory"
            ) from None

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _select(self, sql: str) -> list[tuple[Any, ...]]:
        try:
            return self._db.execute(sql).fetchall()
        except sqlite3.Error as exc:
            raise StateError(f"campaign store {str(self.path)!r} cannot be read ({exc})") from None

    def finished_ids(self) -> set[int]:
        return {r[0] for r in self._select("SELECT case_id FROM cases")}

    def attempts(self, ids: Iterable[int]) -> dict[int, int]:
        ids = list(ids)
        out = {i: 0 for i in ids}
        for cid, n in self._select("SELECT case_id, n FROM attempts"):
            if cid in out:
                out[cid] = n
        return out

    def begin_attempt(self, ids: Sequence[int]) -> dict[int, int]:
        """Count one more attempt for each id (durably) and return the new counts."""
        with self._transaction():
            for i in ids:
                self._db.execute(
                    "INSERT INTO attempts(case_id, n) VALUES (?, 1) ON CONFLICT(case_id) DO UPDATE SET n = n + 1",
                    (int(i),),
                )
        return self.attempts(ids)

    def refund_attempt(self, ids: Sequence[int]) -> None:
        """Undo :meth:`begin_attempt` for ids that never reached a worker."""
        with self._transaction():
            for i in ids:
                self._db.execute("UPDATE attempts SET n = n - 1 WHERE case_id = ? AND n > 0", (int(i),))

    def put(self, rows: Sequence[Mapping[str, Any]]) -> int:
        """Store finished rows in one durable transaction; ids already stored are ignored. Returns #new."""
        items = []
        for j, r in enumerate(rows):  # validate all before writing any
            if not isinstance(r, Mapping) or "case_id" not in r:
                raise ParameterError(f"rows[{j}] must be a mapping with a 'case_id' key, got {r!r:.80}")
            cid = _integer(f"rows[{j}]['case_id']", r["case_id"])
            items.append((cid, json.dumps(jsonable(dict(r)), allow_nan=True)))
        new = 0
        with self._transaction():
            for cid, text in items:
                cur = self._db.execute("INSERT OR IGNORE INTO cases(case_id, row) VALUES (?, ?)", (cid, text))
                new += cur.rowcount
        return new

    def rows(self) -> list[dict[str, Any]]:
        return [json.loads(t) for (t,) in self._select("SELECT row FROM cases ORDER BY case_id")]

    def _transaction(self) -> Any:
        db = self._db

        path = self.path

        class _Tx:
            def __enter__(self_inner) -> None:
                try:
                    db.execute("BEGIN IMMEDIATE")
                except sqlite3.Error as exc:
                    raise StateError(f"campaign store {str(path)!r} cannot start a write ({exc})") from None

            def __exit__(self_inner, et: Any, ev: Any, tb: Any) -> bool:
                if et is None:
                    try:
                        db.execute("COMMIT")
                        return False
                    except sqlite3.Error as exc:
                        et, ev = type(exc), exc
                try:
                    db.execute("ROLLBACK")
                except sqlite3.Error:
                    pass
                if issubclass(et, sqlite3.Error):  # disk full, I/O error, locked: nothing of it was committed
                    raise StateError(f"campaign store {str(path)!r} write failed, nothing committed ({ev})") from None
                return False

        return _Tx()

    def frame(self) -> Any:
        """All stored rows as a pandas DataFrame sorted by case_id (columns in first-seen order)."""
        import pandas as pd

        rows = self.rows()
        cols: list[str] = []
        for r in rows:
            for k in r:
                if k not in cols:
                    cols.append(k)
        df = pd.DataFrame(rows, columns=cols)
        if "error" in df:
            df["error"] = df["error"].fillna("").astype(str)
        return df

    def compact(self) -> Path:
        """Write ``DIR/runs.parquet`` atomically (temp file + fsync + os.replace) from the stored rows."""
        import pyarrow as pa
        import pyarrow.parquet as pq

        df = self.frame()
        table = pa.Table.from_pandas(df, preserve_index=False)
        target = self.dir / _RUNS_NAME
        for stale in self.dir.glob(f".{_RUNS_NAME}.*.tmp"):  # left by a driver killed while compacting
            try:
                stale.unlink()
            except OSError:
                pass
        fd, tmp = tempfile.mkstemp(prefix=f".{_RUNS_NAME}.", suffix=".tmp", dir=self.dir)
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
            os.replace(tmp, target)
        except BaseException:
            try:
                os.unlink(tmp)
            except OSError:
                pass
            raise
        fsync_dir(self.dir)
        return target
