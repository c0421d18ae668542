# Rules: reference dataset and policy.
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
