# Demo data (hoic/synth). Demo objects only: the procedural true mesh (ground truth for synth and
# the benchmarks).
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
        "../envs/hoic.yaml"
    script:
        "../stages/demo_mesh.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/synth.py"
