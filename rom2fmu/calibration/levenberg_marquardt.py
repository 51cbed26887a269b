"""Levenberg-Marquardt on the calibration residual, with svZeroDCalibrator's rules.

Each iteration takes the residual r and its parameter Jacobian J at the current
parameters alpha, the gradient g = J^T r, and the step delta from

    (J^T J + lambda diag(J^T J)) delta = g        (Cholesky)

then alpha <- alpha - delta. The damping lambda starts at ``initial_damping_factor`` and
from the second iteration on is scaled by |g| / |g_previous|. The loop stops after the
iteration where both |g| < ``tolerance_gradient`` and |delta| < ``tolerance_increment``
(2-norms over all fitted parameters), or after ``maximum_iterations``.

J^T J is block diagonal (a block's equations involve only its own parameters), so each
block's small system is factorised on its own, all of a group at once; the result is the
same as factorising the whole matrix.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InputError
from ..progress import Progress
from .inputs import Settings
from .residual import BlockGroup

CONVERGED, MAX_ITERATIONS, NO_ITERATIONS = "tolerances", "maximum_iterations", "no_iterations"


@dataclass(frozen=True)
class Iteration:
    """One step: its number (from 1), the damping used, |delta|, |g| and |r| before the step."""

    number: int
    damping: float
    increment_norm: float
    gradient_norm: float
    residual_norm: float

    def line(self) -> str:
        """The progress line shown for this iteration."""
        return (f"iteration {self.number} | lambda {self.damping:.1e} | residual {self.residual_norm:.4e} | "
                f"norm inc {self.increment_norm:.1e} | norm grad {self.gradient_norm:.1e}")


@dataclass
class CalibrationReport:
    """How a calibration went: residual 2-norms (all equations, all observations) at the
    start and at the result, the rule that stopped it, and every iteration."""

    parameters: int
    residual_before: float
    residual_after: float
    stopped_by: str
    history: list[Iteration] = field(default_factory=list)

    @property
    def iterations(self) -> int:
        return len(self.history)

    def summary(self) -> str:
        rule = {CONVERGED: "gradient and increment under their tolerances",
                MAX_ITERATIONS: "maximum number of iterations reached",
                NO_ITERATIONS: "maximum_iterations is 0"}[self.stopped_by]
        return (f"calibrated {self.parameters} parameters in {self.iterations} iterations ({rule}); "
                f"residual {self.residual_before:.4e} -> {self.residual_after:.4e}")


def _normal_equations(group: BlockGroup, values: np.ndarray, y: np.ndarray, dy: np.ndarray):
    """J^T J per block (blocks, k, k), g = J^T r per block (blocks, k), and |r|^2."""
    ev = group.evaluate(values, y, dy)
    jtj = np.einsum("eoba,eobc->bac", ev.jacobian, ev.jacobian)
    grad = np.einsum("eoba,eob->ba", ev.jacobian, ev.residual)
    return jtj, grad, float(np.sum(ev.residual * ev.residual))


def _check_identifiable(group: BlockGroup, jtj: np.ndarray, source: str) -> None:
    """A fitted parameter the residual does not depend on makes the system singular."""
    diagonal = np.diagonal(jtj, axis1=1, axis2=2)
    bad = np.argwhere(diagonal == 0.0)
    if bad.size:
        b, a = bad[0]
        slot = group.slots[group.fitted[a]]
        raise InputError(f"{source}: block '{group.names[b]}': parameter '{slot.label}' has no effect on the residual at these "
                         "observations (its derivative is zero at every sample); remove it from the fitted parameters "
                         "or give observations where it matters")


def _step(jtj: np.ndarray, grad: np.ndarray, damping: float) -> np.ndarray:
    """Solve (J^T J + lambda diag(J^T J)) delta = g for every block by Cholesky."""
    k = jtj.shape[1]
    a = jtj + damping * (np.eye(k) * np.diagonal(jtj, axis1=1, axis2=2)[:, None, :])
    lower = np.linalg.cholesky(a)
    z = np.linalg.solve(lower, grad[:, :, None])
    return np.linalg.solve(np.swapaxes(lower, 1, 2), z)[:, :, 0]


def residual_norm(groups: list[BlockGroup], values: list[np.ndarray], y: np.ndarray, dy: np.ndarray) -> float:
    """The residual's 2-norm over all equations and observations."""
    total = 0.0
    for group, v in zip(groups, values):
        r = group.evaluate(v, y, dy).residual
        total += float(np.sum(r * r))
    return float(np.sqrt(total))


def optimize(groups: list[BlockGroup], y: np.ndarray, dy: np.ndarray, settings: Settings, *,
             on_iteration: Callable[[Iteration], None] | None = None,
             progress: Progress | None = None,
             source: str = "<calibration input>") -> tuple[list[np.ndarray], CalibrationReport]:
    """Fit the groups' fitted slots to the observations; returns the values (per group,
    shape (blocks, slots)) and the report. ``on_iteration`` is called after every step;
    ``source`` names the input in errors."""
    progress = progress or Progress.silent()
    values = [g.start.copy() for g in groups]
    n_params = sum(g.n_fitted for g in groups)
    before = residual_norm(groups, values, y, dy)
    history: list[Iteration] = []
    stopped = NO_ITERATIONS
    damping = settings.initial_damping_factor
    gradient_old = 0.0
    progress.stage("calibrating (Levenberg-Marquardt)")
    for i in range(settings.maximum_iterations):
        systems: list[tuple[np.ndarray, np.ndarray] | None] = []
        r2 = 0.0
        for g, v in zip(groups, values):
            if g.fitted:
                jtj, grad, rr = _normal_equations(g, v, y, dy)
                if i == 0:
                    _check_identifiable(g, jtj, source)
                systems.append((jtj, grad))
            else:
                r = g.evaluate(v, y, dy).residual
                rr = float(np.sum(r * r))
                systems.append(None)
            r2 += rr
        gradient = float(np.sqrt(sum(float(np.sum(s[1] * s[1])) for s in systems if s is not None)))
        if i > 0 and gradient_old > 0.0:
            damping *= gradient / gradient_old
        gradient_old = gradient
        increment2 = 0.0
        for g, v, system in zip(groups, values, systems):
            if system is None:
                continue
            delta = _step(*system, damping)
            v[:, g.fitted] -= delta
            increment2 += float(np.sum(delta * delta))
        step = Iteration(i + 1, damping, float(np.sqrt(increment2)), gradient, float(np.sqrt(r2)))
        history.append(step)
        if on_iteration is not None:
            on_iteration(step)
        progress.update((i + 1) / settings.maximum_iterations)
        if step.gradient_norm < settings.tolerance_gradient and step.increment_norm < settings.tolerance_increment:
            stopped = CONVERGED
            break
        stopped = MAX_ITERATIONS
    progress.done()
    after = residual_norm(groups, values, y, dy)
    return values, CalibrationReport(n_params, before, after, stopped, history)
