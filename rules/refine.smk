# Rules: refinement.
# The policy rolled deterministically over a test capture's reference (hoic/refine/offline.py), in the
# reconstructed object model the kinematic object poses refer to; the simulation comes with the policy.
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
        "../envs/hoic.yaml"
    script:
        "../stages/refine.py"
