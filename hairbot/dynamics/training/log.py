"""The run's log: `RUN_DIR/log.csv` (one row per log interval: step, the losses, the held-out losses when
evaluated, learning rate, gradient norm, samples/s) and its picture `RUN_DIR/loss.png`, both rewritten
atomically at each row. A resumed run keeps the rows up to its checkpoint's step and drops the later ones."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

from hairbot.dynamics.training.plot import draw_loss_curves
from hairbot.files import atomic_write, save_png

LOG_NAME = "log.csv"
"""The CSV log's file name in the run directory."""
PLOT_NAME = "loss.png"
"""The loss-curve picture's file name in the run directory."""
TAIL = ("lr", "grad_norm", "samples_per_s", "elapsed_s")
"""Columns after the losses."""


class RunLog:
    """Rows of log.csv, kept in memory and written whole at each `append`."""

    def __init__(self, run_dir: Path, resume_step: int | None = None):
        self.csv_path = Path(run_dir) / LOG_NAME
        self.png_path = Path(run_dir) / PLOT_NAME
        self.columns: list[str] = []
        self.rows: list[dict[str, float]] = []
        if resume_step is not None and self.csv_path.is_file():
            with open(self.csv_path, newline="") as f:
                reader = csv.DictReader(f)
                self.columns = list(reader.fieldnames or [])
                for row in reader:
                    values = {k: _number(v) for k, v in row.items() if k is not None}
                    if values.get("step", math.inf) <= resume_step:
                        self.rows.append(values)

    def append(self, row: dict[str, float]) -> None:
        """Add one row and rewrite both files (columns: every key seen, ordered `step`, losses, eval_*, TAIL)."""
        self.rows.append(dict(row))
        seen = list(dict.fromkeys([*self.columns, *row]))
        losses = [k for k in seen if k not in TAIL and k != "step" and not k.startswith("eval_")]
        evals = [k for k in seen if k.startswith("eval_")]
        self.columns = ["step", *losses, *evals, *[k for k in TAIL if k in seen]]
        self.write()

    def write(self) -> None:
        buffer = io.StringIO()
        writer = csv.DictWriter(buffer, fieldnames=self.columns, extrasaction="ignore", lineterminator="\n")
        writer.writeheader()
        for row in self.rows:
            writer.writerow({k: _text(row.get(k)) for k in self.columns})
        data = buffer.getvalue().encode()
        atomic_write(self.csv_path, lambda f: f.write(data))
        curves = {
            k: [(r["step"], r[k]) for r in self.rows if _finite(r.get(k))]
            for k in self.columns
            if k != "step" and k not in TAIL
        }
        save_png(self.png_path, draw_loss_curves(curves, title=f"loss ({self.csv_path.parent.name})"))


def _text(value: float | None) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, float) and value.is_integer() and abs(value) < 1e15:
        return str(int(value))
    return f"{value:.6g}" if isinstance(value, float) else str(value)


def _number(text: str | None) -> float:
    try:
        return float(text) if text not in (None, "") else math.nan
    except ValueError:
        return math.nan


def _finite(value: float | None) -> bool:
    return value is not None and math.isfinite(value) and value > 0
