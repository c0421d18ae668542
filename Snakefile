# HOIC pipeline: raw RGBD captures -> kinematic tracking -> object model -> dataset -> PPO policy
# -> refinement -> metrics and rerun recordings. Rules declare files (rules/*.smk, one file per stage
# group, in DAG order); stages/ scripts call hoic/; config.yaml drives everything.
from hoic.config import validate

configfile: "config.yaml"


validate(config)


include: "rules/common.smk"


# Every object in raw/ (the demo objects box, bottle, banana and any object dropped in) to its
# metrics table and recordings. Ablations are their own target: results/<obj>/ablation.csv.
rule all:
    input:
        expand("results/{obj}/metrics.csv", obj=objects()),


include: "rules/synth.smk"
include: "rules/validate.smk"
include: "rules/tracking.smk"
include: "rules/learn.smk"
include: "rules/refine.smk"
include: "rules/ablation.smk"
include: "rules/evaluation.smk"


# The run ends by saying what it made: the metrics table of each object whose results this run
# wrote, with the paths of its recordings and videos.
onsuccess:
    from hoic.record import run_summary

    print(run_summary("results", log))
