# HOIC pipeline: raw RGBD captures -> kinematic tracking -> object model -> dataset -> PPO policy
# -> refinement -> metrics and rerun recordings. Rules declare files; stages/ scripts call hoic/.
from pathlib import Path

from hoic.ablation import is_main, variant_config
from hoic.capture import list_captures, load_object_yaml
from hoic.config import train_config, validate
from hoic.resources import CLUSTER_THREADS, rule_resources  # resources: of every rule (cluster runs)

configfile: "config.yaml"


validate(config)

DEMO_OBJECTS = sorted(config["synth"]["objects"])
RAW = Path("raw")


def objects():
    """Every object folder in raw/ (demo objects and user objects alike)."""
    return sorted(p.name for p in RAW.iterdir() if (p / "object.yaml").is_file())


def captures(obj):
    """Capture names of an object: planned ones for demo objects, found folders otherwise."""
    if obj in DEMO_OBJECTS:
        return sorted(config["synth"]["captures"])
    return list_captures(RAW / obj)


def test_captures(obj):
    return load_object_yaml(RAW / obj)["test_captures"]


def train_captures(obj):
    return [c for c in captures(obj) if c not in test_captures(obj)]


wildcard_constraints:
    obj=r"[A-Za-z0-9_\-]+",
    cap=r"[A-Za-z0-9_\-]+",
    demo="|".join(DEMO_OBJECTS) or "^$",


# Every object in raw/ (the demo objects box, bottle, banana and any object dropped in) to its
# metrics table and recordings. Ablations are their own target: results/<obj>/ablation.csv.
rule all:
    input:
        expand("results/{obj}/metrics.csv", obj=objects()),


# Demo objects only: the procedural true mesh (ground truth for synth and the benchmarks).
rule demo_mesh:
    output:
        "raw/{demo}/mesh.obj",
    params:
        shape=lambda w: config["synth"]["objects"][w.demo],
    resources:
        **rule_resources("demo_mesh", config),
    log:
        "logs/demo_mesh/{demo}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/demo_mesh.py"


# Demo objects only: a simulated, rendered and labelled capture (hoic/synth). The whole folder is
# written next to its place and renamed in at the end; intrinsics.json is its last file.
rule synth:
    input:
        mesh="raw/{demo}/mesh.obj",
        yaml="raw/{demo}/object.yaml",
    output:
        "raw/{demo}/{cap}/intrinsics.json",
    params:
        seconds=lambda w: config["synth"]["captures"][w.cap],
        seed=config["seed"],
        synth=config["synth"],
    resources:
        **rule_resources("synth", config),
    log:
        "logs/synth/{demo}/{cap}.log",
    benchmark:
        "logs/synth/{demo}/{cap}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/synth.py"


# Every stage reads validated input: a capture is checked (object.yaml, intrinsics, every frame
# decoded) before it is tracked; the object (its object.yaml, capture list and test captures) before
# its object model, dataset and metrics.
rule validate_capture:
    input:
        intrinsics="raw/{obj}/{cap}/intrinsics.json",
        meta="raw/{obj}/object.yaml",
    output:
        "work/{obj}/{cap}/validated.txt",
    resources:
        **rule_resources("validate_capture", config),
    log:
        "logs/validate/{obj}/{cap}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/validate.py"


rule validate_raw:
    input:
        meta="raw/{obj}/object.yaml",
        captures=lambda w: expand("work/{obj}/{cap}/validated.txt", obj=w.obj, cap=captures(w.obj)),
    output:
        "work/{obj}/validated.txt",
    resources:
        **rule_resources("validate_raw", config),
    log:
        "logs/validate/{obj}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/validate.py"


# ---------------------------------------------------------------- kinematic estimator and object model
# DAG: track (per capture: hand + object in the capture's own object frame, key frames for fusion)
# -> object (per object: captures registered to one canonical frame, fused mesh, CoACD, MJCF)
# -> kinematic (per capture: object poses in the canonical mesh frame).
rule track:
    input:
        intrinsics="raw/{obj}/{cap}/intrinsics.json",
        meta="raw/{obj}/object.yaml",
        validated="work/{obj}/{cap}/validated.txt",
    output:
        track="work/{obj}/{cap}/track.npz",
        fusion="work/{obj}/{cap}/fusion.npz",
    params:
        tracking=config["tracking"],
        seed=config["seed"],
    resources:
        **rule_resources("track", config),
    log:
        "logs/track/{obj}/{cap}.log",
    benchmark:
        "logs/track/{obj}/{cap}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/track.py"


rule object:
    input:
        fusion=lambda w: expand("work/{obj}/{cap}/fusion.npz", obj=w.obj, cap=captures(w.obj)),
        meta="raw/{obj}/object.yaml",
        validated="work/{obj}/validated.txt",
    output:
        xml="work/{obj}/object/object.xml",
        mesh="work/{obj}/object/mesh.obj",
        frames="work/{obj}/object/frames.json",
    params:
        object_model=config["object_model"],
        seed=config["seed"],
    resources:
        **rule_resources("object", config),
    log:
        "logs/object/{obj}.log",
    benchmark:
        "logs/object/{obj}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/object.py"


rule kinematic:
    input:
        track="work/{obj}/{cap}/track.npz",
        frames="work/{obj}/object/frames.json",
    output:
        "work/{obj}/{cap}/kinematic.npz",
    resources:
        **rule_resources("kinematic", config),
    log:
        "logs/kinematic/{obj}/{cap}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/kinematic.py"


# Evaluation only: the reconstructed mesh registered to the object's true mesh (object_from_true),
# for the object 3-D errors of rule evaluate and benchmarks/tracking.py. Not used by any tracking rule.
rule align_true:
    input:
        mesh="work/{obj}/object/mesh.obj",
        true_mesh=lambda w: object_mesh(w),
    output:
        "work/{obj}/object/object_from_true.json",
    params:
        seed=config["seed"],
    resources:
        **rule_resources("align_true", config),
    log:
        "logs/align_true/{obj}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/align_true.py"


# Contact-aware references (hoic/heuristic.py): the kinematic output smoothed, resting on the table,
# fingers closed onto the held object, contact forces solved. The "heuristic" method of metrics.csv
# and, with package.source: heuristic, what training and refinement imitate.
rule heuristic:
    input:
        kinematic="work/{obj}/{cap}/kinematic.npz",
        mesh="work/{obj}/object/mesh.obj",
        object_xml="work/{obj}/object/object.xml",
    output:
        "work/{obj}/{cap}/heuristic.npz",
    params:
        heuristic=config["heuristic"],
        table_height=config["package"]["table_height"],
    resources:
        **rule_resources("heuristic", config),
    log:
        "logs/heuristic/{obj}/{cap}.log",
    benchmark:
        "logs/heuristic/{obj}/{cap}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/heuristic.py"


# ---------------------------------------------------------------- reference dataset and policy
# References: ground truth of synthetic captures (labels.npz, with the true object model) or the
# kinematic tracker's output (with the reconstructed object model), config package.source.
PACKAGE_SOURCE = config["package"]["source"]


def reference_file(obj, cap):
    if PACKAGE_SOURCE == "ground_truth":
        return f"raw/{obj}/{cap}/labels/labels.npz"
    return f"work/{obj}/{cap}/{PACKAGE_SOURCE}.npz"


# What refinement follows on a test capture: the contact-aware reference when training used one,
# else the tracker's output (also for ground-truth training: a test capture has no truth to use).
REFINE_REFERENCE = "work/{obj}/{cap}/heuristic.npz" if PACKAGE_SOURCE == "heuristic" else "work/{obj}/{cap}/kinematic.npz"


def package_inputs(w):
    caps = captures(w.obj)
    if PACKAGE_SOURCE == "ground_truth":  # labels come with the capture (synth or user-made)
        refs = [f"raw/{w.obj}/{c}/intrinsics.json" for c in caps] + [f"work/{w.obj}/validated.txt"]
        xml = f"work/{w.obj}/object_gt/object.xml"
    else:
        refs = [reference_file(w.obj, c) for c in caps]
        xml = f"work/{w.obj}/object/object.xml"
    return {"references": refs, "object_xml": xml}


def object_mesh(w):
    return str(RAW / w.obj / load_object_yaml(RAW / w.obj).get("mesh", "mesh.obj"))


# The true mesh's object model (CoACD parts, object.yaml mass), for ground-truth references.
rule ground_truth_object:
    input:
        mesh=object_mesh,
    output:
        "work/{obj}/object_gt/object.xml",
    params:
        object_model={**config["object_model"], "shrink_mm": config["package"]["ground_truth_shrink_mm"]},
        object_dir=lambda w: str(RAW / w.obj),
        seed=config["seed"],
    resources:
        **rule_resources("ground_truth_object", config),
    log:
        "logs/ground_truth_object/{obj}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/ground_truth_object.py"


rule package:
    input:
        unpack(package_inputs),
    output:
        "work/{obj}/dataset.npz",
    params:
        # ground_truth_shrink_mm is rule ground_truth_object's, not hoic.dataset.package's
        package={k: v for k, v in config["package"].items() if k != "ground_truth_shrink_mm"},
        train=lambda w: {c: reference_file(w.obj, c) for c in train_captures(w.obj)},
        test=lambda w: {c: reference_file(w.obj, c) for c in test_captures(w.obj)},
    resources:
        **rule_resources("package", config),
    log:
        "logs/package/{obj}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/package.py"


# PPO (rsl-rl). Checkpoints are not declared outputs: re-running after a kill resumes from them.
rule train:
    input:
        dataset="work/{obj}/dataset.npz",
    output:
        policy="work/{obj}/policy/exported/policy.pt",
        curve="work/{obj}/policy/curve.png",
    params:
        config=train_config(config),
    threads: workflow.resource_settings.cores or CLUSTER_THREADS["train"]  # -c N: every core; cluster: its own
    resources:
        **rule_resources("train", config),
    log:
        "logs/train/{obj}.log",
    benchmark:
        "logs/train/{obj}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/train.py"


# ---------------------------------------------------------------- refinement
# The policy rolled deterministically over a test capture's kinematic sequence (hoic/refine.py),
# in the reconstructed object model the kinematic object poses refer to.
def refine_params(cfg):
    return dict(
        table_height=cfg["package"]["table_height"],
        env=cfg["env"],
        rewards=cfg["rewards"],
        contact_model=cfg["contact_model"],
        refine=cfg["refine"],
    )


rule refine:
    input:
        kinematic=REFINE_REFERENCE,
        policy="work/{obj}/policy/exported/policy.pt",
        object_xml="work/{obj}/object/object.xml",
    output:
        "results/{obj}/{cap}/refined.npz",
    params:
        **refine_params(config),
    threads: 1
    resources:
        **rule_resources("refine", config),
    log:
        "logs/refine/{obj}/{cap}.log",
    benchmark:
        "logs/refine/{obj}/{cap}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/refine.py"


# ---------------------------------------------------------------- ablations (own target)
# results/<obj>/ablation.csv: one policy per variant of config ablation.variants, trained with the
# main policy's budget; a variant equal to the main configuration is the main policy (hoic/ablation.py).
ABLATION = config["ablation"]["variants"]
ABLATION_CONFIG = {v: variant_config(config, v) for v in ABLATION}
ABLATION_TRAINED = [v for v in ABLATION if not is_main(config, v)]


def variant_policy(obj, v):
    if v in ABLATION_TRAINED:
        return f"work/{obj}/ablation/{v}/policy/exported/policy.pt"
    return f"work/{obj}/policy/exported/policy.pt"


def variant_method(v):
    return f"ablation_{v}" if v in ABLATION_TRAINED else "hoic"


rule train_ablation:
    input:
        dataset="work/{obj}/dataset.npz",
    output:
        policy="work/{obj}/ablation/{variant}/policy/exported/policy.pt",
        curve="work/{obj}/ablation/{variant}/policy/curve.png",
    wildcard_constraints:
        variant="|".join(ABLATION_TRAINED) or "^$",
    params:
        config=lambda w: train_config(ABLATION_CONFIG[w.variant]),
    threads: workflow.resource_settings.cores or CLUSTER_THREADS["train_ablation"]  # -c N: every core; cluster: its own
    resources:
        **rule_resources("train_ablation", config),
    log:
        "logs/train_ablation/{obj}/{variant}.log",
    benchmark:
        "logs/train_ablation/{obj}/{variant}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/train.py"


rule refine_ablation:
    input:
        kinematic=REFINE_REFERENCE,
        policy="work/{obj}/ablation/{variant}/policy/exported/policy.pt",
        object_xml="work/{obj}/object/object.xml",
    output:
        "results/{obj}/ablation/{variant}/{cap}/refined.npz",
    wildcard_constraints:
        variant="|".join(ABLATION_TRAINED) or "^$",
    params:
        **{k: (lambda w, k=k: refine_params(ABLATION_CONFIG[w.variant])[k]) for k in refine_params(config)},
    threads: 1
    resources:
        **rule_resources("refine_ablation", config),
    log:
        "logs/refine_ablation/{obj}/{variant}/{cap}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/refine.py"


rule ablation:
    input:
        evaluations=lambda w: [
            f"results/{w.obj}/{c}/eval_{variant_method(v)}.npz" for v in ABLATION for c in test_captures(w.obj)
        ],
        refined=lambda w: [
            (
                f"results/{w.obj}/ablation/{v}/{c}/refined.npz"
                if v in ABLATION_TRAINED
                else f"results/{w.obj}/{c}/refined.npz"
            )
            for v in ABLATION
            for c in test_captures(w.obj)
        ],
        policies=lambda w: [variant_policy(w.obj, v) for v in ABLATION],
    output:
        "results/{obj}/ablation.csv",
        "results/{obj}/ablation.md",
        "results/{obj}/ablation.png",
    params:
        variants={v: ABLATION[v]["label"] for v in ABLATION},
        captures=lambda w: test_captures(w.obj),
    resources:
        **rule_resources("ablation", config),
    log:
        "logs/ablation/{obj}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/ablation.py"


# ---------------------------------------------------------------- evaluation and recordings
# Methods compared in results/<obj>/metrics.csv: name -> trajectory file of a test capture.
# Ablation variants evaluate through the same rule as methods ablation_<variant> (ablation.csv).
MAIN_METHODS = {
    "kinematic": "work/{obj}/{cap}/kinematic.npz",
    "heuristic": "work/{obj}/{cap}/heuristic.npz",
    "hoic": "results/{obj}/{cap}/refined.npz",
}
EVAL_METHODS = {
    **MAIN_METHODS,
    **{f"ablation_{v}": f"results/{{obj}}/ablation/{v}/{{cap}}/refined.npz" for v in ABLATION_TRAINED},
}


def alignment_file(obj):
    """work/<obj>/object/object_from_true.json when the object has a true mesh (demo objects, or a
    user object whose object.yaml names one), else nothing: its object 3-D errors stay empty."""
    meta = load_object_yaml(RAW / obj)
    if obj in DEMO_OBJECTS or "mesh" in meta:
        return [f"work/{obj}/object/object_from_true.json"]
    return []


rule evaluate:
    input:
        trajectory=lambda w: EVAL_METHODS[w.method].format(obj=w.obj, cap=w.cap),
        kinematic="work/{obj}/{cap}/kinematic.npz",
        capture="raw/{obj}/{cap}/intrinsics.json",
        object_xml="work/{obj}/object/object.xml",
        # objects with a true mesh: the reconstructed-vs-true registration for the object 3-D errors
        alignment=lambda w: alignment_file(w.obj),
    output:
        "results/{obj}/{cap}/eval_{method}.npz",
    wildcard_constraints:
        method="|".join(EVAL_METHODS),
    params:
        metrics=config["metrics"],
    resources:
        **rule_resources("evaluate", config),
    log:
        "logs/evaluate/{obj}/{cap}_{method}.log",
    benchmark:
        "logs/evaluate/{obj}/{cap}_{method}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/evaluate.py"


# The recording (embedded blueprint; ground truth where the capture has labels) and the review video
# beside it: the colour image with the three methods' projections side by side (hoic/record.py).
rule record:
    input:
        capture="raw/{obj}/{cap}/intrinsics.json",
        kinematic="work/{obj}/{cap}/kinematic.npz",
        heuristic="work/{obj}/{cap}/heuristic.npz",
        refined="results/{obj}/{cap}/refined.npz",
        object_xml="work/{obj}/object/object.xml",
        eval_kinematic="results/{obj}/{cap}/eval_kinematic.npz",
        eval_heuristic="results/{obj}/{cap}/eval_heuristic.npz",
        eval_hoic="results/{obj}/{cap}/eval_hoic.npz",
        # objects with a true mesh (as alignment_file): drawn at the labels' object pose
        true_mesh=lambda w: [object_mesh(w)] if alignment_file(w.obj) else [],
    output:
        rrd="results/{obj}/{cap}.rrd",
        video="results/{obj}/{cap}.mp4",
    params:
        record=config["record"],
    resources:
        **rule_resources("record", config),
    log:
        "logs/record/{obj}/{cap}.log",
    benchmark:
        "logs/record/{obj}/{cap}.benchmark.tsv"
    conda:
        "envs/hoic.yaml"
    script:
        "stages/record.py"


rule metrics:
    input:
        evaluations=lambda w: expand(
            "results/{obj}/{cap}/eval_{method}.npz", obj=w.obj, cap=test_captures(w.obj), method=list(MAIN_METHODS)
        ),
        validated="work/{obj}/validated.txt",  # an object with no test capture stops here
        # not read: listed so that the README's one command also writes the recordings
        recordings=lambda w: expand("results/{obj}/{cap}.rrd", obj=w.obj, cap=test_captures(w.obj)),
    output:
        "results/{obj}/metrics.csv",
        "results/{obj}/metrics.md",
        "results/{obj}/metrics.png",
    resources:
        **rule_resources("metrics", config),
    log:
        "logs/metrics/{obj}.log",
    conda:
        "envs/hoic.yaml"
    script:
        "stages/metrics.py"


# The run ends by saying what it made: the metrics table of each object whose results this run
# wrote, with the paths of its recordings and videos.
onsuccess:
    from hoic.record import run_summary

    print(run_summary("results", log))
