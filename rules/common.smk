# Shared by every rules/*.smk: the validated config's helpers, the object and capture lists of raw/,
# the wildcard constraints. Included first by the Snakefile.
from functools import partial

from hoic import paths
from hoic.capture import load_object_yaml
from hoic.eval.ablation import is_main, variant_config
from hoic.config import train_config
from hoic.resources import CLUSTER_THREADS, rule_resources  # resources: of every rule (cluster runs)

DEMO_OBJECTS = sorted(config["synth"]["objects"])
# raw/ as the rules see it (hoic/paths.py, shared with the hoic command)
objects = paths.objects
captures = partial(paths.captures, synth=config["synth"])
test_captures = paths.test_captures
RAW = paths.RAW
train_captures = partial(paths.train_captures, synth=config["synth"])


# --- used by rules/learn.smk
# References: ground truth of synthetic captures (labels.npz, with the true object model) or the
# kinematic tracker's output (with the reconstructed object model), config package.source.
PACKAGE_SOURCE = config["package"]["source"]


def reference_file(obj, cap):
    if PACKAGE_SOURCE == "ground_truth":
        return f"raw/{obj}/{cap}/labels/labels.npz"
    return f"work/{obj}/{cap}/{PACKAGE_SOURCE}.npz"


# What refinement follows on a test capture: the contact-aware reference when training used one,
# else the tracker's output (also for ground-truth training: a test capture has no truth to use).
REFINE_REFERENCE = "work/{obj}/{cap}/heuristic.npz" if PACKAGE_SOURCE == "heuristic" else "work/{obj}/{cap}/kinematic.npz"


def package_inputs(w):
    caps = captures(w.obj)
    if PACKAGE_SOURCE == "ground_truth":  # labels come with the capture (synth or user-made)
        refs = [f"raw/{w.obj}/{c}/intrinsics.json" for c in caps] + [f"work/{w.obj}/validated.txt"]
        xml = f"work/{w.obj}/object_gt/object.xml"
    else:
        refs = [reference_file(w.obj, c) for c in caps]
        xml = f"work/{w.obj}/object/object.xml"
        # the captures the object model placed (fused_captures): the others are no reference
        return {"references": refs, "object_xml": xml, "frames": f"work/{w.obj}/object/frames.json"}
    return {"references": refs, "object_xml": xml}


def object_mesh(w):
    return str(RAW / w.obj / load_object_yaml(RAW / w.obj).get("mesh", "mesh.obj"))


# --- used by rules/refine.smk
# The policy rolled deterministically over a test capture's kinematic sequence (hoic/refine/offline.py),
# in the reconstructed object model the kinematic object poses refer to.
# The simulation's sections (env, rewards, contact_model) come with the policy (its bundle,
# hoic.learn.train.policy_config): the rule reads only what refinement itself is configured by.
def refine_params(cfg):
    return dict(table_height=cfg["package"]["table_height"], refine=cfg["refine"])


# --- used by rules/ablation.smk
# results/<obj>/ablation.csv: one policy per variant of config ablation.variants, trained with the
# main policy's budget; a variant equal to the main configuration is the main policy (hoic/eval/ablation.py).
ABLATION = config["ablation"]["variants"]
ABLATION_CONFIG = {v: variant_config(config, v) for v in ABLATION}
ABLATION_TRAINED = [v for v in ABLATION if not is_main(config, v)]


def variant_policy(obj, v):
    if v in ABLATION_TRAINED:
        return f"work/{obj}/ablation/{v}/policy/exported/policy.pt"
    return f"work/{obj}/policy/exported/policy.pt"


def variant_method(v):
    return f"ablation_{v}" if v in ABLATION_TRAINED else "hoic"


# --- used by rules/evaluation.smk
# Methods compared in results/<obj>/metrics.csv: name -> trajectory file of a test capture.
# Ablation variants evaluate through the same rule as methods ablation_<variant> (ablation.csv).
MAIN_METHODS = {
    "kinematic": "work/{obj}/{cap}/kinematic.npz",
    "heuristic": "work/{obj}/{cap}/heuristic.npz",
    "hoic": "results/{obj}/{cap}/refined.npz",
}
EVAL_METHODS = {
    **MAIN_METHODS,
    **{f"ablation_{v}": f"results/{{obj}}/ablation/{v}/{{cap}}/refined.npz" for v in ABLATION_TRAINED},
}


def alignment_file(obj):
    """work/<obj>/object/object_from_true.json when the object has a true mesh (demo objects, or a
    user object whose object.yaml names one), else nothing: its object 3-D errors stay empty."""
    meta = load_object_yaml(RAW / obj)
    if obj in DEMO_OBJECTS or "mesh" in meta:
        return [f"work/{obj}/object/object_from_true.json"]
    return []


wildcard_constraints:
    obj=r"[A-Za-z0-9_\-]+",
    cap=r"[A-Za-z0-9_\-]+",
    demo="|".join(DEMO_OBJECTS) or "^$",


def demo_mesh_source(w):
    """The user's mesh file of a synth.objects entry given as a mesh (rule demo_mesh's input, so an
    edit of it re-runs the rule); nothing for a procedural shape."""
    entry = config["synth"]["objects"][w.demo]
    return [f"raw/{w.demo}/{entry['mesh']}"] if "mesh" in entry else []


def synth_params(w):
    """The synth section as one capture uses it: its object's own entry and its own duration in
    place of every object's and capture's, so that adding an object (a user's mesh file) or a
    capture re-makes none of the captures already there."""
    s = config["synth"]
    return {
        **{k: v for k, v in s.items() if k not in ("objects", "captures")},
        "objects": {w.demo: s["objects"][w.demo]},
        "captures": {w.cap: s["captures"][w.cap]},
    }
