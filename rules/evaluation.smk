# Rules: evaluation and recordings.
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
        "../envs/hoic.yaml"
    script:
        "../stages/evaluate.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/record.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/metrics.py"
