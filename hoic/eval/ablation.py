"""Ablations (paper Tables 1 and 3, Fig. "w/ and w/o compensation"): one policy per variant of the
configuration, trained with the main policy's budget, refined and evaluated like the main one.

``config.yaml`` ``ablation.variants``: name -> {label, overrides}; the overrides (sections env,
contact_model, rewards, train) are merged onto the configuration (``variant_config``, validated against
the schema). A variant whose merged configuration is the main one (SCM and N = 5 by default) *is*
the main policy: it is not trained twice (``is_main``).

``results/<obj>/ablation.csv``: one row per (variant, test capture), columns ``COLUMNS``: the
metrics of ``hoic.eval.evaluate`` plus ``refine_reward`` (mean r_t of the refinement of the test
capture with the final reward definition, the paper's Table 1 quantity on held-out data),
``resets`` (re-initialisations) and ``train_reward`` (mean per-step reward of the last training
iteration). ``ablation.md``: the means per variant; ``ablation.png``: training reward curves.
"""

from __future__ import annotations

import copy
import io
import json
import os
from pathlib import Path

import numpy as np

from hoic import config as config_mod
from hoic.eval import table
from hoic.eval.evaluate import COLUMNS as METRIC_COLUMNS
from hoic.eval.evaluate import PAPER_METRICS

TEXT_COLUMNS = ("variant", "label", "capture")
# resets is one of the metric columns too: kept in its place here, from the variant's refined.npz
COLUMNS = (
    "variant",
    "label",
    *(c for c in METRIC_COLUMNS[1:] if c != "resets"),
    "refine_reward",
    "resets",
    "train_reward",
)
# the paper's numbers on its own recordings (Table 3: box; Table 1: average reward), for reference
PAPER = {
    "no_cm": {"ape_px": 13.57, "obj_iou": 75.85, "phys_pct": 73.37},
    "pcm": {"ape_px": 13.38, "obj_iou": 77.80, "phys_pct": 90.16},
    "scm": {"ape_px": 13.09, "obj_iou": 78.14, "phys_pct": 91.06},
    "n1": {"train_reward": 0.910},
    "n5": {"train_reward": 0.924},
    "n10": {"train_reward": 0.920},
}


def _merge(base: dict, over: dict) -> dict:
    out = copy.deepcopy(base)
    for k, v in over.items():
        out[k] = (
            _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else copy.deepcopy(v)
        )
    return out


def variant_config(config: dict, name: str) -> dict:
    """The whole configuration of variant ``name`` (a new dict), validated; errors name the key."""
    variants = config["ablation"]["variants"]
    if name not in variants:
        raise config_mod.ConfigError(f"ablation.variants: no variant {name!r} (known: {', '.join(variants)})")
    merged = _merge(config, variants[name]["overrides"])
    try:
        return config_mod.validate(merged)
    except config_mod.ConfigError as e:
        raise config_mod.ConfigError(f"ablation.variants.{name}.overrides: {e}") from None


def is_main(config: dict, name: str) -> bool:
    """True when variant ``name`` trains exactly the main policy (all that training reads is the same:
    env, contact model, rewards, train, the seed)."""
    return config_mod.train_config(variant_config(config, name)) == config_mod.train_config(config)


def ablation_row(
    variant: str,
    label: str,
    evaluation_row: dict,
    refined: str | os.PathLike,
    policy_summary: str | os.PathLike,
) -> dict:
    """One ablation.csv row from the variant's evaluation row (``hoic.eval.evaluate.read_row``), its
    refined.npz and its policy's summary.json."""
    with np.load(refined) as z:
        reward = z["reward"] if "reward" in z.files else np.full(1, np.nan)
        resets = int(z["num_resets"]) if "num_resets" in z.files else 0
    last = json.loads(Path(policy_summary).read_text()).get("last", {})
    row = {"variant": variant, "label": label, **{k: evaluation_row[k] for k in METRIC_COLUMNS[1:]}}
    row["refine_reward"] = float(np.nanmean(reward)) if np.isfinite(reward).any() else float("nan")
    row["resets"] = float(resets)
    row["train_reward"] = float(last.get("reward/reward", float("nan")))
    return row


def variant_means(rows: list[dict]) -> dict[str, dict]:
    labels = {r["variant"]: r["label"] for r in rows}
    means = table.group_means(rows, "variant", COLUMNS[3:])
    return {v: {"label": labels[v], **m} for v, m in means.items()}


def csv_text(rows: list[dict]) -> str:
    return table.csv_text(rows, COLUMNS, TEXT_COLUMNS)


def markdown_text(obj: str, rows: list[dict]) -> str:
    means = variant_means(rows)
    shown = (*PAPER_METRICS, "refine_reward", "resets", "train_reward")
    lines = [
        f"# Ablations: {obj}",
        "",
        f"Test captures: {', '.join(sorted({r['capture'] for r in rows}))} (means). Every variant is trained "
        "with the main policy's budget. In brackets: the paper's numbers (box, Tables 1 and 3; their "
        "recordings, for reference only).",
        "",
        "| variant | " + " | ".join(shown) + " |",
        "|" + "---|" * (len(shown) + 1),
    ]
    for v, m in means.items():
        paper = PAPER.get(v, {}) if obj == "box" or v.startswith("n") else {}
        cells = [f"{table.fmt(m[k], 3)}" + (f" ({paper[k]})" if k in paper else "") for k in shown]
        lines.append(f"| {m['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def curves_png(obj: str, curves: dict[str, list[tuple[int, float]]]) -> bytes:
    """Training curves (mean per-step reward per iteration), one line per variant label."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for label, pts in curves.items():
        if pts:
            it, val = zip(*pts, strict=True)
            ax.plot(it, val, label=label)
    ax.set_xlabel("PPO iteration")
    ax.set_ylabel("mean reward per step")
    ax.set_title(f"{obj}: training curves of the ablation variants")
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    return buf.getvalue()


def write_ablation(obj: str, rows: list[dict], curves: dict, out_csv, out_md, out_png) -> None:
    """ablation.csv, ablation.md and ablation.png, each atomically."""
    table.write_outputs(
        out_csv, out_md, out_png, csv_text(rows), markdown_text(obj, rows), curves_png(obj, curves)
    )


def read_ablation_csv(path: str | os.PathLike) -> list[dict]:
    return table.read_csv(path, TEXT_COLUMNS)
