"""Snakemake script: raw/<obj>/<cap> -> work/<obj>/<cap>/validated.txt (rule validate_capture), or
raw/<obj> -> work/<obj>/validated.txt (rule validate_raw); written only when valid."""

from pathlib import Path

from hoic.capture import CaptureError, check_object_yaml, validate_capture, validate_object
from hoic.stage import run


def validate(smk):
    obj = Path("raw") / smk.wildcards.obj
    if "cap" in smk.wildcards.keys():  # one capture, every frame decoded; object.yaml too, for its name
        target = obj / smk.wildcards.cap
        problems = check_object_yaml(obj / "object.yaml")[1] + validate_capture(target)
    else:  # the object: object.yaml, capture list, test captures (frames were checked per capture)
        target = obj
        problems = validate_object(obj, check_pixels=False)
    if problems:
        raise CaptureError(problems)
    Path(smk.output[0]).write_text(f"{target}: ok\n")


run(snakemake, validate)  # noqa: F821
