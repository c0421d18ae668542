# Rules: kinematic estimator and object model.
# DAG: track (per capture: hand + object in the capture's own object frame, key frames for fusion)
# -> object (per object: captures registered to one canonical frame, fused mesh, CoACD, MJCF)
# -> kinematic (per capture: object poses in the canonical mesh frame; refit to the object model when
#    kinematic.enabled).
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
        "../envs/hoic.yaml"
    script:
        "../stages/track.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/object.py"


rule kinematic:
    input:
        track="work/{obj}/{cap}/track.npz",
        frames="work/{obj}/object/frames.json",
        mesh="work/{obj}/object/mesh.obj",
        intrinsics="raw/{obj}/{cap}/intrinsics.json",  # the capture's depth: the refit's observations
    output:
        "work/{obj}/{cap}/kinematic.npz",
    params:
        kinematic=config["kinematic"],
        seed=config["seed"],
    resources:
        **rule_resources("kinematic", config),
    log:
        "logs/kinematic/{obj}/{cap}.log",
    conda:
        "../envs/hoic.yaml"
    script:
        "../stages/kinematic.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/align_true.py"


# Contact-aware references (hoic/refine/heuristic.py): the kinematic output smoothed, resting on the table,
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
        "../envs/hoic.yaml"
    script:
        "../stages/heuristic.py"
