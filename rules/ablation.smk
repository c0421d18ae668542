# Rules: ablations (own target).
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
        "../envs/hoic.yaml"
    script:
        "../stages/train.py"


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
        **refine_params(config),  # the variant's env / rewards / contact_model come with its policy
    threads: 1
    resources:
        **rule_resources("refine_ablation", config),
    log:
        "logs/refine_ablation/{obj}/{variant}/{cap}.log",
    conda:
        "../envs/hoic.yaml"
    script:
        "../stages/refine.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/ablation.py"
