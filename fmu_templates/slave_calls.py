"""What every rom2fmu slave (the network slave and the coupling slave) does around its FMI calls:
the guard that keeps exceptions inside, fmi2SetupExperiment, and which doStep times it refuses.
Travels in the FMU as ``resources/<package>/slave_calls.py``; the slave class provides ``_mode``,
``_enter`` and ``_shared``."""
import functools
import math

from pythonfmu.enums import Fmi2Status

from .slave_protocol import ERROR, INSTANTIATED, MODE_NAMES, STEPPING


def guarded(fallback):
    """An FMI call that never raises: an unexpected exception is logged with status error, puts
    the instance in the error state (only get, reset and free are then accepted) and the call
    answers ``fallback(*args)``."""
    def wrap(method):
        @functools.wraps(method)
        def guarded(self, *args):
            try:
                return method(self, *args)
            except Exception as err:
                self._fail(method.__name__, err)
                return fallback(*args) if fallback is not None else None
        return guarded
    return wrap


class SlaveCalls:
    """Mixed into a slave class: refusing a call (logged with a status the loader returns), failing
    into the error state, the FMI state a call needs, and fmi2SetupExperiment."""

    def _refuse(self, message, status=Fmi2Status.error):
        self.log(f"{self.instance_name}: {message}", status)
        return False

    def _fail(self, call, err):
        self._enter(ERROR)
        self._refuse(f"{call} failed unexpectedly ({type(err).__name__}: {err}); the instance is in the error "
                     f"state: only fmi2Get*, fmi2Reset and fmi2FreeInstance are accepted")

    def _in_mode(self, call, *allowed):
        if self._mode in allowed:
            return True
        return self._refuse(f"{call} called in {MODE_NAMES[self._mode]}; not allowed there, ignored")

    @guarded(None)
    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        """The start time, and the stop time the loader recorded (pythonfmu passes on the start
        time only), refused unless after the start."""
        if not self._in_mode("fmi2SetupExperiment", INSTANTIATED):
            return
        stop = float(self._shared.stop_time)
        if not stop > start_time:
            self._refuse(f"fmi2SetupExperiment: stopTime {stop!r} is not after startTime {start_time!r}; ignored")
            return
        self._t0 = self._time = float(start_time)
        self._stop = stop


def step_refusal(mode, now, stop, current_time, step_size):
    """Why doStep(current_time, step_size) cannot be taken by an FMU in ``mode`` at time ``now``
    with stop time ``stop`` (the message; the status is error), or None."""
    if mode != STEPPING:
        return (f"fmi2DoStep called in {MODE_NAMES[mode]}"
                + ("; call fmi2ExitInitializationMode first" if mode < STEPPING else ""))
    if not 0.0 < step_size < math.inf:
        return f"fmi2DoStep: communication step {step_size!r} must be > 0"
    if abs(current_time - now) > 1e-9 * max(1.0, abs(now)):
        return (f"fmi2DoStep: currentCommunicationPoint {current_time!r} is not the FMU's time {now!r}; "
                f"restore a saved state to go back")
    if current_time + step_size > stop + 1e-9 * max(1.0, abs(stop)):
        return (f"fmi2DoStep: the step would end at {current_time + step_size!r}, past the stop time {stop!r} "
                f"given to fmi2SetupExperiment")
    return None
