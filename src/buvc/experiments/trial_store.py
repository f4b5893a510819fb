"""Where a Monte Carlo campaign keeps its rows: a Parquet file written as trials finish.

One row per trial (:data:`COLUMNS`, from :func:`buvc.experiments.montecarlo.trial`). Rows are
buffered and written as small part files, each atomically (a temporary name, then
a rename), and folded into ``trials.parquet`` when the campaign closes: an
interrupted campaign keeps every finished trial, and a resumed one (whose
:func:`campaign_config` must match the file's) runs only the missing seeds. Needs
pyarrow (``pip install 'buvc[montecarlo]'``), imported when a store is opened.

Examples
--------
>>> COLUMNS[:3]
('seed', 'converged', 'stalled')
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING

from buvc.config.scenario import Scenario
from buvc.errors import MonteCarloError
from buvc.world.localization import describe

if TYPE_CHECKING:
    import pyarrow as pa

__all__ = ["COLUMNS", "FLUSH_ROWS", "FLUSH_SECONDS", "TrialStore", "campaign_config"]

FLUSH_ROWS = 64  # a part file is written after this many rows ...
FLUSH_SECONDS = 2.0  # ... or this long after the previous one
COLUMNS = (  # one trial's row (buvc.experiments.montecarlo.trial), in this order
    "seed",
    "converged",
    "stalled",
    "iterations",
    "settle_iterations",
    "seconds",
    "min_pair_gap",
    "min_clearance",
    "contacts",
    "contact",
    "cost",
    "coverage_cost",
    "mean_position_error",
    "max_localization_error",
)


def campaign_config(scenario: Scenario, overrides: Iterable[str] = ()) -> dict:
    """What identifies a campaign (kept in the Parquet file; ``resume`` checks it)."""
    return {
        "scenario": scenario.name,
        "source": scenario.source,
        "overrides": list(overrides),
        "cell_kind": scenario.cells.kind,
        "localization": describe(scenario.localization),
    }


class TrialStore:
    """Rows of a campaign in ``DIR/trials.parquet``, written as trials finish.

    Rows are buffered and written every :data:`FLUSH_ROWS` rows or
    :data:`FLUSH_SECONDS` seconds as a part file ``DIR/trials.parts/NNNNNN.parquet``
    (written to a temporary name, then renamed, so a part is whole or absent);
    :meth:`close` folds the parts into ``trials.parquet``.

    Parameters
    ----------
    out
        The campaign's folder (created).
    config
        :func:`campaign_config`, stored in the file's metadata.
    resume
        Keep the rows already there (their config must match); otherwise an
        existing ``trials.parquet`` is an error.
    """

    def __init__(self, out: str | Path, config: dict, resume: bool = False):
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise MonteCarloError(
                "writing trials needs pyarrow (pip install 'buvc[montecarlo]')"
            ) from None
        self.out = Path(out)
        self.path = self.out / "trials.parquet"
        self.parts = self.out / "trials.parts"
        self.config = config
        old = self.path.exists() or (self.parts.is_dir() and any(self.parts.glob("*.parquet")))
        if old and not resume:
            raise MonteCarloError(
                f"{self.path} already holds trials: pass --resume to "
                "continue the campaign, or choose another --out"
            )
        self.out.mkdir(parents=True, exist_ok=True)
        self.parts.mkdir(exist_ok=True)
        self._rows: list[dict] = self.read_rows() if old else []
        if old:
            self._check_config()
        self._buffer: list[dict] = []
        self._last = time.monotonic()
        self._next = 1 + max((int(p.stem) for p in self.parts.glob("*.parquet")), default=0)

    def _check_config(self) -> None:
        import pyarrow.parquet as pq

        files = [self.path] if self.path.exists() else sorted(self.parts.glob("*.parquet"))
        meta = pq.read_schema(files[0]).metadata or {}
        old = json.loads(meta.get(b"buvc.experiments.campaign", b"{}"))
        if old != self.config:
            raise MonteCarloError(
                f"{self.path}: cannot resume, the campaign differs "
                f"(file: {json.dumps(old)}; now: {json.dumps(self.config)})"
            )

    @property
    def seeds(self) -> set[int]:
        """Seeds with a stored row."""
        return {int(r["seed"]) for r in self._rows} | {int(r["seed"]) for r in self._buffer}

    def read_rows(self) -> list[dict]:
        """Every stored row (the main file and the parts), one per seed."""
        import pyarrow.parquet as pq

        rows: dict[int, dict] = {}
        files = ([self.path] if self.path.exists() else []) + sorted(self.parts.glob("*.parquet"))
        for f in files:
            for r in pq.read_table(f).to_pylist():
                rows[int(r["seed"])] = r
        return [rows[s] for s in sorted(rows)]

    def add(self, row: dict) -> None:
        """Buffer one row; write a part file when enough rows or time have gone by."""
        self._buffer.append(row)
        if len(self._buffer) >= FLUSH_ROWS or time.monotonic() - self._last >= FLUSH_SECONDS:
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one new part file."""
        self._last = time.monotonic()
        if not self._buffer:
            return
        part = self.parts / f"{self._next:06d}.parquet"
        self._write(part, self._buffer)
        self._next += 1
        self._rows.extend(self._buffer)
        self._buffer = []

    def close(self) -> list[dict]:
        """Flush, fold every part into ``trials.parquet``; return all rows by seed."""
        self.flush()
        rows = self.read_rows()
        self._write(self.path, rows)
        for p in self.parts.glob("*.parquet"):
            p.unlink()
        self.parts.rmdir()
        return rows

    def _write(self, path: Path, rows: list[dict]) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        table = pa.Table.from_pylist([{c: r[c] for c in COLUMNS} for r in rows], schema=_schema())
        table = table.replace_schema_metadata(
            {"buvc.experiments.campaign": json.dumps(self.config)}
        )
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)


def _schema() -> pa.Schema:
    import pyarrow as pa

    types = {
        "seed": pa.int64(),
        "converged": pa.bool_(),
        "stalled": pa.bool_(),
        "iterations": pa.int64(),
        "settle_iterations": pa.int64(),
        "contacts": pa.int64(),
        "contact": pa.bool_(),
    }
    return pa.schema([(c, types.get(c, pa.float64())) for c in COLUMNS])
