"""The results tables' one writer and reader (metrics.csv of hoic/eval/metrics_table.py, ablation.csv of
hoic/eval/ablation.py): rows are dicts; text columns stay strings, every other cell is a number written
with 4 decimals, an empty cell meaning "not measurable"; means per group over finite values only;
the csv / md / png trio written atomically."""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Iterable, Sequence

import numpy as np

from hoic import atomic


def finite(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x)


def fmt(x, digits: int = 2) -> str:
    """A number with ``digits`` decimals; "" where it is not a finite number."""
    return f"{x:.{digits}f}" if finite(x) else ""


def group_means(
    rows: list[dict], key: str, columns: Iterable[str], order: Sequence[str] | None = None
) -> dict:
    """``rows[key]`` value -> column -> mean over that group's rows (finite values only; NaN if
    none). Groups in ``order`` (default: as they first come)."""
    columns = list(columns)
    out: dict[str, dict[str, float]] = {}
    for g in order if order is not None else dict.fromkeys(r[key] for r in rows):
        mine = [r for r in rows if r[key] == g]
        out[g] = {}
        for c in columns:
            vals = [r[c] for r in mine if finite(r.get(c))]
            out[g][c] = float(np.mean(vals)) if vals else float("nan")
    return out


def csv_text(rows: list[dict], columns: Sequence[str], text_columns: Sequence[str]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(columns)
    for r in rows:
        w.writerow([r[c] if c in text_columns else fmt(r.get(c), 4) for c in columns])
    return buf.getvalue()


def read_csv(path: str | os.PathLike, text_columns: Sequence[str]) -> list[dict]:
    """A table back into rows (numbers as floats, empty cells as NaN)."""
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [
        {k: (v if k in text_columns else (float(v) if v else float("nan"))) for k, v in r.items()}
        for r in rows
    ]


def write_outputs(csv_path, md_path, png_path, csv_body: str, md_body: str, png_bytes: bytes) -> None:
    """The table's three files, each atomically."""
    atomic.write_text(csv_path, csv_body)
    atomic.write_text(md_path, md_body)
    atomic.write_bytes(png_path, png_bytes)
