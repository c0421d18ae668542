# Objects of config synth.objects: their true mesh (ground truth for synth and the benchmarks), a
# procedural shape or the user's mesh file in raw/<name>/ repaired into a closed simulation mesh
# (hoic/synth/mesh_input.py; its report raw/<name>/mesh_repair.json). The mesh file is an input,
# so an edit of it re-runs the rule; params: the object's own entry only.
rule demo_mesh:
    input:
        demo_mesh_source,
    output:
        "raw/{demo}/mesh.obj",
    params:
        entry=lambda w: config["synth"]["objects"][w.demo],
    resources:
        **rule_resources("demo_mesh", config),
    log:
        "logs/demo_mesh/{demo}.log",
    conda:
        "../envs/hoic.yaml"
    script:
        "../stages/demo_mesh.py"


# A simulated, rendered and labelled capture of a synth.objects entry (hoic/synth). The whole folder is
# written next to its place and renamed in at the end; intrinsics.json is its last file. params: the
# synth settings with this object's entry and this capture's duration only (synth_params).
rule synth:
    input:
        mesh="raw/{demo}/mesh.obj",
        yaml="raw/{demo}/object.yaml",
    output:
        "raw/{demo}/{cap}/intrinsics.json",
    params:
        seed=config["seed"],
        synth=synth_params,
    resources:
        **rule_resources("synth", config),
    log:
        "logs/synth/{demo}/{cap}.log",
    benchmark:
        "logs/synth/{demo}/{cap}.benchmark.tsv"
    conda:
        "../envs/hoic.yaml"
    script:
        "../stages/synth.py"
