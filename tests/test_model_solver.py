"""Verification of the assembled problem and the Newton solver."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from foldq.model import fold_angle
from foldq.model.fold import material_field, solve_fold
from foldq.model.geometry import HingeGeometry
from foldq.model.materials import Materials
from foldq.model.mesh import MeshSpec, build_mesh
from foldq.model.solver import FoldSolveError, FoldSolver, SolverOptions

SMALL = MeshSpec(n_pdms=1, n_mid=1, n_top=2, n_hinge=2, n_overlap=1, n_panel=2, q_hinge=1.5)


def _solver(gps=False, contact=True, geometry=None, spec=SMALL, **mat):
    geom = geometry or HingeGeometry()
    solver = FoldSolver(
        build_mesh(geom, spec),
        SolverOptions(generalized_plane_strain=gps, contact=contact),
    )
    return solver, material_field(solver, Materials(**mat))


def _fd_jacobian_error(solver, field, u, lam, h=1e-7):
    _, K = solver.residual_and_tangent(u, field, lam)
    K = K.toarray()
    free = solver.free
    J = np.zeros((free.size, free.size))
    for col, j in enumerate(free):
        du = np.zeros_like(u)
        du[j] = h
        Rp, _ = solver.residual_and_tangent(u + du, field, lam, need_tangent=False)
        Rm, _ = solver.residual_and_tangent(u - du, field, lam, need_tangent=False)
        J[:, col] = (Rp - Rm)[free] / (2 * h)
    Kf = K[np.ix_(free, free)]
    return np.max(np.abs(J - Kf)) / np.max(np.abs(Kf))


@pytest.mark.parametrize("gps", [False, True])
def test_global_tangent_is_fd_jacobian(rng, gps):
    solver, field = _solver(gps=gps)
    X, Y = solver.basis.doflocs
    u = solver.initial_state()
    # a smooth, finite (not infinitesimal) deformation plus small noise
    disp = np.vstack([0.05 * np.sin(0.5 * X + Y), 0.1 * np.cos(0.3 * X) * Y])
    u[: solver.ndof_u] = disp.T.ravel() + 1e-4 * rng.standard_normal(solver.ndof_u)
    if gps:
        u[-1] = 1.05
    u[solver.fixed] = 0.0
    assert _fd_jacobian_error(solver, field, u, 0.7) < 1e-6


CONTACT_SPEC = MeshSpec(n_pdms=1, n_mid=2, n_top=3, n_hinge=3, n_panel=2, q_hinge=1.5)


@pytest.fixture(scope="module")
def penetrating():
    """A solver with contact and a state where the gel face sinks into the panel top.

    The state is the equilibrium without contact, where the gel wraps around the panel corner.
    """
    solver, field = _solver(contact=False, spec=CONTACT_SPEC)
    u, _ = solver.solve(field)
    with_contact, _ = _solver(contact=True, spec=CONTACT_SPEC)
    return with_contact, field, u


@pytest.mark.parametrize("scale", [1.0, 0.93])
def test_contact_energy_force_and_tangent_are_consistent(rng, penetrating, scale):
    solver, field, u = penetrating
    u = scale * u
    e, dofs, _, _ = solver._contact(u, field, need_tangent=False)
    assert e > 0 and dofs.shape[0] >= 1
    assert _fd_jacobian_error(solver, field, u, scale) < 1e-6
    # residual = energy gradient (free dofs)
    R, _ = solver.residual_and_tangent(u, field, scale, need_tangent=False)
    v = np.zeros_like(u)
    v[solver.free] = rng.standard_normal(solver.free.size)
    h = 1e-6
    dE = (solver.energy(u + h * v, field, scale) - solver.energy(u - h * v, field, scale)) / (2 * h)
    assert dE == pytest.approx(R @ v, rel=1e-6)


def test_contact_off_has_no_contact_terms(penetrating):
    _, field, u = penetrating
    solver, _ = _solver(contact=False, spec=CONTACT_SPEC)
    assert solver._contact(u, field, True) == (0.0, None, None, None)


def _rotation(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


@pytest.mark.parametrize("contact", [False, True])
def test_rigid_motion_of_undeformed_state_has_zero_residual(contact):
    solver, field = _solver(contact=contact)
    X = solver.basis.doflocs
    x = _rotation(0.7) @ X + np.array([[0.3], [-1.2]])
    u = solver.initial_state()
    u[: solver.ndof_u] = (x - X).T.ravel()
    R, _ = solver.residual_and_tangent(u, field, 0.0, need_tangent=False)
    R0, _ = solver.residual_and_tangent(solver.initial_state(), field, 1.0, need_tangent=False)
    assert np.linalg.norm(R) < 1e-8 * np.linalg.norm(R0)


def test_rigid_motion_of_uniformly_swollen_state_has_zero_residual():
    # both materials swell by the same eps: free swelling (with the out-of-plane stretch s of
    # generalised plane strain) followed by a rigid motion is stress free
    eps = 0.3
    solver, field = _solver(gps=True, swelling_strain=eps, pdms_swelling_strain=eps)
    X = solver.basis.doflocs
    x = (1 + eps) * _rotation(-1.1) @ X + np.array([[2.0], [0.5]])
    u = solver.initial_state()
    u[: solver.ndof_u] = (x - X).T.ravel()
    u[-1] = 1 + eps
    R, _ = solver.residual_and_tangent(u, field, 1.0, need_tangent=False)
    Rref, _ = solver.residual_and_tangent(solver.initial_state(), field, 1.0,
                                          need_tangent=False)
    assert np.linalg.norm(R) < 1e-10 * np.linalg.norm(Rref)
    assert solver.energy(u, field, 1.0) == pytest.approx(0.0, abs=1e-12)


def test_zero_swelling_gives_zero_angle():
    assert abs(fold_angle(swelling_strain=0.0)) < 1e-12


def test_angle_changes_sign_with_swelling():
    a_plus = fold_angle(swelling_strain=1e-3)
    a_minus = fold_angle(swelling_strain=-1e-3)
    assert a_plus > 0
    assert abs(a_plus + a_minus) < 0.02 * abs(a_plus)  # odd to first order in eps


def test_contact_prevents_interpenetration():
    res = solve_fold(h_gel=0.779, h_pdms=0.473, refine=2)
    solver = FoldSolver(res.hmesh, SolverOptions())
    loc = solver.basis.doflocs
    x = res.deformed
    xm = x[:, solver._master]
    d = xm[:, 1:] - xm[:, :-1]
    gaps = []
    for node in solver._slave:
        r = x[:, node : node + 1] - xm[:, :-1]
        t = (r * d).sum(axis=0) / (d * d).sum(axis=0)
        g = (d[0] * r[1] - d[1] * r[0]) / np.hypot(*d)
        ok = (t >= 0) & (t <= 1)
        if ok.any():
            gaps.append(g[ok].max())
    assert loc.shape[1] == x.shape[1]
    assert min(gaps) > -0.01  # mm; without contact the gel sinks ~0.1 mm into the panel


def test_on_mesh_matches_a_fresh_solver():
    g1, g2 = HingeGeometry(), HingeGeometry(h_gel=0.8, h_pdms=0.45)
    spec = MeshSpec()
    s1 = FoldSolver(build_mesh(g1, spec))
    s2 = s1.on_mesh(build_mesh(g2, spec))
    fresh = FoldSolver(build_mesh(g2, spec))
    mats = Materials()
    u_moved, _ = s2.solve(material_field(s2, mats))
    u_fresh, _ = fresh.solve(material_field(fresh, mats))
    assert np.array_equal(s2._slave, fresh._slave)
    assert np.array_equal(s2._master, fresh._master)
    np.testing.assert_allclose(u_moved, u_fresh, rtol=0, atol=1e-8)


def test_fold_solve_error_carries_load_fraction():
    solver, field = _solver(spec=MeshSpec())
    solver.options = dataclasses.replace(
        solver.options, max_iter=2, initial_step=0.25, min_step=0.05
    )
    with pytest.raises(FoldSolveError) as info:
        solver.solve(field)
    err = info.value
    assert 0.0 <= err.load_fraction < 1.0
    assert f"{err.load_fraction:.3f}" in str(err)


@pytest.mark.parametrize(
    "params, name",
    [
        ({"h_gle": 0.6}, "h_gle"),
        ({"nu_gel": 0.5}, "nu_gel"),
        ({"nu_pdms": 0.7}, "nu_pdms"),
        ({"E_gel": 0.0}, "E_gel"),
        ({"E_pdms": -5.0}, "E_pdms"),
        ({"h_gel": float("nan")}, "h_gel"),
        ({"h_pdms": -0.1}, "h_pdms"),
        ({"h_pdms": 0.9, "panel": "fixed"}, "h_pdms"),  # no groove left in the 0.8 mm panel
        ({"hinge_width": 19.0}, "hinge_width"),
        ({"swelling_strain": "0.9"}, "swelling_strain"),
        ({"swelling_strain": 5.0}, "swelling_strain"),
        ({"refine": 0}, "refine"),
        ({"variant": "hinge"}, "variant"),
        ({"energy": "current"}, "energy"),
        ({"bc": "clamped"}, "bc"),
    ],
)
def test_invalid_parameters_raise_value_error_naming_them(params, name):
    with pytest.raises(ValueError, match=name):
        fold_angle(**params)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"n_hinge": 0}, "n_hinge"),
        ({"n_top": 2.5}, "n_top"),
        ({"q_mid": 0.5}, "q_mid"),
        ({"q_hinge": float("inf")}, "q_hinge"),
    ],
)
def test_invalid_mesh_spec(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MeshSpec(**kwargs)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"contact_penalty": 0.0}, "contact_penalty"), ({"contact_smoothing": -1.0},
                                                     "contact_smoothing"),
     ({"max_iter": 0}, "max_iter"), ({"rtol": float("nan")}, "rtol"),
     ({"warm_max_iter": 0}, "warm_max_iter"), ({"warm_max_iter": True}, "warm_max_iter")],
)
def test_invalid_solver_options(kwargs, name):
    with pytest.raises(ValueError, match=name):
        SolverOptions(**kwargs)


def test_refined_spec_subdivides():
    spec = MeshSpec(q_hinge=1.44)
    fine = spec.refined(2)
    assert fine.n_hinge == 2 * spec.n_hinge and fine.q_hinge == pytest.approx(1.2)
    x1 = np.unique(build_mesh(HingeGeometry(), spec).mesh.p[0])
    x2 = np.unique(build_mesh(HingeGeometry(), fine).mesh.p[0])
    hinge1 = x1[x1 <= 1.0 + 1e-12]
    assert np.all(np.min(np.abs(hinge1[:, None] - x2[None, :]), axis=1) < 1e-12)


def _contact_vectors(solver, field, u):
    e, dofs, force, K = solver._contact(u, field, need_tangent=True)
    f = np.zeros(u.size)
    Kd = np.zeros((u.size, u.size))
    if dofs is not None:
        np.add.at(f, dofs.ravel(), force.ravel())
        for a in range(dofs.shape[0]):
            Kd[np.ix_(dofs[a], dofs[a])] += K[a]
    return e, f, Kd


@pytest.mark.parametrize("depth", [0.002, 0.02])  # cubic and quadratic penalty branches
@pytest.mark.parametrize("where", ["vertex", "segment"])
def test_contact_kernel_fd(depth, where):
    """Contact energy, force and tangent on a synthetic V-shaped (concave) master chain.

    A node below the V's vertex has no perpendicular projection on either segment and is
    pushed away from the vertex (vertex branch); a node below a segment's middle uses the
    perpendicular gap.
    """
    solver, field = _solver()
    loc = solver.basis.doflocs
    nodes = np.arange(4)  # any four distinct nodes, moved to the wanted positions
    target = {
        0: (0.0, 0.0), 1: (1.0, -0.2), 2: (2.0, 0.0),  # master chain: a V with its tip at x=1
        3: (1.0 + (0.0 if where == "vertex" else 0.5), -0.2 - depth),
    }
    if where == "segment":
        target[3] = (1.5, -0.1 - depth * math.hypot(1.0, 0.2))
    u = solver.initial_state()
    for n in nodes:
        u[2 * n : 2 * n + 2] = np.array(target[n]) - loc[:, n]
    solver._master = nodes[:3]
    solver._slave = nodes[3:]
    e, f, K = _contact_vectors(solver, field, u)
    assert e > 0
    h = 1e-6
    dofs = np.arange(8)
    for j in dofs:
        du = np.zeros_like(u)
        du[j] = h
        ep, fp, _ = _contact_vectors(solver, field, u + du)
        em, fm, _ = _contact_vectors(solver, field, u - du)
        assert (ep - em) / (2 * h) == pytest.approx(f[j], rel=1e-6, abs=1e-9 * np.abs(f).max())
        np.testing.assert_allclose((fp - fm)[dofs] / (2 * h), K[dofs, j], rtol=1e-5,
                                   atol=1e-6 * np.abs(K).max())
    # the slave is pushed up (away from the panel), the reaction acts on the master nodes
    assert f[7] < 0 and f[1] + f[3] + f[5] > 0


# ------------------------------------------------------- every failure is FoldSolveError
def _check_error(err: FoldSolveError, text: str, fraction: float | None = 0.0):
    import pickle

    assert text in err.reason
    if fraction is not None:
        assert err.load_fraction == fraction
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is FoldSolveError and str(back) == str(err)


@pytest.mark.parametrize("kw", [{"h_gel": 1e-300}, {"h_pdms": 1e-300}, {"hinge_width": 1e-300},
                                {"hinge_width": 1e-12}])
def test_degenerate_mesh_is_fold_solve_error(kw):
    # HingeGeometry alone allows these (model.params rejects them first); the solver must not
    # raise scikit-fem's bare Exception, SuperLU's RuntimeError or return an angle from NaNs
    with pytest.raises(FoldSolveError) as info:
        FoldSolver(build_mesh(HingeGeometry(**kw), MeshSpec()))
    _check_error(info.value, "degenerate mesh")


def test_zero_jacobian_from_scikit_fem_is_fold_solve_error():
    # two nodes on top of each other in one element: extent check passes, Jacobian is zero
    from foldq.model.solver import make_basis
    from skfem import ElementQuad2, MeshQuad

    mesh = MeshQuad(np.array([[0.0, 1.0, 1.0, 1.0], [0.0, 0.0, 1.0, 0.0]]),
                    np.array([[0], [1], [2], [3]]))
    with pytest.raises(FoldSolveError) as info:
        make_basis(mesh, ElementQuad2(), 4)
    _check_error(info.value, "degenerate mesh")


def test_singular_tangent_is_fold_solve_error():
    # no stiffness in the PDMS: the panel nodes have empty rows, the tangent at rest is singular
    solver, field = _solver()
    gel = (solver.hmesh.material == 1)[:, None]
    soft = dataclasses.replace(field, mu=np.where(gel, field.mu, 0.0),
                               kappa=np.where(gel, field.kappa, 0.0))
    with pytest.raises(FoldSolveError) as info:
        solver.solve(soft)
    _check_error(info.value, "singular tangent")
    import scipy.sparse as sp

    with pytest.raises(FloatingPointError, match="singular"):
        FoldSolver.factorize(sp.csc_matrix(np.array([[1.0, 0.0], [0.0, 0.0]])))


def test_nan_material_is_fold_solve_error():
    solver, field = _solver()
    bad = dataclasses.replace(field, mu=np.where(solver.hmesh.material[:, None] == 1,
                                                 np.nan, field.mu))
    with pytest.raises(FoldSolveError) as info:
        solver.solve(bad)
    _check_error(info.value, "non-finite")


def test_non_finite_result_is_never_an_angle():
    from foldq.model.fold import fold_result

    solver, field = _solver()
    u, stats = solver.solve(field)
    u[::7] = np.nan
    with pytest.raises(FoldSolveError) as info:
        fold_result(solver, u, stats, {})
    _check_error(info.value, "non-finite fold angle", 1.0)


def test_non_convergence_reason_names_the_last_failure():
    solver, field = _solver(spec=MeshSpec())
    solver.options = dataclasses.replace(solver.options, max_iter=2, initial_step=0.25,
                                         min_step=0.05)
    with pytest.raises(FoldSolveError) as info:
        solver.solve(field)
    _check_error(info.value, "; last failure: no convergence in 2 iterations", None)


def test_memory_error_is_not_a_degenerate_mesh(monkeypatch):
    # a transient MemoryError must reach the caller as itself (never stored as the model's
    # permanent FoldSolveError)
    from foldq.model import numerics

    def boom(*a, **k):
        raise MemoryError("no room")

    monkeypatch.setattr(numerics, "Basis", boom)
    with pytest.raises(MemoryError):
        FoldSolver(build_mesh(HingeGeometry(), SMALL))


def test_failed_solves_print_nothing(capfd, recwarn, caplog):
    # a physical non-convergence (nearly incompressible PDMS) and a degenerate mesh: the
    # error is raised; no warnings, nothing on stderr, no log record at WARNING or above
    # (which Python's last-resort handler would print when the caller configured no logging)
    import logging

    from foldq.model.fold import FoldModel

    caplog.set_level(logging.DEBUG, logger="foldq.model")
    from foldq.model.spec import parse

    with pytest.raises(FoldSolveError):
        fold_angle(nu_pdms=0.499999)
    spec = parse()
    bad = dataclasses.replace(spec, geometry=HingeGeometry(hinge_width=1e-300))
    with pytest.raises(FoldSolveError):
        FoldModel().solve_spec(bad)
    out, err = capfd.readouterr()
    assert out == "" and err == ""
    assert len(recwarn) == 0
    assert [r for r in caplog.records if r.levelno >= logging.WARNING] == []
    assert any("fold solve failed" in r.getMessage() for r in caplog.records)  # at DEBUG


def test_3d_contact_is_the_2d_contact_in_every_layer(penetrating):
    # model.contact is shared: a 3D state that is the 2D state in every z-layer of the
    # quadratic hexahedra (whose x-y nodes are the 2D nodes) has 3 layers x the 2D contact
    from foldq.model.fold import material_arrays
    from foldq.model.solid3d import Solid3DSolver

    solver2, field2, u2 = penetrating
    s3 = Solid3DSolver(solver2.hmesh, SolverOptions(), half_width=1.0, n_z=1, quadratic=True)
    loc2, loc3 = solver2.basis.doflocs, s3.basis.doflocs
    key = {(round(x, 9), round(y, 9)): i for i, (x, y) in enumerate(loc2.T)}
    idx = np.array([key[(round(x, 9), round(y, 9))] for x, y in loc3[:2].T])
    u3 = np.zeros(s3.ndof)
    u3.reshape(-1, 3)[:, :2] = u2[: solver2.ndof_u].reshape(-1, 2)[idx]
    e2, d2, f2, _ = solver2._contact(u2, field2, True)
    e3, d3, f3, K3 = s3._contact(u3, material_arrays(s3.material3d, s3.nq, Materials()), True)
    assert len(s3._layers) == 3 and e2 > 0
    # extrude() rounds the grid lines to 1e-12 mm; the penalty's relative sensitivity to a
    # node position is ~3 / gap ~ 300 per mm, hence agreement to ~1e-10, not to round-off
    assert e3 == pytest.approx(3 * e2, rel=1e-9)
    F2 = np.bincount(d2.ravel(), f2.ravel(), minlength=solver2.ndof).reshape(-1, 2)
    F3 = np.bincount(d3.ravel(), f3.ravel(), minlength=s3.ndof).reshape(-1, 3)
    np.testing.assert_allclose(F3[:, :2], F2[idx], rtol=1e-9, atol=1e-9 * np.abs(F2).max())
    assert np.all(F3[:, 2] == 0.0) and K3.shape == (d3.shape[0], 6, 6)
