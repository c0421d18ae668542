"""results/<obj>/metrics.csv, metrics.md and metrics.png from evaluation rows (paper Table 2).

``metrics.csv`` has one row per (method, test capture) with exactly ``hoic.eval.evaluate.COLUMNS``;
an empty cell means "not measurable here" (no labels, no ground truth, no alignment).
``metrics.md`` is a markdown table like the paper's Table 2: one column per method (mean over the
test captures; ``TABLE2_ORDER`` first, as in the paper, then the others as they come) and, for the
paper's objects, the paper's numbers beside them for reference (their data, their kinematic
tracker: not comparable digit by digit); "-" marks a cell we cannot measure. ``metrics.png`` draws
the same numbers as bar charts, one panel per metric. All three files are written atomically.
"""

from __future__ import annotations

import io
import math
import os

import numpy as np

from hoic.eval import table
from hoic.eval.evaluate import COLUMNS

TEXT_COLUMNS = ("method", "capture")

# metric column -> (label, unit, better) as in the paper's Table 2
METRICS = {
    "ape_px": ("APE", "px", "lower"),
    "obj_iou": ("Obj IoU", "%", "higher"),
    "phys_pct": ("Phys.", "%", "higher"),
    "pen_mm": ("Pen.", "mm", "lower"),
    "hand_smo": ("Hand Smo.", "cm/s^2", "lower"),
    "obj_smo": ("Obj Smo.", "cm/s^2", "lower"),
    "fingertip_err_mm": ("Fingertip err.", "mm", "lower"),
    "obj_pos_err_mm": ("Obj pos. err.", "mm", "lower"),
    "obj_rot_err_deg": ("Obj rot. err.", "deg", "lower"),
    # not in the paper: re-initialisations, and the non-contact force that held the object
    "resets": ("Resets", "count", "lower"),
    "comp_pct": ("Virtual force", "% of mg", "lower"),
}
# the paper's Table 2 reads kinematic tracker, heuristic physics, HOIC from left to right
TABLE2_ORDER = ("kinematic", "heuristic", "hoic")
PAPER_METHODS = ("[Zhang 2021] (paper)", "[Hu 2022] (paper)", "HOIC (paper)")
# Table 2 of the paper (their three test sequences); APE px, IoU %, Phys %, Pen mm, Smo cm/s^2
PAPER_TABLE2 = {
    "box": {
        "ape_px": (12.75, 13.02, 13.09),
        "obj_iou": (76.25, 74.93, 78.14),
        "phys_pct": (59.56, 75.66, 91.06),
        "pen_mm": (2.25, 2.33, 1.57),
        "hand_smo": (87.86, 97.99, 70.28),
        "obj_smo": (85.84, 88.03, 70.72),
    },
    "bottle": {
        "ape_px": (12.18, 13.50, 11.88),
        "obj_iou": (80.94, 80.19, 81.12),
        "phys_pct": (73.12, 95.72, 98.74),
        "pen_mm": (1.97, 1.83, 0.225),
        "hand_smo": (131.3, 139.6, 111.7),
        "obj_smo": (129.6, 129.3, 110.1),
    },
    "banana": {
        "ape_px": (10.53, 11.34, 10.27),
        "obj_iou": (70.01, 73.26, 73.53),
        "phys_pct": (85.86, 91.50, 95.30),
        "pen_mm": (1.39, 1.63, 0.870),
        "hand_smo": (68.28, 79.29, 56.82),
        "obj_smo": (69.67, 68.29, 50.38),
    },
}


def _cell(x, digits: int = 2) -> str:
    """A markdown / figure number; "-" where it is not measurable (a CSV cell stays empty)."""
    return table.fmt(x, digits) or "-"


def method_order(methods) -> list[str]:
    """Distinct method names, ``TABLE2_ORDER`` first (those present), the rest as they first come."""
    names = list(dict.fromkeys(methods))
    return [m for m in TABLE2_ORDER if m in names] + [m for m in names if m not in TABLE2_ORDER]


def method_means(rows: list[dict]) -> dict[str, dict[str, float]]:
    """Method -> metric -> mean over that method's captures (finite values only; NaN if none), the
    methods in ``method_order``."""
    return table.group_means(rows, "method", METRICS, order=method_order(r["method"] for r in rows))


def _symmetry_note(rows: list[dict]) -> list[str]:
    """The line saying how the object rotation error treats the true shape's symmetries."""
    sym = {
        (r["obj_symmetries"], r["obj_symmetry_tol_mm"], r.get("obj_any_rotation", 0))
        for r in rows
        if "obj_symmetry_tol_mm" in r
    }
    if len(sym) != 1:
        return []
    k, tol, any_rotation = sym.pop()
    if any_rotation:
        return [
            "Obj rot. err.: every rotation maps the true shape onto itself (a sphere, decided at "
            f"{tol:.2f} mm): "
            "its rotation is undefined and counts as no error."
        ]
    return [
        f"Obj rot. err.: the closest of the true shape's {k} rotation symmetries (decided at {tol:.2f} mm, "
        "the reconstruction's Chamfer distance to the true mesh: turns it matches itself under to that "
        "accuracy are not errors)."
    ]


def csv_text(rows: list[dict]) -> str:
    return table.csv_text(rows, COLUMNS, TEXT_COLUMNS)


def markdown_text(obj: str, rows: list[dict]) -> str:
    """Table 2 style: metrics as rows, our methods (means over captures) then the paper's columns."""
    means = method_means(rows)
    paper = PAPER_TABLE2.get(obj)
    caps = sorted({r["capture"] for r in rows})
    head = [f"{obj}", *means] + (list(PAPER_METHODS) if paper else [])
    lines = [
        f"# Metrics: {obj}",
        "",
        f"Test captures: {', '.join(caps)} (mean over captures); arrows: better direction; bold: our best; "
        "-: not measurable.",
        "Paper columns: the numbers of the paper's Table 2 on its own recordings, for reference only.",
        *_symmetry_note(rows),
        "Videos (each method's projections on the colour image, side by side) and rerun recordings: "
        + ", ".join(f"[{c}.mp4]({c}.mp4) ([{c}.rrd]({c}.rrd))" for c in caps),
        "",
        "| " + " | ".join(head) + " |",
        "|" + "---|" * len(head),
    ]
    for k, (label, unit, better) in METRICS.items():
        arrow = "↓" if better == "lower" else "↑"
        ours = {m: means[m][k] for m in means if table.finite(means[m][k])}
        best = (min if better == "lower" else max)(ours, key=ours.get) if len(ours) > 1 else None
        cells = [f"{label} ({unit}) {arrow}"] + [
            f"**{table.fmt(means[m][k])}**" if m == best else _cell(means[m][k]) for m in means
        ]
        if paper:
            cells += (
                [table.fmt(v, 3 if v < 1 else 2) for v in paper.get(k, ("",) * 3)] if k in paper else [""] * 3
            )
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "Per capture:", "", "| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    rank = {m: i for i, m in enumerate(means)}
    for r in sorted(rows, key=lambda r: rank[r["method"]]):
        lines.append(
            "| "
            + " | ".join(str(r[c]) if c in ("method", "capture") else _cell(r.get(c)) for c in COLUMNS)
            + " |"
        )
    return "\n".join(lines) + "\n"


def figure_png(obj: str, rows: list[dict]) -> bytes:
    """Bar charts, one panel per metric: our methods, then the paper's (hatched) where known."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    means = method_means(rows)
    paper = PAPER_TABLE2.get(obj, {})
    keys = [k for k in METRICS if any(table.finite(means[m][k]) for m in means)] or list(METRICS)[:6]
    ncol = 3
    nrow = int(math.ceil(len(keys) / ncol))
    fig, axes = plt.subplots(nrow, ncol, figsize=(4.2 * ncol, 3.2 * nrow), squeeze=False)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, k in zip(axes.ravel(), keys, strict=False):
        label, unit, better = METRICS[k]
        names = list(means)
        vals = [means[m][k] for m in names]
        bars = ax.bar(range(len(names)), np.nan_to_num(vals), color=colours[: len(names)])
        for b, v in zip(bars, vals, strict=True):
            ax.annotate(
                _cell(v),
                (b.get_x() + b.get_width() / 2, b.get_height()),
                ha="center",
                va="bottom",
                fontsize=8,
            )
        ticks = names[:]
        if k in paper:
            x0 = len(names)
            ax.bar(range(x0, x0 + 3), paper[k], color="white", edgecolor="grey", hatch="//")
            ticks += ["Zhang21\n(paper)", "Hu22\n(paper)", "HOIC\n(paper)"]
        ax.set_xticks(range(len(ticks)))
        ax.set_xticklabels(ticks, fontsize=7)
        ax.set_title(f"{label} ({unit}), {better} is better", fontsize=9)
    for ax in axes.ravel()[len(keys) :]:
        ax.axis("off")
    fig.suptitle(f"{obj}: metrics over {len({r['capture'] for r in rows})} test capture(s)")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    plt.close(fig)
    return buf.getvalue()


def write_metrics(
    obj: str,
    rows: list[dict],
    out_csv: str | os.PathLike,
    out_md: str | os.PathLike,
    out_png: str | os.PathLike,
) -> None:
    """Write metrics.csv, metrics.md and metrics.png (each atomically)."""
    missing = [c for r in rows for c in COLUMNS if c not in r]
    if missing:
        raise ValueError(
            f"evaluation rows lack columns {sorted(set(missing))} (evaluations from an older version: "
            "re-run the evaluate rule)"
        )
    table.write_outputs(
        out_csv, out_md, out_png, csv_text(rows), markdown_text(obj, rows), figure_png(obj, rows)
    )


def read_metrics_csv(path: str | os.PathLike) -> list[dict]:
    """metrics.csv back into rows (numbers as floats, empty cells as NaN)."""
    return table.read_csv(path, TEXT_COLUMNS)
