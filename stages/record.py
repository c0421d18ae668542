"""Snakemake script: a test capture's trajectories + metric series -> results/<obj>/<cap>.rrd and the
review video results/<obj>/<cap>.mp4 (hoic.record). Inputs the rule does not name (an older rule:
no heuristic, no true mesh, no video output) are left out; the video is then written beside the
recording."""

from pathlib import Path

from hoic.record import METHODS, record_file
from hoic.stage import run


def record(smk):
    inp, out = smk.input, smk.output

    def one(name):
        """The rule's input ``name`` as one path, None when the rule has none (or an empty list)."""
        v = inp.get(name)
        if isinstance(v, (list, tuple)):
            v = v[0] if v else None
        return str(v) if v else None

    rrd = Path(out[0])
    record_file(
        rrd,
        Path(inp.capture).parent,
        inp.kinematic,
        one("refined"),
        Path(inp.object_xml).parent,
        {m: one(f"eval_{m}") for m in METHODS if one(f"eval_{m}")},
        heuristic=one("heuristic"),
        true_mesh=one("true_mesh"),
        video=out.get("video") or rrd.with_suffix(".mp4"),
        **smk.params.record,
    )


run(snakemake, record)  # noqa: F821
