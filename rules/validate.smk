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
        "../envs/hoic.yaml"
    script:
        "../stages/validate.py"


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
        "../envs/hoic.yaml"
    script:
        "../stages/validate.py"
