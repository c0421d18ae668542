"""Object model: mass and inertia from a mesh, CoACD parts inside the mesh, the MJCF MuJoCo loads."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import trimesh

from hoic.object import model as object_model
from hoic.synth import objects


def signed_distance(mesh, points):
    import open3d as o3d

    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(
        o3d.geometry.TriangleMesh(o3d.utility.Vector3dVector(mesh.vertices), o3d.utility.Vector3iVector(mesh.faces))))
    return scene.compute_signed_distance(o3d.core.Tensor(np.asarray(points, np.float32))).numpy()


def analytic_box_inertia(m, a, b, c):
    return m / 12.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])


def test_box_mass_and_inertia_match_analytic(tmp_path):
    ext = (39, 61, 106)
    mesh = objects.make_mesh("box", ext)
    parts = object_model.convex_parts(mesh, shrink_mm=1.5)
    props = object_model.write_object_model(tmp_path / "box", "box", mesh, parts, mass=0.021)
    a, b, c = np.array(ext) * 1e-3
    assert props.mass == pytest.approx(0.021)
    np.testing.assert_allclose(np.diag(props.inertia), analytic_box_inertia(0.021, a, b, c), rtol=1e-6)
    np.testing.assert_allclose(props.com, 0, atol=1e-9)
    m = mujoco.MjModel.from_xml_path(str(tmp_path / "box" / "object.xml"))
    body = m.body("object").id
    assert m.body_mass[body] == pytest.approx(0.021)
    np.testing.assert_allclose(np.sort(m.body_inertia[body]), np.sort(analytic_box_inertia(0.021, a, b, c)), rtol=1e-6)
    assert m.njnt == 1 and m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE


def test_density_gives_mass_from_volume():
    mesh = objects.make_mesh("box", (100, 100, 100))
    props = object_model.mass_properties(mesh, [mesh], density=500.0)
    assert props.mass == pytest.approx(0.5)
    with pytest.raises(ValueError):
        object_model.mass_properties(mesh, [mesh], mass=1.0, density=1.0)


def test_open_mesh_inertia_comes_from_closed_parts():
    """A scan with a missing face is not watertight: its volume must come from the convex parts."""
    mesh = objects.make_mesh("box", (40, 60, 100))
    open_mesh = trimesh.Trimesh(mesh.vertices, mesh.faces[:-2], process=False)
    assert not open_mesh.is_watertight
    props = object_model.mass_properties(open_mesh, [mesh.convex_hull], mass=0.02)
    assert props.volume == pytest.approx(0.04 * 0.06 * 0.1, rel=1e-6)


@pytest.mark.parametrize("kind,ext", [("bottle", (65, 67, 131)), ("banana", (41, 73, 191))])
def test_parts_are_convex_and_inside_the_mesh(kind, ext):
    mesh = objects.make_mesh(kind, ext)
    parts = object_model.convex_parts(mesh, shrink_mm=1.5)
    assert 1 <= len(parts) <= 16
    for p in parts:
        assert p.is_convex and p.volume > 0
        # open3d signed distance is negative inside: every vertex inside the visual surface, and
        # points sampled on the part's faces at most 0.5 mm out (CoACD's allowed concavity)
        sd = signed_distance(mesh, p.vertices)
        assert sd.max() < 0, f"{kind}: part vertex {sd.max() * 1e3:.2f} mm outside"
        surf = signed_distance(mesh, p.sample(2000, seed=0))
        assert surf.max() < 0.0005, f"{kind}: part surface {surf.max() * 1e3:.2f} mm outside"


def test_shrink_convex_offsets_faces_exactly():
    cube = trimesh.creation.box(extents=(0.04, 0.04, 0.04))
    small = object_model.shrink_convex(cube, 0.002)
    np.testing.assert_allclose(small.extents, 0.036, atol=1e-9)


def test_vertex_cap_after_the_offset_keeps_parts_inside():
    """The inward offset adds vertices where faces meet; the cap keeps <= max_ch_vertex of them and,
    taking a subset of the part's own vertices, cannot move the part outwards."""
    mesh = objects.make_mesh("bottle", (65, 67, 131))
    part = object_model.shrink_convex(mesh.convex_hull, 0.0015)
    assert len(part.vertices) > 24
    capped = object_model.cap_vertices(part, 24)
    assert len(capped.vertices) <= 24 and capped.is_convex
    assert capped.volume <= part.volume + 1e-12 and capped.volume > 0.8 * part.volume
    assert signed_distance(part, capped.vertices).max() < 1e-6
    for p in object_model.convex_parts(mesh, shrink_mm=1.5, max_ch_vertex=24):
        assert len(p.vertices) <= 24


def test_nearly_convex_reconstruction_is_its_hull_and_parts_stay_near_the_surface():
    """A box with rounded, noisy edges (a reconstruction) fills almost all of its hull: one part,
    no CoACD, whose surface lies within about the shrink of the mesh's (the farthest protruding
    corners may stand out; offsetting by them pulled CoACD slabs millimetres inside)."""
    import trimesh

    from hoic.eval.scene import MeshSDF
    from hoic.object import model as object_model

    mesh = trimesh.creation.box((0.04, 0.06, 0.10)).subdivide().subdivide().subdivide()
    mesh = trimesh.smoothing.filter_taubin(mesh, iterations=40)  # rounded edges
    rng = np.random.default_rng(0)
    mesh.vertices += rng.normal(0, 2e-4, mesh.vertices.shape)
    assert mesh.is_watertight and mesh.volume / mesh.convex_hull.volume > 0.95
    parts = object_model.convex_parts(mesh, shrink_mm=0.5, convex_volume_ratio=0.95, protrusion_quantile=0.95)
    assert len(parts) == 1
    pts, _ = trimesh.sample.sample_surface(parts[0], 2000, seed=0)
    depth = MeshSDF(mesh).depth(pts)
    assert np.median(depth) < 0.0011  # the part's faces about the shrink inside the mesh's
    assert np.quantile(depth, 0.05) > -1e-3  # and inside it but for a few corner points
    # offsetting by the farthest protruding corner instead pulls the faces in by more
    worst = object_model.convex_parts(mesh, shrink_mm=0.5, convex_volume_ratio=0.95, protrusion_quantile=1.0)
    pts, _ = trimesh.sample.sample_surface(worst[0], 2000, seed=0)
    assert np.median(MeshSDF(mesh).depth(pts)) > np.median(depth) + 5e-4
