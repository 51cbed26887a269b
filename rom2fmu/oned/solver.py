"""Backward-Euler (or BDF2) time integration of a 1D network with one monolithic Newton system.

Each step solves R(U) = 0 for all nodal (S, Q) and joint multipliers at once:
elements (:mod:`elements`), segment ends and outlets (:mod:`boundaries`), joints
(:mod:`junctions`), each a compiled loop adding into one residual vector. The Jacobian is
assembled from element blocks into a fixed sparse pattern (forward differences of each
element's residual) and factorised with SuperLU (:mod:`sparse_lu`). The factorisation is
kept across Newton iterations and time steps while Newton still converges quickly (a
contraction of at least ``_REUSE_RATE`` per iteration) and rebuilt otherwise.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from numba import njit
from threadpoolctl import threadpool_limits

from rom2fmu.errors import InputError
from rom2fmu.oned.boundaries import Boundaries
from rom2fmu.oned.elements import element_arrays, stenosis_friction
from rom2fmu.oned.junctions import Junctions
from rom2fmu.oned.kernels import add_element_residuals, element_jacobians
from rom2fmu.oned.mesh import Mesh, build_mesh, initial_state
from rom2fmu.oned.model import OneDModel
from rom2fmu.oned.sparse_lu import SparseLU
from rom2fmu.oned.work import check_work
from rom2fmu.progress import Progress

#: outlet RCR discretisations of :func:`solve`
RCR_SCHEMES = ("convolution", "implicit")
_MAX_ITER = 30
_REUSE_RATE = 0.25      # keep a factorisation while each iteration shrinks the residual this much
_MIN_ITERS = 3          # residual evaluations a step needs with a fresh factorisation (the last confirms)
_REBUILD_COST = 6       # a Jacobian and its factorisation, counted in Newton iterations


@dataclass
class OneDResult:
    """Saved states of a run: ``times_s`` (n_save,), nodal ``area_cm2`` and ``flow_ml_s``
    (n_save, n_nodes); per-segment fields in svOneDSolver's layout via :meth:`segment`."""

    model: OneDModel
    mesh: Mesh
    times_s: np.ndarray
    area_cm2: np.ndarray
    flow_ml_s: np.ndarray
    stats: dict = field(default_factory=dict)

    def segment(self, k: int) -> dict[str, np.ndarray]:
        """Fields of segment number ``k`` (position in the deck), each (n_nodes_seg, n_save):
        rows FE nodes inlet -> outlet, columns saved times (as svOneDSolver's .dat files).
        Keys: flow, area, pressure, Re, wss (CGS); Re and the Poiseuille wss are taken on the
        section the fluid sees (the lumen, or the reference section of SMALL_DISPLACEMENT walls)."""
        nodes = np.arange(self.mesh.first_node[k], self.mesh.last_node[k] + 1)
        s = self.area_cm2[:, nodes].T
        q = self.flow_ml_s[:, nodes].T
        wall = self.mesh.wall_node.take(nodes)
        p = wall.pressure(s.T).T
        sec = wall.section(s.T).T
        rho, mu = self.mesh.fluid.rho[k], self.mesh.fluid.mu[k]
        r = np.sqrt(sec / np.pi)
        return {"flow": q, "area": s, "pressure": p,
                "Re": rho / mu * q / np.sqrt(sec) * np.sqrt(4.0 / np.pi),
                "wss": 4.0 * mu * q / (np.pi * r ** 3)}


class _Assembler:
    """Fixed sparse pattern of the Jacobian and the scatter of residual/Jacobian values."""

    def __init__(self, mesh: Mesh, bcs: Boundaries, junctions: Junctions) -> None:
        self.mesh, self.bcs, self.junctions = mesh, bcs, junctions
        n = mesh.n_dof
        ed = mesh.el_dofs.T                       # (4, n_el)
        rows = [np.broadcast_to(ed[:, None, :], (4, 4, ed.shape[1])).ravel()]
        cols = [np.broadcast_to(ed[None, :, :], (4, 4, ed.shape[1])).ravel()]
        r, c = bcs.ends.pattern()
        rows.append(r)
        cols.append(c)
        r, c = junctions.pattern()
        rows.append(r)
        cols.append(c)
        fixed = bcs.prescribed.dofs
        rows.append(fixed)
        cols.append(fixed)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        self.n_entries = rows.size
        self.keep = ~np.isin(rows, fixed)
        self.keep[-fixed.size:] = True
        key = cols.astype(np.int64) * n + rows
        uniq, self.slot = np.unique(key, return_inverse=True)
        self.indices = (uniq % n).astype(np.int32)
        self.indptr = np.searchsorted(uniq // n, np.arange(n + 1)).astype(np.int32)
        self.nnz = uniq.size
        self.n = n
        self.kernel_data = element_arrays(mesh)

    def residual(self, u: np.ndarray, u_star: np.ndarray, friction: np.ndarray, dt: float,
                 stabilize: bool, fixed_values: np.ndarray) -> np.ndarray:
        res = np.zeros(self.n)
        add_element_residuals(u, u_star, self.mesh.el_node, *self.kernel_data, friction, dt, stabilize, res)
        self.bcs.ends.add_residual(u, dt, res)
        self.junctions.add_residual(u, res)
        fixed = self.bcs.prescribed.dofs
        res[fixed] = u[fixed] - fixed_values
        return res

    def jacobian(self, u: np.ndarray, u_star: np.ndarray, friction: np.ndarray, dt: float,
                 stabilize: bool) -> sp.csc_matrix:
        jel = np.empty((4, 4, self.mesh.el_h.size))   # [row, col, element]
        element_jacobians(u, u_star, self.mesh.el_node, *self.kernel_data, friction, dt, stabilize, jel)
        vals = [jel.ravel()]
        vals.append(self.bcs.ends.jacobian(u, dt))
        vals.append(self.junctions.jacobian(u))
        vals.append(np.ones(self.bcs.prescribed.dofs.size))
        vals = np.concatenate(vals) * self.keep
        data = np.bincount(self.slot, vals, minlength=self.nnz)
        return sp.csc_matrix((data, self.indices, self.indptr), shape=(self.n, self.n))


def solve(model: OneDModel, progress: Progress | None = None, rcr_scheme: str | None = None,
          initial_pressure_barye: float | None = None, time_scheme: str = "euler",
          force: bool = False) -> OneDResult:
    """Run the deck's time integration; return the saved states.

    ``time_scheme``: "euler" (backward Euler, svOneDSolver's scheme, default) or "bdf2"
    (second order, L-stable; the first step is backward Euler). With "bdf2" the outlet
    states use BDF2 too, so ``rcr_scheme`` must be "implicit".

    ``initial_pressure_barye``: start every vessel and outlet state at this pressure (at
    rest) instead of the reference pressure, which shortens the start-up transient.

    ``rcr_scheme``: "convolution" (svOneDSolver's exponential convolution of the outlet
    pressure, one step behind) or "implicit" (the RCR's capacitor pressure integrated with
    the time scheme, in the same Newton system). The default (None) is the reference's own
    pair, so that a deck gives svOneDSolver's numbers: "convolution" with backward Euler,
    "implicit" with BDF2 (the convolution has no BDF2 form). The two differ by about 1 %
    where an outlet time constant spans few steps (bifurcation_RCR: 24 ms, 22 steps).
    ``stats["rcr_scheme"]`` of the result says which ran.
    Raises ``InputError`` (naming the deck) when Newton fails or an area turns negative, and
    before any work for a run estimated at over an hour or 4 GB of saved states
    (``rom2fmu.oned.work``) unless ``force``.
    """
    progress = progress or Progress.silent()
    opts = model.options
    if opts is None:
        raise InputError(f"{model.source}: SOLVEROPTIONS: missing; add the card")
    if not force:
        check_work(model)
    if rcr_scheme is None:
        rcr_scheme = "convolution" if time_scheme == "euler" else "implicit"
    if rcr_scheme not in RCR_SCHEMES or time_scheme not in ("euler", "bdf2"):
        raise ValueError(f"unknown rcr_scheme {rcr_scheme!r} or time_scheme {time_scheme!r}")
    if time_scheme == "bdf2" and rcr_scheme == "convolution":
        raise ValueError("the convolution RCR exists for backward Euler only")
    first, last = _end_nodes(model)
    n_nodes = int(last[-1] + 1)
    junctions = Junctions.from_model(model, first, last, 2 * n_nodes)
    mesh = build_mesh(model, junctions.n_multipliers)
    junctions = junctions.on_mesh(mesh)
    bcs = Boundaries.build(model, mesh, rcr_scheme=rcr_scheme, initial_pressure=initial_pressure_barye)
    asm = _Assembler(mesh, bcs, junctions)

    index = model.segment_index()
    sten = np.array([k for k, s in enumerate(model.segments) if s.loss == "STENOSIS"], int)
    sten_up = np.array([index[model.segments[k].upstream_segment] for k in sten], int)
    base_friction = mesh.fluid.friction[mesh.el_seg]
    sten_el = [np.flatnonzero(mesh.el_seg == k) for k in sten]

    def friction(u):
        if sten.size == 0:
            return base_friction
        f = base_friction.copy()
        for els, val in zip(sten_el, stenosis_friction(mesh, u, sten, sten_up)):
            f[els] = val
        return f

    newton = _Newton(model, mesh, asm, bcs, junctions, friction)
    # the BLAS calls here are on vectors and thin matrices: extra BLAS threads only spin
    # (measured: 2.7x the CPU time on 14_AortoFem with OpenBLAS's default threads)
    with threadpool_limits(limits=1, user_api="blas"):
        result = _integrate(model, mesh, bcs, newton, progress, time_scheme, initial_pressure_barye)
    result.stats["rcr_scheme"] = rcr_scheme
    return result


def _integrate(model: OneDModel, mesh: Mesh, bcs: Boundaries, newton: "_Newton", progress: Progress,
               time_scheme: str, initial_pressure_barye: float | None) -> OneDResult:
    """The time loop of :func:`solve`."""
    opts = model.options
    u = initial_state(model, mesh, initial_pressure_barye)
    n_save = opts.n_steps // opts.save_every + 1
    times = np.zeros(n_save)
    area = np.zeros((n_save, mesh.n_nodes))
    flow = np.zeros((n_save, mesh.n_nodes))
    area[0], flow[0] = u[0:2 * mesh.n_nodes:2], u[1:2 * mesh.n_nodes:2]
    progress.stage(f"1D solve {model.name}")
    saved = 1
    past = [u.copy()]  # U_n, U_n-1, U_n-2
    for step in range(1, opts.n_steps + 1):
        t = step * opts.dt_s
        # difference formula dU/dt ~ (U - U*)/dt with U* = a U_n + b U_n-1:
        # backward Euler (dt, 1, 0); BDF2 (2/3 dt, 4/3, -1/3)
        if time_scheme == "bdf2" and len(past) > 1:
            dt, hist = 2.0 * opts.dt_s / 3.0, (4.0 / 3.0, -1.0 / 3.0)
            u_star = hist[0] * past[0] + hist[1] * past[1]
        else:
            dt, hist, u_star = opts.dt_s, (1.0, 0.0), past[0]
        # start from the quadratic extrapolation of the last three states (O(dt^3) away)
        if len(past) == 3:
            u = 3.0 * (past[0] - past[1]) + past[2]
        elif len(past) == 2:
            u = 2.0 * past[0] - past[1]
        else:
            u = past[0].copy()
        bcs.begin_step(t, dt, hist)
        newton.solve_step(u, u_star, t, dt)
        bcs.end_step(u, t, dt, hist)
        past = [u.copy()] + past[:2]
        if step % opts.save_every == 0 and saved < n_save:
            times[saved] = t
            area[saved], flow[saved] = u[0:2 * mesh.n_nodes:2], u[1:2 * mesh.n_nodes:2]
            saved += 1
        progress.update(step / opts.n_steps)
    progress.done()
    return OneDResult(model, mesh, times, area, flow,
                      stats={"factorizations": newton.n_fact, "newton_iterations": newton.n_iter,
                             "steps": opts.n_steps, "unknowns": mesh.n_dof})


class _Newton:
    """Newton iterations of one time step, with the factorisation kept across steps.

    The factorisation is rebuilt within a step when an iteration contracts the residual by
    less than ``_REUSE_RATE``, and before a step when the iterations it has cost beyond
    ``_MIN_ITERS`` per step add up to ``_REBUILD_COST``, the cost of a rebuild counted in
    iterations (five element residuals for the Jacobian plus the factorisation): the
    ski-rental rule, never more than twice the best choice made in hindsight, and
    deterministic (no timing).
    """

    def __init__(self, model, mesh, asm, bcs, junctions, friction) -> None:
        self.model, self.mesh, self.asm, self.bcs, self.friction = model, mesh, asm, bcs, friction
        opts = model.options
        self.tol, self.stab = opts.newton_tol, opts.stabilization
        node_rows = np.ones(mesh.n_dof, bool)
        node_rows[2 * mesh.n_nodes:] = False
        node_rows[bcs.prescribed.dofs] = False
        self.s_rows = np.flatnonzero(node_rows & (np.arange(mesh.n_dof) % 2 == 0))
        self.q_rows = np.flatnonzero(node_rows & (np.arange(mesh.n_dof) % 2 == 1))
        self.link_rows, self.mass_rows = junctions.link_dof, np.unique(junctions.mass_dof)
        # pressure-continuity rows are in barye: converged when equal to ~1e-12 of the pressure
        self.link_tol = max(self.tol, 1e-12 * float(np.max(np.abs(mesh.law.pref_barye))
                                                    + np.max(mesh.wall_node.ehr_barye)))
        self.lu = None
        self.n_fact = self.n_iter = self.wasted = 0

    def solve_step(self, u: np.ndarray, u_star: np.ndarray, t: float, dt: float) -> None:
        """Solve R(U) = 0 of the step ending at ``t`` in place, from the start ``u``."""
        tol, n2 = self.tol, 2 * self.mesh.n_nodes
        fixed = self.bcs.prescribed.values(t)
        u[self.bcs.prescribed.dofs] = fixed
        fresh = False
        if self.lu is not None and self.wasted >= _REBUILD_COST:
            self.lu, self.wasted = None, 0
        prev_norm = np.inf
        for it in range(_MAX_ITER + 1):
            fr = self.friction(u)
            res = self.asm.residual(u, u_star, fr, dt, self.stab, fixed)
            ns, nq, joints_ok = _residual_norms(res, self.s_rows, self.q_rows, self.mass_rows, self.link_rows,
                                                tol, self.link_tol)
            if not (np.isfinite(ns) and np.isfinite(nq)):
                raise _diverged(self.model, t, "the residual is not finite")
            norm = max(ns, nq)
            # met by the residual itself: a prediction from the contraction rate (which would
            # save this evaluation) let 31 of 2000 steps of bifurcation_RCR end above the tolerance
            done = joints_ok and ns < tol and nq < tol
            if it == _MAX_ITER and not done:
                raise _diverged(self.model, t, f"Newton did not converge in {_MAX_ITER} iterations "
                                f"(residual {norm:.3g})")
            # rebuild when Newton contracts poorly: once per step near convergence (the
            # floor of a stiff wall may stall it), every time while still far from it
            if self.lu is None or (norm > _REUSE_RATE * prev_norm and (not fresh or norm > 1e3 * tol)):
                self.lu = SparseLU(self.asm.jacobian(u, u_star, fr, dt, self.stab))
                self.n_fact += 1
                fresh, self.wasted = True, 0
            prev_norm = norm
            # the increment of the last residual is applied even when it already passes:
            # a back-substitution is cheap and takes the state to rounding level
            du = self.lu.solve(res)
            positive, negligible = _apply_increment(u, du, n2)
            self.n_iter += 1
            if not positive:
                raise _diverged(self.model, t, "an area became negative")
            # a residual stuck at rounding level (stiff walls) is converged once a fresh
            # Newton step no longer moves the state
            if done or (fresh and negligible):
                break
        self.wasted += max(0, it + 1 - _MIN_ITERS)


@njit(cache=True, error_model="numpy")
def _residual_norms(res, s_rows, q_rows, mass_rows, link_rows, tol, link_tol):
    """Euclidean norms of the mass and momentum rows, and whether every joint row passes."""
    ns = nq = 0.0
    for i in s_rows:
        ns += res[i] * res[i]
    for i in q_rows:
        nq += res[i] * res[i]
    ok = True
    for i in mass_rows:
        ok = ok and abs(res[i]) < tol
    for i in link_rows:
        ok = ok and abs(res[i]) < link_tol
    return math.sqrt(ns), math.sqrt(nq), ok


@njit(cache=True, error_model="numpy")
def _apply_increment(u, du, n2):
    """u -= du; return (every area still positive, the increment at rounding level: below
    1e-10 of the largest area for areas (even entries < n2), of max(|Q|, 1e-3) for flows)."""
    ds = dq = s_max = q_max = 0.0
    positive = True
    for i in range(0, n2, 2):
        u[i] -= du[i]
        u[i + 1] -= du[i + 1]
        positive = positive and u[i] > 0.0
        ds, dq = max(ds, abs(du[i])), max(dq, abs(du[i + 1]))
        s_max, q_max = max(s_max, abs(u[i])), max(q_max, abs(u[i + 1]))
    for i in range(n2, u.size):
        u[i] -= du[i]
    return positive, ds <= 1e-10 * s_max and dq <= 1e-10 * max(q_max, 1e-3)


def _end_nodes(model: OneDModel) -> tuple[np.ndarray, np.ndarray]:
    n_el = np.array([s.n_elements for s in model.segments])
    first = np.concatenate([[0], np.cumsum(n_el + 1)[:-1]])
    return first, first + n_el


def _diverged(model: OneDModel, t: float, what: str) -> InputError:
    return InputError(f"{model.source}: SOLVEROPTIONS: at t = {t:.6g} s {what}; "
                      "use a smaller time step, more elements, or check the boundary conditions")
