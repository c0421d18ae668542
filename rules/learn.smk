# Rules: reference dataset and policy.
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
        "../envs/hoic.yaml"
    script:
        "../stages/ground_truth_object.py"


rule package:
    input:
        unpack(package_inputs),
    output:
        "work/{obj}/dataset.npz",
    params:
        # ground_truth_shrink_mm is rule ground_truth_object's, not hoic.learn.dataset.package's
        package={k: v for k, v in config["package"].items() if k != "ground_truth_shrink_mm"},
        train=lambda w: {c: reference_file(w.obj, c) for c in train_captures(w.obj)},
        test=lambda w: {c: reference_file(w.obj, c) for c in test_captures(w.obj)},
    resources:
        **rule_resources("package", config),
    log:
        "logs/package/{obj}.log",
    conda:
        "../envs/hoic.yaml"
    script:
        "../stages/package.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/train.py"
