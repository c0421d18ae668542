"""Shape-generic antipodal grasp candidates (hoic/synth/grasp_planner.py) on the test shapes
(shapes.py): every pair satisfies the friction cone, the span and the table clearance; the best
pairs of a sphere pass through its centre, the L-block is grasped across its arms, the mug across
its body."""

from __future__ import annotations

import numpy as np
import pytest

from hoic.synth import grasp_planner, mesh_input
from hoic.testing import shapes


def _closed(name: str, voxels: int = mesh_input.VOXELS):
    m, _ = shapes.SHAPES[name]()
    m.apply_scale(1e-3)
    return mesh_input.repair(m, voxels=voxels).mesh


@pytest.fixture(scope="module")
def grasps():
    out = {}
    for name, voxels in (("sphere", 64), ("lying_cylinder", 64), ("l_block", 64), ("mug", 48)):
        mesh = _closed(name, voxels)
        out[name] = (mesh, grasp_planner.antipodal_pairs(mesh))
    return out


@pytest.mark.parametrize("name", ["sphere", "lying_cylinder", "l_block", "mug"])
def test_every_pair_is_antipodal_within_span_and_above_the_table(grasps, name):
    mesh, g = grasps[name]
    assert len(g["width"]) >= 50
    half = np.arctan(grasp_planner.MU) + 1e-6
    ang1 = np.arccos(np.clip(np.einsum("ij,ij->i", g["axis"], -g["n1"]), -1, 1))
    ang2 = np.arccos(np.clip(np.einsum("ij,ij->i", -g["axis"], -g["n2"]), -1, 1))
    assert ang1.max() <= half and ang2.max() <= half
    assert np.allclose(np.linalg.norm(g["p2"] - g["p1"], axis=1), g["width"], atol=1e-6)
    lo, hi = grasp_planner.WIDTH_M
    assert g["width"].min() >= lo and g["width"].max() <= hi + 1e-6
    floor = mesh.bounds[0, 2] + grasp_planner.CLEARANCE_M
    assert min(g["p1"][:, 2].min(), g["p2"][:, 2].min()) >= floor
    # approach perpendicular to the closing line, never from below the table plane
    assert np.allclose(np.einsum("ij,ij->i", g["approach"], g["axis"]), 0, atol=1e-6)
    assert g["approach"][:, 2].max() <= 1e-9
    assert np.all(np.diff(g["quality"]) <= 0)


def test_best_sphere_pairs_pass_through_its_centre(grasps):
    mesh, g = grasps["sphere"]
    r = shapes.SPHERE_R * 1e-3
    top = slice(0, 10)
    off = np.linalg.norm(np.cross(g["midpoint"][top] - mesh.center_mass, g["axis"][top]), axis=1)
    assert off.max() < 0.05 * r
    assert g["width"][top] == pytest.approx(2 * r, abs=1.5e-3)
    # the worst still within the cone need not: the ranking is what picks the centre
    off_all = np.linalg.norm(np.cross(g["midpoint"] - mesh.center_mass, g["axis"]), axis=1)
    assert off_all.max() > 0.2 * r


def test_l_block_is_grasped_across_its_arms(grasps):
    """Across an arm: two parallel faces the arm's thickness apart (the span along their normal;
    a line tilted within the cone is longer). Most others span the bar's length; a few start on a
    rounded edge of the voxel fill, whose normal is tilted."""
    _, g = grasps["l_block"]
    gap = g["width"] * np.abs(np.einsum("ij,ij->i", g["axis"], g["n1"]))
    across = np.abs(gap - shapes.L_T * 1e-3) < 2e-3
    along = np.abs(gap - shapes.L_ARM * 1e-3) < 2e-3
    assert across.mean() > 0.8 and across[:5].all() and (across | along).mean() > 0.95


def test_mug_pairs_stay_in_its_hull_and_include_the_body(grasps):
    mesh, g = grasps["mug"]
    hull = mesh.convex_hull
    eq_n, eq_d = hull.face_normals, np.einsum("ij,ij->i", hull.face_normals, hull.triangles_center)
    assert np.max(g["midpoint"] @ eq_n.T - eq_d) <= 1e-6
    # a whole-hand grasp across the cup: width the cup's diameter, line through its axis; the
    # cup's axis in the centred frame sits at x = -(handle's reach) / 2 from the middle
    axis_x = mesh.bounds[0, 0] + shapes.MUG_R * 1e-3
    body = (np.abs(g["width"] - 2 * shapes.MUG_R * 1e-3) < 3e-3) & (
        np.abs(g["midpoint"][:, 0] - axis_x) < 5e-3
    )
    assert body[:20].any()
