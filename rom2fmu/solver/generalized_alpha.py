"""Generalized-alpha time integration (Jansen, Whiting and Hulbert 2000) with Newton's method.

One step from (y_n, ydot_n) to (y_{n+1}, ydot_{n+1}) solves r(y_af, ydot_am, t_n + alpha_f dt) = 0
with y_af = y_n + alpha_f (y_{n+1} - y_n), ydot_am = ydot_n + alpha_m (ydot_{n+1} - ydot_n),
y_{n+1} = y_n + dt ydot_n + gamma dt (ydot_{n+1} - ydot_n), as svZeroDSolver does; Newton
iterates on ydot_{n+1} with the Jacobian alpha_m dr/dydot + alpha_f gamma dt dr/dy until
max |r| < atol.

The Jacobian is factorised once and reused across iterations and steps for as long as Newton
keeps converging fast with it (a network without stenoses or valves never refactorises); a
step that stalls is redone with fresh Jacobians. The last few factorisations are kept, keyed on
what they depend on (see ``_point_key``), so that going back to one (a restored state, a
shortened step then a full one) costs no new factorisation.
"""
from __future__ import annotations

import logging
import math
from collections import OrderedDict

import numpy as np

from ..errors import InputError
from .assembly import Assembly
from .block import Context

log = logging.getLogger("rom2fmu")

#: refactorise when an iteration reduces the residual by less than this factor
_STALL_RATIO = 0.3
#: refactorise at the start of a step when the previous step needed more iterations than this
_SLOW_STEP = 4
#: factorisations kept for reuse (numpy path)
_KEPT_FACTORS = 4


class NewtonDivergence(InputError):
    """Newton's method did not converge; says when and in which block the residual is largest."""

    def __init__(self, t: float, block: str, residual: float, iterations: int) -> None:
        super().__init__(
            f"Newton's method did not converge at t = {t:.6g} s after {iterations} iterations: the largest "
            f"residual, {residual:.3g}, is in block '{block}'; check that block's parameters, or raise "
            "maximum_nonlinear_iterations / absolute_tolerance, or take smaller time steps"
        )
        self.t, self.block, self.residual = t, block, residual


def _compiled_path(assembly: Assembly, backend: str | None, steps: int | None):
    """(backend name, the compiled network or None)."""
    from . import compiled  # noqa: PLC0415 - read only when a network is solved

    name = compiled.backend_for(assembly, backend, steps)
    return name, (compiled.CompiledNetwork(assembly) if name == "numba" else None)


class _Factor:
    """A factorisation of a dense array (small systems) or a sparse matrix.

    A dense system keeps its inverse: one matrix-vector product per solve, from numpy alone
    (scipy's import costs more than a whole small run). Newton's iteration absorbs the
    inverse's rounding as it absorbs any other in its corrections: the step still ends when
    the residual itself is below the tolerance. A sparse one is factorised by SuperLU."""

    def __init__(self, matrix) -> None:
        if isinstance(matrix, np.ndarray):
            try:
                self._inverse = np.linalg.inv(matrix)
            except np.linalg.LinAlgError:
                # singular: the non-finite increment makes Newton report the block with the
                # largest residual, as for any other divergence
                self._inverse = np.full(matrix.shape, np.nan)
            self._sparse = None
        else:
            import scipy.sparse.linalg as spla  # noqa: PLC0415 - large networks only

            self._inverse = None
            self._sparse = spla.splu(matrix.tocsc())

    def solve(self, b: np.ndarray) -> np.ndarray:
        if self._inverse is not None:
            return self._inverse @ b
        return self._sparse.solve(b)


class GeneralizedAlpha:
    """The integrator for one ``Assembly``; ``step`` advances a state by ``dt``."""

    def __init__(self, assembly: Assembly, rho_infty: float, atol: float, max_iter: int,
                 backend: str | None = None, steps: int | None = None) -> None:
        self.assembly = assembly
        #: which path runs the Newton step: "numba" (compiled.py) or "numpy" (below); ``steps``:
        #: the run's length if known (a short run stays on numpy, see ``compiled.short_run``)
        self._requested = backend
        #: the last factorisations (numpy path), by ``_point_key``, valid for the current parameters
        self._kept: OrderedDict[tuple, _Factor] = OrderedDict()
        self.choose_backend(steps)
        self.alpha_m = 0.5 * (3.0 - rho_infty) / (1.0 + rho_infty)
        self.alpha_f = 1.0 / (1.0 + rho_infty)
        self.gamma = 0.5 + self.alpha_m - self.alpha_f
        self.atol = atol
        self.max_iter = max_iter
        self._factor: _Factor | None = None
        self._factor_key: tuple[float, bool] | None = None
        #: where the factorisation held (the compiled path's, or ``_factor``) was taken:
        #: (y_af, ydot_am, t_eval [s], dt [s], steady)
        self.factor_point: tuple | None = None
        #: Newton iterations of the last converged step (part of a saved state)
        self.last_iterations = 0

    def choose_backend(self, steps: int | None) -> None:
        """Choose the Newton step's path (the requested one, else by ``compiled.backend_for``)
        for a run of ``steps`` time steps (None: not known); before the first step."""
        self.backend, self.compiled = _compiled_path(self.assembly, self._requested, steps)
        #: whether a compiled step has run (the first one compiles, or loads numba's cache)
        self._compiled_ran = False
        self.invalidate()

    def invalidate(self) -> None:
        """Drop the factorisations, the held one and the kept ones (after parameters change)."""
        self._kept.clear()
        self.release()

    def release(self) -> None:
        """Hold no factorisation (the next step factorises as the first one does); the kept
        ones stay valid."""
        self._factor = None
        self._factor_key = None
        self.factor_point = None

    def _point_key(self, y_af: np.ndarray, ydot_am: np.ndarray, t_eval: float, dt: float, steady: bool) -> tuple:
        """What a factorisation depends on besides the parameters: dt [s] and the mode (steady
        start or not), and, when some block is nonlinear, the point (y_af, ydot_am, t_eval [s])
        and hence the switches there; the exact bits of each."""
        if not self.assembly.general:
            return (dt, steady)
        return (dt, steady, t_eval, y_af.tobytes(), ydot_am.tobytes())

    def restore(self, factor_point: tuple | None, period: float) -> None:
        """Hold the factorisation taken at ``factor_point`` (y_af, ydot_am, t_eval, dt, steady;
        None: none), as a saved state says, under the current parameters. The one held or a
        kept one is reused when its key is the same: the same matrix, hence the same bits, as
        a new factorisation."""
        if factor_point is None:
            self.release()
            return
        y_af, ydot_am, t_eval, dt, steady = factor_point
        key = self._point_key(y_af, ydot_am, t_eval, dt, steady)
        if self.compiled is None and key in self._kept:
            self._factor = self._kept[key]
            self._kept.move_to_end(key)
        elif self.factor_point is None or key != self._point_key(*self.factor_point):
            self.factorise(y_af, ydot_am, Context(t_eval, steady, period), dt)
            return
        self._factor_key = (dt, steady)
        self.factor_point = (y_af.copy(), ydot_am.copy(), t_eval, dt, steady)

    def factorise(self, y_af: np.ndarray, ydot_am: np.ndarray, ctx: Context, dt: float,
                  switches: list | None = None) -> None:
        """Factorise the Jacobian at (y_af, ydot_am) (with the blocks' switches there, computed
        unless given); remembers the point so a state can restore it."""
        c_value = self.alpha_f * self.gamma * dt
        key = self._point_key(y_af, ydot_am, ctx.t, dt, ctx.steady)
        if self.compiled is not None:
            self.compiled.factorise(y_af, ydot_am, ctx, self.alpha_m, c_value)
        else:
            factor = self._kept.get(key)
            if factor is None:
                factor = _Factor(self.assembly.jacobian(y_af, ydot_am, ctx, self.alpha_m, c_value, switches))
                self._kept[key] = factor
                if len(self._kept) > _KEPT_FACTORS:
                    self._kept.popitem(last=False)
            else:
                self._kept.move_to_end(key)
            self._factor = factor
        self._factor_key = (dt, ctx.steady)
        self.factor_point = (y_af.copy(), ydot_am.copy(), ctx.t, dt, ctx.steady)

    def step(self, y: np.ndarray, ydot: np.ndarray, t: float, dt: float, steady: bool = False,
             period: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """Advance (y, ydot) at time t by dt; returns the new (y, ydot)."""
        if self.compiled is not None and not self._compiled_ran:
            try:
                result = self._step_on(self._compiled_newton, y, ydot, t, dt, steady, period)
            except NewtonDivergence:
                raise
            except Exception as err:  # numba could not compile here: the numpy path takes over
                log.warning("the compiled Newton step failed (%s: %s); running the numpy path",
                            type(err).__name__, err)
                self.compiled, self.backend = None, "numpy"
                self.invalidate()
            else:
                self._compiled_ran = True
                return result
        return self._step_on(self._newton if self.compiled is None else self._compiled_newton,
                             y, ydot, t, dt, steady, period)

    def steps(self, y: np.ndarray, ydot: np.ndarray, starts: np.ndarray, dt: float, steady: bool = False,
              period: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``step`` from each time of ``starts`` [s] in turn, from (y, ydot): the states after
        each step (rows of y, rows of ydot). On the compiled path one kernel call
        (``kernels.newton_steps``) runs them, with the same bits as step by step; the first
        compiled step of all runs alone (it compiles, or hands over to the numpy path)."""
        n = y.size
        if self.compiled is not None and not self._compiled_ran and starts.size:
            y, ydot = self.step(y, ydot, float(starts[0]), dt, steady, period)
            ys, ydots = self.steps(y, ydot, starts[1:], dt, steady, period)
            return np.vstack((y, ys)), np.vstack((ydot, ydots))
        if self.compiled is None or not starts.size:
            ys, ydots = np.empty((starts.size, n)), np.empty((starts.size, n))
            for m, t in enumerate(starts.tolist()):
                ys[m], ydots[m] = y, ydot = self.step(y, ydot, t, dt, steady, period)
            return ys, ydots
        t_evals = starts + self.alpha_f * dt
        done, diverged, iterations, last_factor, ys, ydots, r, (fy, fyd) = self.compiled.steps(
            y, ydot, t_evals, Context(float(t_evals[0]), steady, period), dt, self._scheme(),
            self.assembly.exact_newton, self._factor_key != (dt, steady), self.last_iterations,
            (_STALL_RATIO, _SLOW_STEP))
        if last_factor >= 0:
            self._factored_at(fy, fyd, float(t_evals[last_factor]), dt, steady)
        if diverged:
            raise self._divergence(float(starts[done]), r, iterations)
        self.last_iterations = iterations
        return ys, ydots

    def _step_on(self, newton, y, ydot, t, dt, steady, period):
        """``step`` on one path (``_newton`` or ``_compiled_newton``)."""
        asm = self.assembly
        try:
            return newton(y, ydot, t, dt, steady, period, exact=asm.exact_newton)
        except NewtonDivergence:
            if asm.exact_newton:
                raise
            return newton(y, ydot, t, dt, steady, period, exact=True)

    def _compiled_newton(self, y_n, ydot_n, t, dt, steady, period, exact):
        """``_newton`` in one compiled call (``kernels.newton_step`` follows it line by line)."""
        ctx = Context(t + self.alpha_f * dt, steady, period)
        diverged, iterations, factorisations, y, ydot, r, (fy, fyd) = self.compiled.step(
            y_n, ydot_n, ctx, dt, self._scheme(), exact, self._factor_key != (dt, steady), self.last_iterations,
            (_STALL_RATIO, _SLOW_STEP))
        if factorisations:
            self._factored_at(fy.copy(), fyd.copy(), ctx.t, dt, steady)
        if diverged:
            raise self._divergence(t, r, iterations)
        self.last_iterations = iterations
        return y, ydot

    def _scheme(self) -> tuple[float, float, float, float, int]:
        """The method's constants as the compiled kernels take them."""
        return self.alpha_m, self.alpha_f, self.gamma, self.atol, self.max_iter

    def _factored_at(self, fy: np.ndarray, fyd: np.ndarray, t: float, dt: float, steady: bool) -> None:
        """A compiled call factorised its Jacobian last at (fy, fyd), time ``t`` [s]: hold it."""
        self._factor_key = (dt, steady)
        self.factor_point = (fy, fyd, t, dt, steady)

    def _divergence(self, t: float, r: np.ndarray, iterations: int) -> NewtonDivergence:
        """The error for a compiled step from ``t`` [s] that ended with residual ``r``."""
        finite = np.isfinite(r)
        worst = int(np.nanargmax(np.abs(r))) if finite.any() else 0
        norm = float(np.max(np.abs(r))) if r.size else 0.0
        return NewtonDivergence(t, self.assembly.block_of_row(worst), norm, iterations)

    def _newton(self, y_n, ydot_n, t, dt, steady, period, exact):
        asm = self.assembly
        am, af, gamma = self.alpha_m, self.alpha_f, self.gamma
        ctx = Context(t + af * dt, steady, period)
        if exact:
            # the reference's predictor (constant y, consistent ydot): blocks whose state
            # depends on the Newton path (the heart's valves) then follow it exactly
            ydot = ydot_n * (1.0 - 1.0 / gamma)
            y = y_n.copy()
        else:
            # constant rate: a closer start, hence fewer iterations, same converged step
            ydot = ydot_n.copy()
            y = y_n + dt * ydot_n
        key = (dt, steady)
        previous = np.inf
        for i in range(self.max_iter):
            y_af = y_n + (y - y_n) * af
            ydot_am = ydot_n + (ydot - ydot_n) * am
            # the switches (valve positions) of this iterate, as the reference's update_solution
            switches = asm.switches(y_af, ydot_am, ctx)
            r = asm.residual(y_af, ydot_am, ctx, switches)
            norm = float(np.abs(r).max()) if r.size else 0.0
            if norm < self.atol:
                self.last_iterations = i
                return y, ydot
            if not math.isfinite(norm) or i == self.max_iter - 1:
                worst = int(np.nanargmax(np.abs(r))) if np.isfinite(r).any() else 0
                raise NewtonDivergence(t, asm.block_of_row(worst), norm, i + 1)
            stale = self._factor is None or self._factor_key != key
            slow = asm.general and (norm > _STALL_RATIO * previous or (i == 0 and self.last_iterations > _SLOW_STEP))
            if exact or stale or slow:
                self.factorise(y_af, ydot_am, ctx, dt, switches)
            previous = norm
            dydot = self._factor.solve(-r)
            asm.post_solve(y, switches)
            ydot += dydot
            y += dydot * (gamma * dt)
        raise AssertionError("unreachable")
