# Rules: refinement.
# The policy rolled deterministically over a test capture's kinematic sequence (hoic/refine/offline.py),
# in the reconstructed object model the kinematic object poses refer to.
# The simulation's sections (env, rewards, contact_model) come with the policy (its bundle,
# hoic.learn.train.policy_config): the rule reads only what refinement itself is configured by.
def refine_params(cfg):
    return dict(table_height=cfg["package"]["table_height"], refine=cfg["refine"])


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
