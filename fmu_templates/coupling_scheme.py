"""How a coupling FMU's parts are made to agree within one communication step (numpy only).

Travels in a coupling FMU as ``resources/<package>/coupling_scheme.py``; the slave
(coupling_slave.py) gives it ``evaluate(u)``: every part restored to the step's start, its
connected inputs driven towards ``u`` (the inputs' values at the step's end), one doStep each,
and the connected outputs ``y`` at the step's end. The coupling is converged where
``r(u) = y(u) - u`` vanishes.

The iteration is Newton's method on ``r`` in scaled variables (each input divided by its
typical magnitude, ``scale``), with a quasi-Newton Jacobian: finite differences (one extra pass
of the parts per input) at the first step that needs one and whenever Broyden's updates stop
converging, Broyden's ("good") rank-one update after every pass otherwise, carried from step to
step. On a linear coupling the finite-difference Jacobian is exact and a step converges in one
correction whatever the stiffness of the ports, where plain fixed-point (Gauss-Seidel)
iteration diverges once a port is stiffer than its neighbour.
"""
import numpy

#: Relative perturbation of one scaled input for a finite-difference column.
FD_STEP = 1e-6
#: A Newton correction that reduces the mismatch by less than this factor refreshes the Jacobian.
STALL = 0.5


class NotConverged(Exception):
    """The iteration cap was reached: ``iterations`` passes, ``mismatch`` (largest scaled residual)."""

    def __init__(self, iterations, mismatch, worst):
        super().__init__(f"{iterations} passes, mismatch {mismatch:.3g}")
        self.iterations, self.mismatch, self.worst = iterations, mismatch, worst


class InterfaceNewton:
    """Quasi-Newton iteration on the coupled inputs; its Jacobian persists between steps.

    ``tolerance``: the largest ``|r_i| / scale_i`` accepted; ``max_iterations``: the most passes
    (evaluations of every part) one step may take, finite-difference passes included.
    """

    def __init__(self, n):
        self.n = n
        self.jacobian = None  # d(r / scale) / d(u / scale), n x n

    def solve(self, evaluate, guess, scale, tolerance, max_iterations):
        """Returns ``(u, y, passes, mismatch)``: the converged inputs, the outputs they gave (the
        parts are left at the state ``evaluate(u)`` stepped to), the passes taken and the final
        largest scaled mismatch. Raises NotConverged after ``max_iterations`` passes."""
        u = numpy.array(guess, dtype=float)
        y = evaluate(u)
        passes = 1
        rho = (y - u) / scale
        mismatch = float(numpy.max(numpy.abs(rho))) if self.n else 0.0
        refreshed = False
        while mismatch > tolerance:
            if self.jacobian is None:
                if passes + self.n >= max_iterations:
                    raise NotConverged(passes, mismatch, int(numpy.argmax(numpy.abs(rho))))
                self.jacobian = self._finite_differences(evaluate, u, rho, scale)
                passes += self.n
                refreshed = True
            if passes >= max_iterations:
                raise NotConverged(passes, mismatch, int(numpy.argmax(numpy.abs(rho))))
            try:
                dz = -numpy.linalg.solve(self.jacobian, rho)
            except numpy.linalg.LinAlgError:
                self.jacobian = None  # singular after the updates: differences again next pass
                continue
            u_new = u + dz * scale
            y = evaluate(u_new)
            passes += 1
            rho_new = (y - u_new) / scale
            new = float(numpy.max(numpy.abs(rho_new)))
            # Broyden's good update: the Jacobian that maps this correction onto the change it made
            self.jacobian += numpy.outer(rho_new - rho - self.jacobian @ dz, dz) / (dz @ dz)
            u, rho = u_new, rho_new
            if new > STALL * mismatch and new > tolerance and not refreshed:
                self.jacobian = None  # Broyden's model no longer fits: differences at the next pass
            mismatch = new
        return u, y, passes, mismatch

    def _finite_differences(self, evaluate, u, rho, scale):
        """One column per input: the parts stepped once more with that input perturbed."""
        jac = numpy.empty((self.n, self.n))
        for j in range(self.n):
            du = numpy.zeros(self.n)
            du[j] = FD_STEP * scale[j]
            y = evaluate(u + du)
            jac[:, j] = ((y - u - du) / scale - rho) / FD_STEP
        return jac
