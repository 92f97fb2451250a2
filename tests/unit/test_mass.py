"""Mass model (morphgym.dynamics.mass): lumps, r_cm(q), J(q), morphing derivatives
(paper eqs. 23-31, docs/design.md section 5)."""

import math

import numpy as np
import pytest

import morphgym
from morphgym.aircraft.aircraft import Aircraft
from morphgym.aircraft.model import (
    Joint,
    MassPart,
    MorphVariable,
    Planform,
    Reference,
    Section,
)
from morphgym.dynamics.mass import MassModel, part_lumps


@pytest.fixture(scope="module")
def gull():
    return morphgym.load_aircraft("gull_wing")


@pytest.fixture(scope="module")
def model(gull):
    return MassModel(gull)


def skew(a):
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def rot(a, th):
    K = skew(a)
    return np.eye(3) + math.sin(th) * K + (1.0 - math.cos(th)) * K @ K


def random_inertia(rng, m):
    """A random physically valid inertia about the CM (from a random box, rotated)."""
    a, b, c = rng.uniform(0.05, 1.0, 3)
    Jd = m / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q @ Jd @ Q.T


def lump_moments(X, m):
    M = m.sum()
    first = m @ X
    J = np.einsum("l,lab->ab", m, np.einsum("la,la->l", X, X)[:, None, None] * np.eye(3))
    J -= np.einsum("l,la,lb->ab", m, X, X)
    return M, first, J


def about_O(mass, c, Jc):
    c = np.asarray(c)
    return np.asarray(Jc) + mass * (c @ c * np.eye(3) - np.outer(c, c))


# ---------------------------------------------------------------- (a) lumps
def test_part_lumps_exact_moments(gull):
    rng = np.random.default_rng(1)
    parts = [(mp.mass, np.array(mp.cm_b), np.array(mp.inertia_b)) for mp in gull.masses]
    for _ in range(20):
        m = rng.uniform(0.1, 50.0)
        parts.append((m, rng.uniform(-2, 2, 3), random_inertia(rng, m)))
    # a flat plate (I3 = I1 + I2: one second moment exactly zero) and a rod
    parts.append((2.0, np.array([0.1, 0.2, 0.3]), np.diag([1.0, 2.0, 3.0])))
    parts.append((1.0, np.zeros(3), np.diag([0.0, 1.0, 1.0]) + 1e-15 * np.eye(3)))
    for m, c, Jc in parts:
        X, ml = part_lumps(m, c, Jc)
        assert X.shape == (6, 3) and ml.shape == (6,)
        M, first, J = lump_moments(X, ml)
        scale = max(1.0, np.abs(about_O(m, c, Jc)).max())
        assert abs(M - m) <= 1e-12 * m
        np.testing.assert_allclose(first, m * c, rtol=0, atol=1e-12 * max(1.0, m))
        np.testing.assert_allclose(J, about_O(m, c, Jc), rtol=0, atol=1e-12 * scale)


def test_model_lump_arrays(gull, model):
    L = 6 * len(gull.masses)
    assert model.X0.shape == (L, 3) and model.m.shape == (L,) and model.body.shape == (L,)
    assert model.body.dtype == np.int64
    assert abs(model.m.sum() - 50.0) < 1e-12 and abs(model.mass - 50.0) < 1e-12
    for i, mp in enumerate(gull.masses):
        assert np.all(model.body[model.part == i] == gull.body_index(mp.joint))


# ------------------------------------------------ (b) vs Aircraft.mass_properties
def test_r_cm_and_J_match_aircraft(gull, model):
    rng = np.random.default_rng(2)
    states = [gull.q_reference, np.zeros(gull.n_morph), gull.q_lower, gull.q_upper]
    states += [rng.uniform(gull.q_lower, gull.q_upper) for _ in range(10)]
    for q in states:
        mp = gull.mass_properties(q)
        r, J = model.mass_properties(q)
        np.testing.assert_allclose(r, mp.cm_b, rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, mp.inertia_b, rtol=0, atol=1e-12)
        s = model.evaluate(q, np.zeros(gull.n_morph), np.zeros(gull.n_morph))
        np.testing.assert_allclose(s.d, mp.cm_b, rtol=0, atol=1e-12)
        np.testing.assert_allclose(s.J, mp.inertia_b, rtol=0, atol=1e-12)
        assert s.mass == pytest.approx(mp.mass, abs=1e-12)


# --------------------------------------------- (c) one hinged part, analytic
def one_hinge_aircraft(axis, hinge, gain, m, cm, Jc):
    ref = Reference(S=1.0, c=1.0, b=1.0)
    pf = Planform("w", "body", (Section((0.0, 0.0, 0.0), 1.0), Section((0.0, 1.0, 0.0), 1.0)))
    return Aircraft(
        "one_hinge",
        ref,
        morph_vars=(MorphVariable("flap", -1.0, 1.0),),
        joints=(Joint("j", "body", tuple(hinge), tuple(axis), {"flap": gain}),),
        planforms=(pf,),
        masses=(MassPart("part", "j", m, tuple(cm), tuple(map(tuple, Jc))),),
    )


@pytest.mark.parametrize("seed", [3, 13, 23])
def test_one_hinge_derivatives_vs_analytic(seed):
    """dR/dth = g [a]x R, d2R/dth2 = g^2 [a]x^2 R for a hinge angle g q about unit a."""
    rng = np.random.default_rng(seed)
    a = rng.normal(size=3)
    a /= np.linalg.norm(a)
    h = rng.uniform(-0.5, 0.5, 3)
    g = 1.5
    m = 2.5
    c0 = h + rng.uniform(-1.0, 1.0, 3)
    J0 = random_inertia(rng, m)
    ac = one_hinge_aircraft(a, h, g, m, c0, J0)
    K = skew(a)
    fd = MassModel(ac)
    tw = MassModel(ac, mode="twist")
    an = MassModel(ac, mode="analytic")
    I3 = np.eye(3)
    for q in (-0.7, 0.0, 0.35, 0.9):
        R = rot(a, g * q)
        dR = g * K @ R
        d2R = g * g * K @ K @ R
        c = R @ (c0 - h) + h
        dc = dR @ (c0 - h)
        d2c = d2R @ (c0 - h)
        J = R @ J0 @ R.T + m * (c @ c * I3 - np.outer(c, c))
        dJ = (
            dR @ J0 @ R.T
            + R @ J0 @ dR.T
            + m * (2 * c @ dc * I3 - np.outer(dc, c) - np.outer(c, dc))
        )
        d2J = (
            d2R @ J0 @ R.T
            + 2 * dR @ J0 @ dR.T
            + R @ J0 @ d2R.T
            + m
            * (
                2 * (dc @ dc + c @ d2c) * I3
                - np.outer(d2c, c)
                - 2 * np.outer(dc, dc)
                - np.outer(c, d2c)
            )
        )
        sJ = np.abs(J).max()  # kg m^2; J's errors scale with it (and with (2 g)^3)
        # fd: truncation delta^2/6 d3x/dq3 (module docstring); twist: exact first derivatives
        # analytic: no truncation at all, round-off only
        for mm, tol1, tol2 in ((fd, 1e-8, 1e-7), (tw, 1e-13, 1e-9), (an, 1e-13, 1e-12)):
            D = mm.derivatives([q])
            np.testing.assert_allclose(D.r_cm, c, rtol=0, atol=1e-13)
            np.testing.assert_allclose(D.J, J, rtol=0, atol=1e-13 * sJ)
            np.testing.assert_allclose(D.dr_cm[:, 0], dc, rtol=0, atol=tol1)
            np.testing.assert_allclose(D.H_cm[0, 0], d2c, rtol=0, atol=tol2)
            np.testing.assert_allclose(D.dJ[0], dJ, rtol=0, atol=3 * tol1 * sJ)
            np.testing.assert_allclose(D.HJ[0, 0], d2J, rtol=0, atol=3 * tol2 * sJ)


def two_joint_chain():
    """Two chained hinges driven by two variables (mixed Hessian terms non-zero)."""
    ref = Reference(S=1.0, c=1.0, b=1.0)
    pf = Planform("w", "body", (Section((0.0, 0.0, 0.0), 1.0), Section((0.0, 1.0, 0.0), 1.0)))
    mv = (MorphVariable("a", -1.0, 1.0), MorphVariable("b", -1.0, 1.0))
    joints = (
        Joint("j1", "body", (0.1, 0.2, 0.0), (1.0, 0.2, 0.1), {"a": 1.0, "b": 0.5}),
        Joint("j2", "j1", (0.0, 0.8, 0.05), (0.1, 0.3, 1.0), {"b": -2.0}),
    )
    rng = np.random.default_rng(4)
    masses = (
        MassPart("body", "body", 5.0, (0.1, 0.0, 0.0), tuple(map(tuple, random_inertia(rng, 5)))),
        MassPart("p1", "j1", 1.0, (0.0, 0.5, 0.0), tuple(map(tuple, random_inertia(rng, 1)))),
        MassPart("p2", "j2", 0.7, (-0.1, 1.1, 0.1), tuple(map(tuple, random_inertia(rng, 0.7)))),
    )
    return Aircraft("chain", ref, mv, joints, (pf,), masses)


def test_mixed_hessian_fd_vs_twist():
    ac = two_joint_chain()
    fd, tw = MassModel(ac), MassModel(ac, mode="twist")
    assert fd.coupled.tolist() == [[1, 1], [1, 1]]
    for q in ([0.3, -0.4], [-0.8, 0.6]):
        A, B = fd.derivatives(q), tw.derivatives(q)
        assert np.abs(B.HX[0, 1]).max() > 0.1  # mixed terms matter here
        np.testing.assert_allclose(A.dX, B.dX, rtol=0, atol=1e-8)
        np.testing.assert_allclose(A.HX, B.HX, rtol=0, atol=1e-7)
        np.testing.assert_allclose(A.dJ, B.dJ, rtol=0, atol=1e-8)
        np.testing.assert_allclose(A.HJ, B.HJ, rtol=0, atol=1e-6)


def random_tree(seed):
    """Five hinges in a branching tree (two off the body, chains of two and three),
    three variables each driving several hinges with random gains: every pair of
    variables is coupled, so all mixed Hessian terms are in play."""
    rng = np.random.default_rng(seed)
    ref = Reference(S=1.0, c=1.0, b=1.0)
    pf = Planform("w", "body", (Section((0.0, 0.0, 0.0), 1.0), Section((0.0, 1.0, 0.0), 1.0)))
    names = ("a", "b", "c")
    mv = tuple(MorphVariable(k, -1.0, 1.0) for k in names)
    parents = ("body", "j0", "body", "j2", "j3")
    joints, masses = [], [
        MassPart("body", "body", 5.0, tuple(rng.uniform(-0.2, 0.2, 3)),
                 tuple(map(tuple, random_inertia(rng, 5.0)))),
    ]  # fmt: skip
    for j, par in enumerate(parents):
        drive = {k: float(rng.uniform(-2.0, 2.0)) for k in names if rng.uniform() < 0.7}
        drive = drive or {"a": 1.3}
        axis = tuple(rng.normal(size=3))
        joints.append(Joint(f"j{j}", par, tuple(rng.uniform(-0.6, 0.6, 3)), axis, drive))
        mj = float(rng.uniform(0.3, 2.0))
        masses.append(
            MassPart(f"p{j}", f"j{j}", mj, tuple(rng.uniform(-1.0, 1.0, 3)),
                     tuple(map(tuple, random_inertia(rng, mj))))
        )  # fmt: skip
    return Aircraft("tree", ref, mv, tuple(joints), (pf,), tuple(masses))


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_analytic_derivatives_vs_central_differences(seed):
    """Analytic (twist) Jacobian and Hessian against central differences taken here,
    independently of the model's own difference modes: dX, dJ from positions at
    q +- 1e-6 (truncation ~1e-12 r g^3, round-off ~1e-10), HX, HJ from the analytic
    Jacobian at q +- 1e-5, on random shapes of a coupled random tree."""
    ac = random_tree(seed)
    an = MassModel(ac, mode="analytic")
    assert an.coupled.min() == 1
    rng = np.random.default_rng(100 + seed)
    n = ac.n_morph
    for _ in range(4):
        q = rng.uniform(-1.0, 1.0, n)
        D = an.derivatives(q)
        for k in range(n):
            e = np.zeros(n)
            e[k] = 1e-6
            dX = (an.lumps(q + e) - an.lumps(q - e)) / 2e-6
            dJ = (an.mass_properties(q + e)[1] - an.mass_properties(q - e)[1]) / 2e-6
            assert np.abs(D.dX[k] - dX).max() <= 1e-8 * np.abs(D.dX).max()
            assert np.abs(D.dJ[k] - dJ).max() <= 1e-8 * np.abs(D.dJ).max()
            e[k] = 1e-5
            Dp, Dm = an.derivatives(q + e), an.derivatives(q - e)
            HX = (Dp.dX - Dm.dX) / 2e-5  # row k: d/dq_k of every dX[v]
            HJ = (Dp.dJ - Dm.dJ) / 2e-5
            assert np.abs(D.HX[k] - HX).max() <= 1e-6 * np.abs(D.HX).max()
            assert np.abs(D.HJ[k] - HJ).max() <= 1e-6 * np.abs(D.HJ).max()
        assert np.abs(D.HX[0, 1]).max() > 1e-2  # mixed terms are really exercised
        np.testing.assert_array_equal(D.HX, D.HX.transpose(1, 0, 2, 3))


def test_gull_fd_vs_analytic(gull, model):
    """The paper's central differences (delta 1e-4) against the analytic derivatives on
    random gull-wing shapes: the fd truncation error of the module docstring."""
    an = MassModel(gull, mode="analytic")
    rng = np.random.default_rng(7)
    for _ in range(5):
        q = rng.uniform(gull.q_lower, gull.q_upper)
        A, B = model.derivatives(q), an.derivatives(q)
        np.testing.assert_array_equal(A.X, B.X)
        np.testing.assert_allclose(A.dX, B.dX, rtol=0, atol=3e-9)
        np.testing.assert_allclose(A.HX, B.HX, rtol=0, atol=1e-7)
        np.testing.assert_allclose(A.dJ, B.dJ, rtol=0, atol=1e-8)
        np.testing.assert_allclose(A.HJ, B.HJ, rtol=0, atol=1e-6 * np.abs(B.J).max())


def test_gull_fd_vs_twist(gull, model):
    tw = MassModel(gull, mode="twist")
    rng = np.random.default_rng(5)
    for _ in range(5):
        q = rng.uniform(gull.q_lower, gull.q_upper)
        A, B = model.derivatives(q), tw.derivatives(q)
        np.testing.assert_allclose(A.dX, B.dX, rtol=0, atol=3e-9)
        np.testing.assert_allclose(A.HX, B.HX, rtol=0, atol=1e-7)
        np.testing.assert_allclose(A.dJ, B.dJ, rtol=0, atol=1e-8)


# --------------------------------------------- (d), (e) smooth morph history
def history(gull):
    rng = np.random.default_rng(6)
    mid = 0.5 * (gull.q_lower + gull.q_upper)
    amp = 0.3 * (gull.q_upper - gull.q_lower)
    w = rng.uniform(1.0, 4.0, gull.n_morph)
    ph = rng.uniform(0, 2 * np.pi, gull.n_morph)

    def qpa(t):
        s = np.sin(w * t + ph)
        co = np.cos(w * t + ph)
        return mid + amp * s, amp * w * co, -amp * w * w * s

    return qpa


@pytest.mark.parametrize("mode", ["fd", "twist", "analytic"])
def test_lump_velocity_acceleration_vs_time_differences(gull, mode):
    mm = MassModel(gull, mode=mode)
    qpa = history(gull)
    h = 1e-3
    for t in (0.0, 0.37, 1.21):
        s = mm.evaluate(*qpa(t))
        Xp, X0, Xm = (mm.lumps(qpa(t + k * h)[0]) for k in (1, 0, -1))
        np.testing.assert_allclose(s.X, X0, rtol=0, atol=1e-15)
        Vt = (Xp - Xm) / (2 * h)  # O(h^2) ~ 1e-7
        At = (Xp - 2 * X0 + Xm) / h**2
        scale_v = np.abs(s.V).max()
        scale_a = np.abs(s.A).max()
        assert scale_v > 0.05 and scale_a > 0.05
        np.testing.assert_allclose(s.V, Vt, rtol=0, atol=2e-6 * max(scale_v, 1))
        np.testing.assert_allclose(s.A, At, rtol=0, atol=2e-5 * max(scale_a, 1))
        # CM derivatives are the lump sums
        np.testing.assert_allclose(s.dd, mm.m @ s.V / mm.mass, rtol=0, atol=1e-15)
        np.testing.assert_allclose(s.ddd, mm.m @ s.A / mm.mass, rtol=0, atol=1e-15)
        # Jdot vs time difference of J
        Jp = mm.mass_properties(qpa(t + h)[0])[1]
        Jm = mm.mass_properties(qpa(t - h)[0])[1]
        np.testing.assert_allclose(s.Jdot, (Jp - Jm) / (2 * h), rtol=0, atol=1e-5)


def test_h_rel_and_hdot_rel_vs_time_derivative(gull, model):
    qpa = history(gull)
    h = 1e-4
    for t in (0.1, 0.8):
        s = model.evaluate(*qpa(t))
        np.testing.assert_allclose(
            s.h_rel, np.einsum("l,la->a", model.m, np.cross(s.X, s.V)), rtol=0, atol=1e-15
        )
        sp, sm = model.evaluate(*qpa(t + h)), model.evaluate(*qpa(t - h))
        hdot_t = (sp.h_rel - sm.h_rel) / (2 * h)
        assert np.abs(s.hdot_rel).max() > 0.01
        np.testing.assert_allclose(s.hdot_rel, hdot_t, rtol=0, atol=1e-6)
        dd_t = (sp.d - sm.d) / (2 * h)
        ddd_t = (sp.dd - sm.dd) / (2 * h)
        np.testing.assert_allclose(s.dd, dd_t, rtol=0, atol=1e-8)
        np.testing.assert_allclose(s.ddd, ddd_t, rtol=0, atol=1e-6)


# --------------------------------------------- (f) antisymmetric / asymmetric
def test_antisymmetric_gull_no_morphing_forces(gull, model):
    names = gull.morph_names
    iL, iR = names.index("gull_left"), names.index("gull_right")
    n = gull.n_morph
    for th, w, al in ((0.3, 1.0, 2.0), (0.5, -2.0, 5.0), (-0.2, 0.7, -3.0)):
        q, p, pd = np.zeros(n), np.zeros(n), np.zeros(n)
        q[iR], q[iL] = th, -th
        p[iR], p[iL] = w, -w
        pd[iR], pd[iL] = al, -al
        s = model.evaluate(q, p, pd)
        assert abs(s.d[1]) < 1e-12
        np.testing.assert_allclose(s.dd, 0.0, atol=1e-9)
        np.testing.assert_allclose(s.ddd, 0.0, atol=1e-7)
        assert abs(s.h_rel[0]) > 0.05  # wings swing about x: relative angular momentum
        # asymmetric: left gull only -> the left wing turns about its (parallel) hinge
        # lines, so the CM moves only normal to them (the axis is x_b pitched by the wing
        # incidence)
        ax = np.asarray(next(j for j in gull.joints if j.name == "inner_left").axis_b)
        ax = ax / np.linalg.norm(ax)
        qa, pa, pda = np.zeros(n), np.zeros(n), np.zeros(n)
        qa[iL], pa[iL], pda[iL] = th, w, al
        a = model.evaluate(qa, pa, pda)
        assert abs(a.dd @ ax) < 1e-9 and abs(a.ddd @ ax) < 1e-7
        assert np.linalg.norm(a.dd - (a.dd @ ax) * ax) > 1e-3
        assert np.linalg.norm(a.ddd - (a.ddd @ ax) * ax) > 1e-3


# --------------------------------------------- (g) determinism, (h) bad input
def test_deterministic(gull, model):
    qpa = history(gull)
    a = model.evaluate(*qpa(0.5))
    b = model.evaluate(*qpa(0.5))
    c = MassModel(gull).evaluate(*qpa(0.5))
    for f in ("d", "dd", "ddd", "J", "Jdot", "h_rel", "hdot_rel", "X", "V", "A"):
        assert np.array_equal(getattr(a, f), getattr(b, f))
        assert np.array_equal(getattr(a, f), getattr(c, f))


def test_list_inputs_equal_array_inputs(gull, model):
    q, p, pd = history(gull)(0.2)
    a = model.evaluate(q, p, pd)
    b = model.evaluate(q.tolist(), p.tolist(), pd.tolist())
    assert np.array_equal(a.hdot_rel, b.hdot_rel)


def test_bad_input(gull, model):
    n = gull.n_morph
    z = np.zeros(n)
    for args, name in (
        ((np.zeros(n + 1), z, z), "q"),
        ((z, np.zeros(n - 1), z), "p"),
        ((z, z, np.zeros((n, 1))), "pdot"),
        (("abc", z, z), "q"),
        ((np.r_[np.nan, z[1:]], z, z), "q"),
        ((z, np.r_[z[1:], np.inf], z), "p"),
        ((z, z, np.r_[np.nan, z[1:]]), "pdot"),
    ):
        with pytest.raises(ValueError, match=rf"^{name}="):
            model.evaluate(*args)
    with pytest.raises(ValueError, match="^q="):
        model.mass_properties([np.nan] * n)
    with pytest.raises(ValueError, match="^q="):
        model.derivatives([0.0])
    with pytest.raises(ValueError, match="^mode="):
        MassModel(gull, mode="exact-ish")
    with pytest.raises(ValueError, match="^delta="):
        MassModel(gull, delta=0.0)
    with pytest.raises(ValueError, match="^delta="):
        MassModel(gull, delta=float("nan"))


# ------------------------------------------ (g) body-level sums of the compiled path
def _body_rates(mm, q, p, pdot):
    from morphgym.dynamics.mass import body_mass_rates

    X = np.empty_like(mm.X0)
    Jo, vec, Jdot = np.empty((3, 3)), np.empty((5, 3)), np.empty((3, 3))
    body_mass_rates(mm.chain, mm.lump_set, np.asarray(q, float), np.asarray(p, float),
                    np.asarray(pdot, float), X, Jo, vec, Jdot)  # fmt: skip
    return X, Jo, vec, Jdot


def _body_rates_moments(mm, q, p, pdot):
    from morphgym.dynamics.mass import body_mass_rates_moments, body_moments

    bm = body_moments(mm.X0, mm.body, mm.m, mm.chain.parent.shape[0] + 1)
    Jo, vec, Jdot = np.empty((3, 3)), np.empty((5, 3)), np.empty((3, 3))
    body_mass_rates_moments(mm.chain, bm, np.asarray(q, float), np.asarray(p, float),
                            np.asarray(pdot, float), Jo, vec, Jdot)  # fmt: skip
    return Jo, vec, Jdot


@pytest.mark.parametrize("tree", ["gull", 3, 13])
def test_body_mass_rates_equal_lump_sums(gull, tree):
    """body_mass_rates (the mass terms summed body by body from rigid velocity and
    acceleration fields) and body_mass_rates_moments (the same from the bodies'
    design-pose moments, the compiled RK4 path's form) against the lump-by-lump analytic sums of
    MassModel.evaluate, on the gull wing (one variable per body) and on a coupled
    random tree (every pair of variables moves some body: the mixed terms), at random
    shapes, rates and accelerations, some rates exactly zero."""
    ac = gull if tree == "gull" else random_tree(tree)
    mm = MassModel(ac, mode="analytic")
    rng = np.random.default_rng(41)
    n = ac.n_morph
    lo, hi = np.asarray(ac.q_lower), np.asarray(ac.q_upper)
    for k in range(40):
        q = rng.uniform(lo, hi) if tree == "gull" else rng.uniform(-1.0, 1.0, n)
        p = rng.normal(0.0, 2.0, n)
        pdot = rng.normal(0.0, 30.0, n)
        if k % 4 == 0:
            p[rng.integers(n)] = 0.0
        s = mm.evaluate(q, p, pdot)
        X, Jo, vec, Jdot = _body_rates(mm, q, p, pdot)
        np.testing.assert_allclose(X, s.X, rtol=0, atol=1e-14)
        # and the compiled path's form: the bodies' design-pose moments moved with them
        Jo2, vec2, Jdot2 = _body_rates_moments(mm, q, p, pdot)
        pairs = ((Jo, Jo2, s.J), (Jdot, Jdot2, s.Jdot), (vec[0], vec2[0], s.d),
                 (vec[1], vec2[1], s.dd), (vec[2], vec2[2], s.ddd), (vec[3], vec2[3], s.h_rel),
                 (vec[4], vec2[4], s.hdot_rel))  # fmt: skip
        for got, got2, want in pairs:
            assert np.abs(got - want).max() <= 1e-12 * max(np.abs(want).max(), 1e-6)
            assert np.abs(got2 - want).max() <= 1e-12 * max(np.abs(want).max(), 1e-6)


def test_body_mass_rates_vs_time_differences(gull):
    """Independent of the lump kernels: along a smooth morph history, the body-level
    rates equal central time differences of the body-level positions (d, J, h_rel)."""
    mm = MassModel(gull, mode="analytic")
    qpa = history(gull)
    h = 1e-4
    for t in (0.2, 0.9):
        _, J, vec, Jdot = _body_rates(mm, *qpa(t))
        (_, Jp, vp, _), (_, Jm, vm, _) = (_body_rates(mm, *qpa(t + s)) for s in (h, -h))
        assert np.abs(vec[1]).max() > 1e-4 and np.abs(vec[4]).max() > 0.01
        np.testing.assert_allclose(vec[1], (vp[0] - vm[0]) / (2 * h), rtol=0, atol=1e-8)
        np.testing.assert_allclose(vec[2], (vp[1] - vm[1]) / (2 * h), rtol=0, atol=1e-6)
        np.testing.assert_allclose(Jdot, (Jp - Jm) / (2 * h), rtol=0, atol=1e-6)
        np.testing.assert_allclose(vec[4], (vp[3] - vm[3]) / (2 * h), rtol=0, atol=1e-6)
