"""Surface contact model (Sec. 3.2; hoic/sim/contact_model.py, contact_geometry.py, qp.py): hand-made
scenes with known answers, invariances, KKT, OSQP."""

from __future__ import annotations

import numpy as np
import pytest

from hoic import geometry
from hoic.sim import contact_model as cm
from hoic.sim import qp

G = np.array([0.0, 0.0, -9.81])
MASS = 0.05
Z3 = np.zeros(3)


def box_inertia(m=MASS, ext=(0.04, 0.06, 0.1)) -> np.ndarray:
    a, b, c = ext
    return np.diag([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 12.0


def model(points, normals, lin_acc=Z3, ang_vel=Z3, ang_acc=Z3, gravity=G, com=Z3, inertia=None, **kw):
    kw.setdefault("mu", 1.0)
    return cm.surface_contact_model(
        points,
        normals,
        com,
        MASS,
        box_inertia() if inertia is None else inertia,
        lin_acc,
        ang_vel,
        ang_acc,
        gravity,
        **kw,
    )


def residual(res) -> float:
    return float(np.linalg.norm(res.f_res) + np.linalg.norm(res.tau_res))


PINCH_P = [[-0.02, 0.0, 0.0], [0.02, 0.0, 0.0]]
PINCH_N = [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]]
# a flat object (4 cm x 6 cm footprint, COM 1 cm above the table) resting on 4 corner contacts
TABLE_P = [[sx * 0.02, sy * 0.03, -0.01] for sx in (-1, 1) for sy in (-1, 1)]
TABLE_N = [[0.0, 0.0, 1.0]] * 4


def random_scene(rng, K: int, scale_motion: float = 1.0):
    """Contacts on a 3 cm sphere around a COM at c (normals inward), random motion and sliding."""
    c = rng.normal(size=3) * 0.05
    d = rng.normal(size=(K, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    R = geometry.rotvec_to_mat(rng.normal(size=3))
    return dict(
        points=c + 0.03 * d,
        normals=-d + 0.3 * rng.normal(size=(K, 3)),
        com=c,
        inertia=R @ box_inertia() @ R.T,
        lin_acc=rng.normal(size=3) * 3 * scale_motion,
        ang_vel=rng.normal(size=3) * 2 * scale_motion,
        ang_acc=rng.normal(size=3) * 20 * scale_motion,
        rel_vel=rng.normal(size=(K, 3)) * 0.05,
        rel_ang_vel=rng.normal(size=(K, 3)),
    )


# ------------------------------------------------------------------------------ known answers


@pytest.mark.parametrize("mode", ["scm", "pcm"])
def test_static_pinch_under_gravity_is_explained(mode):
    res = model(PINCH_P, PINCH_N, mode=mode)
    assert residual(res) < 1e-9
    np.testing.assert_allclose(res.forces.sum(axis=0), [0, 0, MASS * 9.81], atol=1e-9)
    # every net contact force lies in its friction cone: pushes into the object, |f_t| <= mu f_n
    fn = np.sum(res.forces * res.normals, axis=1)
    ft = np.linalg.norm(res.forces - fn[:, None] * res.normals, axis=1)
    assert np.all(fn >= -1e-12) and np.all(ft <= 1.0 * fn + 1e-12)
    assert len(res.points) == (10 if mode == "scm" else 2)


def test_no_contact_residual_is_the_weight_for_any_gravity():
    for g in (G, np.array([0.0, -3.71, 0.0])):  # the gravity vector is an input, never 9.8
        res = model(np.zeros((0, 3)), np.zeros((0, 3)), gravity=g)
        np.testing.assert_allclose(res.f_res, -MASS * g, atol=1e-15)
        assert np.linalg.norm(res.f_res) == pytest.approx(MASS * np.linalg.norm(g))
        np.testing.assert_allclose(res.tau_res, 0.0, atol=1e-15)
        assert res.energy == pytest.approx((MASS * np.linalg.norm(g)) ** 2)


def test_target_wrench_by_hand():
    """Newton-Euler: f = m (vdot - g); tau = I wdot + w x I w (a spin off a principal axis needs
    a torque even at constant w)."""
    I = np.diag([1.0, 2.0, 3.0])
    f, tau = cm.target_wrench(
        2.0, I, np.array([1.0, 0, 0]), np.array([1.0, 1.0, 0]), Z3, np.array([0, 0, -5.0])
    )
    np.testing.assert_allclose(f, [2.0, 0.0, 10.0])
    np.testing.assert_allclose(tau, [0.0, 0.0, 1.0])
    _, tau = cm.target_wrench(2.0, I, Z3, Z3, np.array([1.0, 1.0, 1.0]), G)
    np.testing.assert_allclose(tau, [1.0, 2.0, 3.0])
    R = geometry.rotvec_to_mat(np.array([0.3, -0.2, 0.5]))
    np.testing.assert_allclose(cm.inertia_world(R, np.array([1.0, 2.0, 3.0])), R @ I @ R.T)


@pytest.mark.parametrize("mode", ["scm", "pcm"])
def test_single_finger_push_inside_cone_is_explained_outside_is_not(mode):
    """The object moves exactly as one finger's force f would move it (no gravity): explained
    if f is inside the friction pyramid, a residual if f is outside it."""
    p = np.array([[-0.02, 0.01, 0.005]])
    n = np.array([[1.0, 0.0, 0.0]])
    I = box_inertia()
    t1, t2 = cm.tangent_basis(n, -G, p)
    for f, inside in (
        (0.3 * n[0] + 0.2 * t1[0] - 0.05 * t2[0], True),
        (0.3 * n[0] + 0.6 * t1[0], False),
    ):
        tau = np.cross(p[0], f)
        res = model(p, n, lin_acc=f / MASS, ang_acc=np.linalg.solve(I, tau), gravity=Z3, mode=mode)
        if inside:
            assert residual(res) < 1e-9
        else:
            assert np.linalg.norm(res.f_res) > 0.05


def test_sideways_acceleration_by_table_friction_inside_and_outside_the_cone():
    mu = 0.8
    g = 9.81
    inside = model(TABLE_P, TABLE_N, lin_acc=[0.5 * mu * g, 0, 0], mu=mu, is_support=[True] * 4)
    assert residual(inside) < 1e-9
    outside = model(TABLE_P, TABLE_N, lin_acc=[1.5 * mu * g, 0, 0], mu=mu, is_support=[True] * 4)
    assert np.linalg.norm(outside.f_res) > 0.2 * MASS * g
    # without support contacts (the paper's hand-object-only choice) nothing holds it up
    dropped = model(TABLE_P, TABLE_N, mu=mu, is_support=[True] * 4, support_contacts=False)
    np.testing.assert_allclose(dropped.f_res, [0, 0, MASS * g], atol=1e-12)


def test_scm_explains_torsion_that_pcm_cannot():
    """Spinning a pinched object up about the pinch axis needs torsional friction: the extended
    points give it (squeezing is free), a point contact on the axis cannot."""
    I = box_inertia()
    ang_acc = np.array([5.0, 0.0, 0.0])
    tau = I @ ang_acc
    scm = model(PINCH_P, PINCH_N, ang_acc=ang_acc, mode="scm")
    pcm = model(PINCH_P, PINCH_N, ang_acc=ang_acc, mode="pcm")
    assert residual(scm) < 1e-9
    np.testing.assert_allclose(pcm.tau_res, tau, atol=1e-12)
    np.testing.assert_allclose(pcm.f_res, 0.0, atol=1e-12)


def test_rel_velocity_friction_opposing_sliding_is_free_along_it_costs():
    """E_rel: an object sliding +x on the table (contacts front and back) and decelerating by
    Coulomb friction (mu N against the sliding) is explained at no cost; the same friction
    force along the sliding is penalised, and is free only when nothing slides."""
    p = [[0.02, 0.0, -0.01], [-0.02, 0.0, -0.01]]
    n = [[0.0, 0.0, 1.0]] * 2
    mu = 0.7
    slide = np.tile([0.1, 0.0, 0.0], (2, 1))  # object velocity minus table velocity
    kw = dict(mu=mu, is_support=[True] * 2, rel_vel=slide, rel_ang_vel=np.zeros((2, 3)))
    against = model(p, n, lin_acc=[-mu * 9.81, 0, 0], **kw)
    assert against.energy < 1e-12 and against.e_rel < 1e-12 and residual(against) < 1e-6
    along = model(p, n, lin_acc=[mu * 9.81, 0, 0], **kw)
    static = model(p, n, lin_acc=[mu * 9.81, 0, 0], mu=mu, is_support=[True] * 2)
    assert static.energy < 1e-12
    assert along.energy > 1e-3 and along.e_rel > 0.0
    off = model(p, n, lin_acc=[mu * 9.81, 0, 0], **{**kw, "rel_weight": 0.0})
    assert off.energy < 1e-12


def test_sliding_friction_in_any_direction_is_explained():
    """Coulomb friction mu N straight against the sliding, in a direction between the pyramid's
    default edges: explained at no cost because sliding contacts turn their pyramid to the sliding;
    with that switched off (sliding_speed huge) the inscribed pyramid cannot reach it."""
    mu = 0.6
    d = np.array([np.cos(0.5), np.sin(0.5), 0.0])  # sliding direction on the table
    kw = dict(mu=mu, is_support=[True] * 4, rel_vel=np.tile(0.2 * d, (4, 1)), rel_ang_vel=np.zeros((4, 3)))
    slide = model(TABLE_P, TABLE_N, lin_acc=-mu * 9.81 * d, **kw)
    assert residual(slide) < 1e-9 and slide.e_rel < 1e-12
    t1, _ = cm.pyramid_tangents(
        cm.unit_normals(np.array(TABLE_N, float)), np.array(TABLE_P), G, kw["rel_vel"]
    )
    np.testing.assert_allclose(t1, np.tile(d, (4, 1)), atol=1e-12)
    fixed = model(TABLE_P, TABLE_N, lin_acc=-mu * 9.81 * d, sliding_speed=1e9, **kw)
    assert fixed.energy > 1e-4


def test_rel_velocity_is_carried_to_the_extended_points():
    """A contact spinning about its normal slides at the 4 extra points although the contact
    point itself is still: only then does E_rel see the relative rotation."""
    p, n = np.array([[0.0, 0.0, -0.01]]), np.array([[0.0, 0.0, 1.0]])
    spin = np.array([[0.0, 0.0, 20.0]])
    J_off = cm.qp_terms(p, n, Z3, G, 1.0, np.zeros((1, 3)), None, "scm", 0.0025, 1.0)[2]
    J_on = cm.qp_terms(p, n, Z3, G, 1.0, np.zeros((1, 3)), spin, "scm", 0.0025, 1.0)[2]
    assert np.all(J_off == 0.0)
    assert np.all(J_on[:4] == 0.0) and J_on[4:].max() == pytest.approx(2 * 20.0 * 0.0025 / np.sqrt(2))
    v_rel, w_rel = cm.relative_velocity(
        p, Z3, np.ones(3), np.ones(3), np.ones(3) + np.cross(np.ones(3), p), np.ones((1, 3))
    )
    np.testing.assert_allclose(v_rel, 0.0, atol=1e-15)  # moving together: no relative motion
    np.testing.assert_allclose(w_rel, 0.0, atol=1e-15)


BOX_ON_TABLE = """
<mujoco>
  <option timestep="0.002" cone="pyramidal" gravity="0 0 -9.81"/>
  <worldbody>
    <geom name="table" type="plane" size="1 1 0.1" friction="0.8 0.005 0.0001"/>
    <body name="box" pos="0 0 0.0101">
      <freejoint/>
      <geom name="box" type="box" size="0.03 0.02 0.01" mass="0.05" friction="0.8 0.005 0.0001"/>
    </body>
  </worldbody>
</mujoco>
"""


def _mujoco_scene(m, d, flip_velocity: bool = False) -> dict:
    """The contact model's inputs read from MuJoCo (world frame, normals into the box)."""
    import mujoco

    mujoco.mj_forward(m, d)
    box, gbox = m.body("box").id, m.geom("box").id
    P = np.array([c.pos for c in d.contact[: d.ncon]])
    N = np.array([c.frame[:3] * (1.0 if c.geom2 == gbox else -1.0) for c in d.contact[: d.ncon]])
    R = d.xmat[box].reshape(3, 3)  # free joint: angular qvel / qacc are in the body frame
    w = R @ d.qvel[3:6]
    rv, rw = cm.relative_velocity(P, d.xipos[box], d.qvel[:3], w, np.zeros_like(P), np.zeros_like(P))
    sign = -1.0 if flip_velocity else 1.0
    inertia = cm.inertia_world(d.ximat[box].reshape(3, 3), m.body_inertia[box])
    return dict(
        points=P, normals=N, com=d.xipos[box].copy(), inertia=inertia,
        lin_acc=d.qacc[:3].copy(), ang_vel=w, ang_acc=R @ d.qacc[3:6], gravity=m.opt.gravity.copy(),
        rel_vel=sign * rv, rel_ang_vel=sign * rw, is_support=np.ones(len(P), bool),
    )  # fmt: skip


def test_mujoco_box_resting_and_sliding_is_explained():
    """MuJoCo's own physics (pyramidal cone, mu 0.8) is explained by the model: a box at rest on
    the table, and the same box sliding and braking by friction (its contacts read as the env
    reads them: normals into the object, velocity of the object relative to the table). Reading
    the relative velocity the other way round (table relative to object) makes E_rel charge it."""
    import mujoco

    m = mujoco.MjModel.from_xml_string(BOX_ON_TABLE)
    d = mujoco.MjData(m)
    for _ in range(200):
        mujoco.mj_step(m, d)
    assert m.body_mass[m.body("box").id] == pytest.approx(MASS)
    rest = model(**_mujoco_scene(m, d), mu=0.8)
    assert d.ncon == 4 and residual(rest) < 1e-9
    d.qvel[0] = 0.5
    for _ in range(5):
        mujoco.mj_step(m, d)
    s = _mujoco_scene(m, d)
    assert s["lin_acc"][0] < -5.0  # braking by friction
    slide = model(**s, mu=0.8)
    assert residual(slide) < 1e-9 and slide.e_rel < 1e-12
    wrong = model(**_mujoco_scene(m, d, flip_velocity=True), mu=0.8)
    assert wrong.energy > 1e-3


def test_mode_none_residual_is_the_compensation_wrench():
    fc, tc = np.array([0.3, -0.1, 0.2]), np.array([0.01, 0.0, -0.02])
    res = model(PINCH_P, PINCH_N, mode="none", compensation_force=fc, compensation_torque=tc)
    np.testing.assert_array_equal(res.f_res, fc)
    np.testing.assert_array_equal(res.tau_res, tc)


# ------------------------------------------------------------------------------ invariances


@pytest.mark.parametrize("mode", ["scm", "pcm"])
def test_rigidly_moved_scene_gives_the_same_residual(mode):
    rng = np.random.default_rng(3)
    checked = 0
    for _ in range(6):
        s = random_scene(rng, 3)
        base = model(mode=mode, **s)
        if base.energy < 1e-4:
            continue  # want a scene whose friction limits matter
        R = geometry.rotvec_to_mat(rng.normal(size=3))
        t = rng.normal(size=3)
        moved = model(
            points=s["points"] @ R.T + t,
            normals=s["normals"] @ R.T,
            com=s["com"] @ R.T + t,
            inertia=R @ s["inertia"] @ R.T,
            lin_acc=R @ s["lin_acc"],
            ang_vel=R @ s["ang_vel"],
            ang_acc=R @ s["ang_acc"],
            gravity=R @ G,
            rel_vel=s["rel_vel"] @ R.T,
            rel_ang_vel=s["rel_ang_vel"] @ R.T,
            mode=mode,
        )
        assert moved.energy == pytest.approx(base.energy, rel=1e-8)
        np.testing.assert_allclose(moved.f_res, R @ base.f_res, atol=1e-9)
        np.testing.assert_allclose(moved.tau_res, R @ base.tau_res, atol=1e-9)
        checked += 1
    assert checked >= 3


def test_tangent_basis_axis_aligned_normals_have_no_nan():
    axes = np.concatenate([np.eye(3), -np.eye(3), np.eye(3) + 1e-13])
    n = cm.unit_normals(axes)
    for refs in ((), (np.array([0.0, 0.0, 1.0]),), (n, 2 * n)):  # no reference / all parallel to n
        t1, t2 = cm.tangent_basis(n, *refs)
        assert np.all(np.isfinite(t1)) and np.all(np.isfinite(t2))
        np.testing.assert_allclose(np.linalg.norm(t1, axis=1), 1.0)
        np.testing.assert_allclose(np.sum(t1 * n, axis=1), 0.0, atol=1e-12)
        np.testing.assert_allclose(np.cross(t1, t2), n, atol=1e-12)
    # a contact straight below the COM with gravity along its normal: every reference degenerate
    res = model([[0, 0, -0.01]], [[0, 0, 1]], lin_acc=[1.0, 0, 0])
    assert np.all(np.isfinite(res.f_res)) and np.all(np.isfinite(res.forces))


def test_qp_terms_match_the_definition():
    """The fast assembly equals extended points x friction pyramids x lever arms from the COM."""
    rng = np.random.default_rng(0)
    s = random_scene(rng, 4)
    n = cm.unit_normals(s["normals"])
    for mode in ("scm", "pcm"):
        ext, J, q = cm.qp_terms(
            s["points"], n, s["com"], G, 0.8, s["rel_vel"], s["rel_ang_vel"], mode, 0.0025, 1.0
        )
        t1, t2 = cm.pyramid_tangents(n, s["points"] - s["com"], G, s["rel_vel"], 1e-3)
        e, en, et1, et2 = cm.extended_contacts(s["points"], n, t1, t2, mode, 0.0025)
        A = cm.friction_pyramid(en, et1, et2, 0.8)
        np.testing.assert_allclose(np.linalg.norm(A, axis=1), 1.0)  # unit edges
        np.testing.assert_allclose(np.einsum("pi,pik->pk", en, A), 1 / np.sqrt(1 + 0.8**2))  # cone angle
        edges = A.transpose(0, 2, 1)
        J_def = np.concatenate(
            [edges.reshape(-1, 3), np.cross((e - s["com"])[:, None], edges).reshape(-1, 3)], 1
        ).T
        per = len(e) // len(n)
        v = np.repeat(s["rel_vel"], per, 0) + np.cross(
            np.repeat(s["rel_ang_vel"], per, 0), e - np.repeat(s["points"], per, 0)
        )
        vt = v - np.sum(v * en, 1, keepdims=True) * en
        Av = np.einsum("pk,pkj->pj", vt, A)
        q_def = (np.abs(Av).max(axis=1, keepdims=True) + Av).reshape(-1)
        np.testing.assert_allclose(ext, e, atol=1e-15)
        np.testing.assert_allclose(J, J_def, atol=1e-14)
        np.testing.assert_allclose(q, q_def, atol=1e-14)
        assert np.all(q >= 0.0)
        if mode == "scm":
            d = np.linalg.norm(e.reshape(-1, 5, 3)[:, 1:] - e.reshape(-1, 5, 3)[:, :1], axis=2)
            np.testing.assert_allclose(d, 0.0025)


# ------------------------------------------------------------------------- the QP is exact


def _problems(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        K = int(rng.integers(1, 12))
        s = random_scene(rng, K)
        n = cm.unit_normals(s["normals"])
        _, J, q = cm.qp_terms(
            s["points"], n, s["com"], G, 1.0, s["rel_vel"], s["rel_ang_vel"], "scm", 0.0025, 1.0
        )
        f, tau = cm.target_wrench(MASS, s["inertia"], s["lin_acc"], s["ang_vel"], s["ang_acc"], G)
        yield J, np.concatenate([f, tau]), q


def test_solution_satisfies_kkt_conditions():
    for J, b, q in _problems(1, 40):
        for qq in (q, None):
            sol = qp.solve(J, b, qq)
            kkt = qp.kkt_violation(J, b, qq, sol.lambdas)
            scale = float(b @ b) + 1e-3
            assert kkt["primal"] == 0.0
            assert kkt["dual"] < 1e-9 * np.sqrt(scale)
            assert kkt["stationarity"] < 1e-9 * np.sqrt(scale)
            assert kkt["complementarity"] < 1e-10 * scale
            np.testing.assert_allclose(sol.residual, b - J @ sol.lambdas, atol=1e-13)


def test_agrees_with_osqp():
    for J, b, q in _problems(2, 12):
        ours = qp.solve(J, b, q)
        ref = qp.solve_osqp(J, b, q)
        tol = 1e-7 * (1.0 + b @ b)  # OSQP's accuracy at eps 1e-9, in units of the objective
        assert ours.energy <= ref.energy + 1e-12  # exact: never worse than the iterative solver
        assert ours.energy == pytest.approx(ref.energy, rel=1e-6, abs=tol)
        np.testing.assert_allclose(ours.residual, ref.residual, atol=1e-4 * (1 + np.linalg.norm(b)))


def test_degenerate_symmetric_problem_and_fallback_solver():
    """A symmetric point-contact pinch asked for torsion: the wrench matrix has a zero row and
    rank-deficient column pairs (SciPy 1.17's NNLS stops at a wrong point here). The answer is
    accepted only with a KKT certificate; the numpy active set solves such problems too."""
    _, J, _ = cm.qp_terms(np.array(PINCH_P), np.array(PINCH_N), Z3, G, 1.0, None, None, "pcm", 0.0025, 1.0)
    f, tau = cm.target_wrench(MASS, box_inertia(), Z3, Z3, np.array([5.0, 0, 0]), G)
    b = np.concatenate([f, tau])
    sol = qp.solve(J, b)
    assert qp.kkt_violation(J, b, None, sol.lambdas)["dual"] < 1e-9
    np.testing.assert_allclose(sol.residual, [0, 0, 0, tau[0], 0, 0], atol=1e-12)
    E = np.vstack([-J, (b @ J) / np.linalg.norm(b)])
    u = qp._nnls_active_set(E, qp._E7)
    assert qp._is_optimal(E, qp._E7, u)
    assert not qp._is_optimal(E, qp._E7, np.zeros(E.shape[1]))  # the certificate can fail
    for J, b, q in _problems(7, 10):
        E = np.vstack([-J, (J.T @ b - 0.5 * q) / np.linalg.norm(b)])
        u = qp._nnls_active_set(E, qp._E7)
        assert qp._is_optimal(E, qp._E7, u)
        lam = u * (np.linalg.norm(b) / (1.0 - E[6] @ u))
        np.testing.assert_allclose(lam @ J.T, qp.solve(J, b, q).lambdas @ J.T, atol=1e-9)


def test_wrong_nnls_answers_are_caught(monkeypatch):
    """Fault injection: if the compiled NNLS returned a wrong point claiming success, the KKT
    certificate (single and batched paths) sends the problem to the fallback solver."""
    problems = list(_problems(8, 4))
    want = [qp.solve(J, b, q) for J, b, q in problems]
    def wrong(ET, starts, stops, todo, f, u, tol, ok):  # claims success at u = 0
        u[:] = 0.0
        ok[:] = True

    monkeypatch.setattr(qp, "_lawson_hanson_blocks", wrong)
    before = qp.SOLVER_STATS["active_set"]
    for (J, b, q), w in zip(problems, want, strict=True):
        np.testing.assert_allclose(qp.solve(J, b, q).residual, w.residual, atol=1e-9)
    J = np.concatenate([p[0] for p in problems], axis=1)
    q = np.concatenate([p[2] for p in problems])
    b = np.stack([p[1] for p in problems])
    many = qp.solve_many(J, b, q, np.array([p[0].shape[1] for p in problems]))
    np.testing.assert_allclose(many.residual, np.stack([w.residual for w in want]), atol=1e-9)
    assert qp.SOLVER_STATS["active_set"] - before == 2 * len(problems)


def test_trivial_problems():
    sol = qp.solve(np.zeros((6, 0)), np.ones(6))
    np.testing.assert_array_equal(sol.residual, np.ones(6))
    sol = qp.solve(np.ones((6, 4)), np.zeros(6), np.ones(4))
    assert np.all(sol.lambdas == 0.0) and sol.energy == 0.0


def test_torch_batch_solves_every_problem_as_the_compiled_solver():
    """hoic.sim.qp_torch: the problems of many envs at once, padded, each step of Lawson-Hanson
    taken by all of them together. Mixed sizes, an empty problem and b = 0 in one batch; every
    contact-model problem certified on the device (no host fallback hiding a wrong answer)."""
    import torch

    from hoic.sim import qp_torch

    problems = list(_problems(11, 30))
    problems.insert(3, (np.zeros((6, 0)), np.ones(6), np.zeros(0)))
    problems.insert(7, (problems[0][0], np.zeros(6), problems[0][2]))
    counts = np.array([p[0].shape[1] for p in problems])
    J = np.concatenate([p[0] for p in problems], axis=1)
    q = np.concatenate([p[2] for p in problems])
    b = np.stack([p[1] for p in problems])
    host = qp.solve_many(J, b, q, counts)

    P, N = len(problems), counts.max()
    Jp, qpad, valid = np.zeros((P, 6, N)), np.zeros((P, N)), np.zeros((P, N), bool)
    for i, (Ji, _, qi) in enumerate(problems):
        Jp[i, :, : len(qi)], qpad[i, : len(qi)], valid[i, : len(qi)] = Ji, qi, True
    lam, res, energy, e_rel, certified = (
        x.numpy() for x in qp_torch.solve_padded(*map(torch.as_tensor, (Jp, b, qpad, valid)))
    )
    assert certified.all()
    np.testing.assert_allclose(res, host.residual, atol=1e-9)
    np.testing.assert_allclose(energy, host.energy, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(e_rel, host.e_rel, rtol=1e-9, atol=1e-12)
    for i, (Ji, bi, qi) in enumerate(problems):
        kkt = qp.kkt_violation(Ji, bi, qi, lam[i, : len(qi)])
        assert kkt["primal"] == 0.0 and kkt["dual"] < 1e-9 * (1 + np.linalg.norm(bi))
        assert np.all(lam[i, len(qi) :] == 0.0)
    flat = qp_torch.solve_many(J, b, q, counts)  # the host layout in and out
    np.testing.assert_allclose(flat.residual, host.residual, atol=1e-9)
    np.testing.assert_allclose(J @ flat.lambdas, J @ host.lambdas, atol=1e-9)


def test_torch_batch_falls_back_where_its_certificate_fails():
    """The symmetric point pinch asked for torsion (rank-deficient column pairs): whatever the
    device's normal equations make of it, the answer returned is certified (or the host's)."""
    from hoic.sim import qp_torch

    _, J, _ = cm.qp_terms(np.array(PINCH_P), np.array(PINCH_N), Z3, G, 1.0, None, None, "pcm", 0.0025, 1.0)
    f, tau = cm.target_wrench(MASS, box_inertia(), Z3, Z3, np.array([5.0, 0, 0]), G)
    b = np.concatenate([f, tau])[None]
    sol = qp_torch.solve_many(J, b, None, np.array([J.shape[1]]))
    np.testing.assert_allclose(sol.residual[0], [0, 0, 0, tau[0], 0, 0], atol=1e-12)
    assert qp.kkt_violation(J, b[0], None, sol.lambdas)["dual"] < 1e-9


# ------------------------------------------------------------------------------- batched call


@pytest.mark.parametrize("qp_device", ["host", "cpu"])  # cpu: the torch solver (hoic.sim.qp_torch)
def test_batch_matches_single_calls(qp_device):
    rng = np.random.default_rng(5)
    counts = [3, 0, 1, 6, 2]
    scenes = [random_scene(rng, max(k, 1)) for k in counts]
    env = np.concatenate([np.full(k, i) for i, k in enumerate(counts)])
    order = rng.permutation(len(env))  # contacts arrive in any order

    def flat(key):
        return np.concatenate([s[key][:k] for s, k in zip(scenes, counts, strict=True)])[order]

    def per_env(key):
        return np.stack([s[key] for s in scenes])

    support = rng.random(len(env)) < 0.3
    for support_contacts in (True, False):
        out = cm.surface_contact_model_batch(
            env[order], flat("points"), flat("normals"), per_env("com"), np.full(5, MASS), per_env("inertia"),
            per_env("lin_acc"), per_env("ang_vel"), per_env("ang_acc"), G, mu=0.9, rel_vel=flat("rel_vel"),
            rel_ang_vel=flat("rel_ang_vel"), is_support=support, support_contacts=support_contacts,
            qp_device=qp_device,
        )  # fmt: skip
        for i, (s, k) in enumerate(zip(scenes, counts, strict=True)):
            sel = env[order] == i
            kw = {key: s[key] for key in ("com", "inertia", "lin_acc", "ang_vel", "ang_acc")}
            single = model(
                flat("points")[sel], flat("normals")[sel], mu=0.9, rel_vel=flat("rel_vel")[sel],
                rel_ang_vel=flat("rel_ang_vel")[sel], is_support=support[sel],
                support_contacts=support_contacts, **kw,
            )  # fmt: skip
            assert sel.sum() == k
            np.testing.assert_allclose(out.f_res[i], single.f_res, atol=1e-12)
            np.testing.assert_allclose(out.tau_res[i], single.tau_res, atol=1e-12)
            assert out.energy[i] == pytest.approx(single.energy, rel=1e-10, abs=1e-15)
            np.testing.assert_allclose(
                out.forces[out.point_env == i].sum(0), single.forces.sum(0), atol=1e-10
            )


def test_batch_no_contact_and_mode_none():
    B = 3
    inertia = np.stack([box_inertia()] * B)
    out = cm.surface_contact_model_batch(
        np.zeros(0, int), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((B, 3)), np.full(B, MASS), inertia,
        np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3)), G, mu=1.0,
    )  # fmt: skip
    np.testing.assert_allclose(np.linalg.norm(out.f_res, axis=1), MASS * 9.81)
    fc = np.arange(9.0).reshape(3, 3)
    out = cm.surface_contact_model_batch(
        np.zeros(1, int), np.zeros((1, 3)), np.ones((1, 3)), np.zeros((B, 3)), np.full(B, MASS), inertia,
        np.zeros((B, 3)), np.zeros((B, 3)), np.zeros((B, 3)), G, mu=1.0, mode="none", compensation_force=fc,
    )  # fmt: skip
    np.testing.assert_array_equal(out.f_res, fc)
    np.testing.assert_array_equal(out.tau_res, 0.0)


# --------------------------------------------------------------------------- errors, metric


def test_bad_input_gives_one_clear_error():
    with pytest.raises(cm.ContactModelError, match="normal has zero length"):
        model(PINCH_P, [[1, 0, 0], [0, 0, 0]])
    with pytest.raises(cm.ContactModelError, match="lin_acc contains NaN"):
        model(PINCH_P, PINCH_N, lin_acc=[np.nan, 0, 0])
    with pytest.raises(cm.ContactModelError, match=r"points has shape \(2, 2\)"):
        model(np.zeros((2, 2)), PINCH_N)
    with pytest.raises(cm.ContactModelError, match="friction mu"):
        model(PINCH_P, PINCH_N, mu=-1.0)
    with pytest.raises(cm.ContactModelError, match="mode must be one of"):
        model(PINCH_P, PINCH_N, mode="surface")
    with pytest.raises(cm.ContactModelError, match="contact_env"):
        cm.surface_contact_model_batch(
            [0, 7], PINCH_P, PINCH_N, np.zeros((2, 3)), [MASS, MASS], np.stack([box_inertia()] * 2),
            np.zeros((2, 3)), np.zeros((2, 3)), np.zeros((2, 3)), G, mu=1.0,
        )  # fmt: skip


def test_phys_plausible():
    f = np.array([[0.0, 0.0, 0.0003], [0.0, 0.0, 0.0006], [0.0, 0.0, 0.0]])
    t = np.array([[0.0001, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(cm.phys_plausible(f, t, MASS), [True, False, True])
    # a free-falling object has zero residual, but motion without contact is implausible
    moving, contact = np.array([False, False, True]), np.array([True, True, False])
    np.testing.assert_array_equal(cm.phys_plausible(f, t, MASS, 0.01, moving, contact), [True, False, False])
    with pytest.raises(cm.ContactModelError):
        cm.phys_plausible(f, t, MASS, moving=moving)
