"""The evaluation rules through the real Snakefile: trajectories of a test capture ->
results/<obj>/metrics.{csv,md,png} and the capture's recording; and the metrics tables."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml
from builders import write_eval_capture, write_eval_object, write_object_yaml

from hoic.capture import save_npz, write_json
from hoic.eval.evaluate import COLUMNS
from hoic.eval.metrics_table import PAPER_METHODS, markdown_text, read_metrics_csv, write_metrics

REPO = Path(__file__).resolve().parents[1]


def _row(method, cap, **vals):
    row = {c: float("nan") for c in COLUMNS}
    row.update(method=method, capture=cap, **vals)
    return row


def test_tables_have_the_paper_columns_and_numbers(tmp_path):
    rows = [
        _row(
            "kinematic",
            "test_000",
            ape_px=12.0,
            obj_iou=70.0,
            phys_pct=50.0,
            pen_mm=2.0,
            hand_smo=90.0,
            obj_smo=80.0,
        ),
        _row(
            "hoic",
            "test_000",
            ape_px=13.0,
            obj_iou=72.0,
            phys_pct=90.0,
            pen_mm=1.5,
            hand_smo=70.0,
            obj_smo=60.0,
        ),
        _row(
            "hoic",
            "test_001",
            ape_px=11.0,
            obj_iou=74.0,
            phys_pct=80.0,
            pen_mm=1.0,
            hand_smo=60.0,
            obj_smo=50.0,
        ),
    ]
    out = [tmp_path / f"metrics.{e}" for e in ("csv", "md", "png")]
    write_metrics("box", rows, *out)
    header = out[0].read_text().splitlines()[0]
    assert header == ",".join(COLUMNS)
    back = read_metrics_csv(out[0])
    assert [r["method"] for r in back] == ["kinematic", "hoic", "hoic"]
    assert back[1]["phys_pct"] == pytest.approx(90.0) and np.isnan(back[1]["fingertip_err_mm"])
    md = out[1].read_text()
    assert "91.06" in md and "59.56" in md  # the paper's box numbers for reference
    phys_line = next(line for line in md.splitlines() if line.startswith("| Phys."))
    assert "| 50.00 | **85.00** |" in phys_line  # kinematic, then hoic = mean of its two captures (best)
    assert out[2].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "(paper)" not in markdown_text("mug", rows)  # no paper numbers for other objects
    assert not list(tmp_path.glob(".*tmp"))
    # the rotation error's symmetry handling is stated (evaluations that came with an alignment)
    assert "symmetries" not in md
    sym_rows = [{**r, "obj_symmetries": 4, "obj_symmetry_tol_mm": 1.31} for r in rows]
    assert "the true shape's 4 rotation symmetries (decided at 1.31 mm" in markdown_text("box", sym_rows)


def test_tables_put_the_methods_in_table2_order(tmp_path):
    # rows as they may come (per capture, ablations first): columns kinematic, heuristic, hoic, then the rest
    rows = [
        _row("ablation_no_cm", "test_000", phys_pct=70.0, resets=3.0, comp_pct=12.0),
        _row("hoic", "test_000", phys_pct=90.0, resets=1.0, comp_pct=4.0),
        _row("heuristic", "test_000", phys_pct=80.0),
        _row("kinematic", "test_000", phys_pct=50.0),
        _row("ablation_pcm", "test_000", phys_pct=85.0, resets=2.0, comp_pct=6.0),
        _row("hoic", "test_001", phys_pct=92.0, resets=0.0, comp_pct=2.0),
    ]
    out = [tmp_path / f"metrics.{e}" for e in ("csv", "md", "png")]
    write_metrics("box", rows, *out)
    md = out[1].read_text().splitlines()
    order = ["kinematic", "heuristic", "hoic", "ablation_no_cm", "ablation_pcm"]
    head = next(line for line in md if line.startswith("| box |"))
    assert head == "| box | " + " | ".join([*order, *PAPER_METHODS]) + " |"
    resets = next(line for line in md if line.startswith("| Resets (count) ↓"))
    assert "| - | - | **0.50** | 3.00 | 2.00 |" in resets  # hoic: mean of 1 and 0 resets; no count: "-"
    virtual = next(line for line in md if line.startswith("| Virtual force (% of mg) ↓"))
    assert "| - | - | **3.00** | 12.00 | 6.00 |" in virtual
    per_capture = [line.split(" | ")[0][2:] for line in md[md.index("Per capture:") + 4 :]]
    assert per_capture == ["kinematic", "heuristic", "hoic", "hoic", "ablation_no_cm", "ablation_pcm"]
    back = read_metrics_csv(out[0])
    assert [r["method"] for r in back] == [r["method"] for r in rows]  # the CSV keeps the rows' order
    assert np.isnan(back[2]["resets"]) and back[1]["comp_pct"] == pytest.approx(4.0)
    assert out[0].read_text().splitlines()[3].endswith(",,")  # kinematic: resets, comp_pct empty


@pytest.mark.slow
def test_metrics_and_recording_rules(tmp_path):
    """snakemake results/<obj>/metrics.csv from a tracked + refined test capture (no training)."""
    T = 5
    pose = np.zeros((T, 26))
    pose[:, :3] = [0.0, -0.05, 0.15]
    obj_pose = np.tile([0.0, 0.0, 0.019, 1.0, 0.0, 0.0, 0.0], (T, 1))
    # the true mesh is the box itself: the reconstructed frame is the true one shifted by 2 mm in x
    write_object_yaml(tmp_path / "raw" / "thing", test_captures=["cap_000"], mesh="mesh.obj")
    true_pose = obj_pose + [0.002, 0, 0, 0, 0, 0, 0]
    cap = write_eval_capture(tmp_path / "raw" / "thing" / "cap_000", T, labels={"object_pose": true_pose})
    # the stages before these rules ran: validation first (its markers are older than what follows)
    for marker in ("work/thing/cap_000/validated.txt", "work/thing/validated.txt"):
        (tmp_path / marker).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / marker).write_text("ok\n")
    obj = write_eval_object(tmp_path / "work" / "thing" / "object")
    shutil.copy(obj / "mesh.obj", tmp_path / "raw" / "thing" / "mesh.obj")
    write_json(obj / "object_from_true.json", {"object_from_true": np.eye(4).tolist()})
    save_npz(
        tmp_path / "work" / "thing" / "cap_000" / "kinematic.npz",
        hand_pose=pose,
        object_pose=obj_pose,
        world_from_camera=np.eye(4),
        fps=np.float64(30.0),
    )
    save_npz(
        tmp_path / "results" / "thing" / "cap_000" / "refined.npz",
        hand_pose=pose,
        object_pose=obj_pose,
        resets=np.zeros(T, bool),
    )
    shutil.copy(REPO / "config.yaml", tmp_path / "config.yaml")
    cfg = yaml.safe_load((tmp_path / "config.yaml").read_text())
    cfg["record"]["point_stride"] = 8
    cfg["package"]["source"] = "kinematic"  # refine from kinematic.npz: the refined file above stands
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(cfg))
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [
        sys.executable,
        "-m",
        "snakemake",
        "-s",
        str(REPO / "Snakefile"),
        "-d",
        str(tmp_path),
        "-c1",
        "results/thing/metrics.csv",
    ]
    r = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]
    rows = read_metrics_csv(tmp_path / "results" / "thing" / "metrics.csv")
    assert [(r["method"], r["capture"]) for r in rows] == [
        ("kinematic", "cap_000"),
        ("heuristic", "cap_000"),
        ("hoic", "cap_000"),
    ]
    assert rows[0]["phys_pct"] == pytest.approx(100.0)  # the box rests on the table, the hand is clear
    assert rows[1]["phys_pct"] == pytest.approx(100.0)  # and still does, settled, in the heuristic row
    assert rows[0]["obj_pos_err_mm"] == pytest.approx(2.0)
    assert rows[0]["obj_rot_err_deg"] == pytest.approx(0.0)
    assert (tmp_path / "results" / "thing" / "cap_000.rrd").stat().st_size > 0
    assert (tmp_path / "results" / "thing" / "metrics.md").is_file()
    assert (tmp_path / "logs" / "evaluate" / "thing" / "cap_000_hoic.log").is_file()
    assert cap.is_dir()
