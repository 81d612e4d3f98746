"""The protocol every controller of fjms keeps, and what both controllers share to keep it.

``reset(x0)`` starts a run, ``step(x) -> (K, record)`` answers one sample with a verified gain
(:class:`Controller`); the argument checks (:func:`check_state`, :func:`check_deadline`), the statuses an
applied answer is recorded with (:data:`ACCEPTED_STATUSES`), and the last gate before a gain leaves a
controller (:func:`_accepted_parts`). Sizes come from the system: n states, m inputs.
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from .. import lmi
from .._validate import nonneg_scalar, optional_seconds
from ..errors import ParameterError, SolverError
from .deadline import DEADLINE_MARGIN_MAX

__all__ = ["Controller", "check_state", "check_deadline", "ACCEPTED_STATUSES"]


@runtime_checkable
class Controller(Protocol):
    """The protocol the closed loops (:mod:`fjms.closed_loop`) call a controller by.

    ``reset(x0)`` once per run, then ``step(x)`` at every sample, returning the gain K (m, n) to apply as
    u(k) = K x(k) (eq. 58) and a step record (:class:`fjms.controllers.StepRecord` or any object with its
    fields). :class:`RCHC` and :class:`RCMHHC` keep it; ``isinstance(obj, Controller)`` checks that ``obj``
    has both methods. Optional: ``idle(until)``, work between samples that returns before the
    ``time.perf_counter()`` instant ``until``, which :func:`fjms.closed_loop.run_realtime` calls before it
    waits for a sample (:meth:`RCMHHC.idle`).

    Parameters
    ----------
    *args, **kwargs : Any
        None accepted: a protocol is not instantiated (``Controller()`` raises TypeError); a controller
        is any class with the two methods.
    """

    def reset(self, x0: Any) -> None:
        """Start a new run from the initial state x0.

        Parameters
        ----------
        x0 : array_like, shape (n,)
            Initial state x(0) of the run.
        """
        ...

    def step(self, x: Any) -> tuple[np.ndarray, Any]:
        """Answer sample k at the state x(k) with the gain to apply and a step record.

        Parameters
        ----------
        x : array_like, shape (n,)
            State x(k) of the plant at this sample.

        Returns
        -------
        K : ndarray, shape (m, n)
            Finite gain applied as u(k) = K x(k) (eq. 58).
        record : StepRecord or Any
            The step's record: a :class:`fjms.controllers.StepRecord` or any object with its fields.
        """
        ...


def check_state(x: Any, name: str = "x", n: int | None = None) -> np.ndarray:
    """Validate a state vector: shape (n,) (or (n, 1), (1, n)), real, finite; returns a float copy.

    Parameters
    ----------
    x : array_like, shape (n,), (n, 1) or (1, n)
        The state to check.
    name : str, default "x"
        Name of the argument in the error messages.
    n : int or None, default None
        The system's number of states; None means the paper's manipulator (8), the default of the
        calls that name no system.

    Returns
    -------
    ndarray, shape (n,)
        A float copy of ``x``, reshaped to (n,).

    Raises
    ------
    ParameterError
        Not real numbers (complex, strings, objects) or not finite.
    ShapeError
        Not n entries.
    """
    return lmi.check_state(x, name, n)


def check_deadline(deadline: Any, name: str = "deadline") -> float | None:
    """None, or a per-step wall-time budget in seconds: a real number, finite and > 0 (not a bool).

    Parameters
    ----------
    deadline : float or None
        The budget to check [s].
    name : str, default "deadline"
        Name of the argument in the error messages.

    Returns
    -------
    float or None
        ``deadline`` as a float [s], or None if it is None.

    Raises
    ------
    ParameterError
        A bool, a non-number, NaN, ±inf or a value <= 0.
    """
    return optional_seconds(name, deadline)


def check_deadline_margin(margin: Any, name: str = "deadline_margin") -> float:
    """A deadline margin (:data:`fjms.controllers.deadline.DEADLINE_MARGIN`): a finite real number in
    [0, :data:`~fjms.controllers.deadline.DEADLINE_MARGIN_MAX`).

    Parameters
    ----------
    margin : float
        The relative margin to check.
    name : str, default "deadline_margin"
        Name of the argument in the error messages.

    Returns
    -------
    float
        ``margin`` as a float.

    Raises
    ------
    ParameterError
        Not a real number, not finite, negative, or not below ``DEADLINE_MARGIN_MAX``.
    """
    m = nonneg_scalar(name, margin)
    if not m < DEADLINE_MARGIN_MAX:
        raise ParameterError(f"{name} must be < {DEADLINE_MARGIN_MAX:g}, got {margin!r}")
    return m


def _check_weight(name: str, v: Any) -> float:
    return lmi._nonneg(name, v)


def _check_dmodel(dmodel: Any) -> Any:
    return lmi.check_dmodel(dmodel)


def _known_iterations(sols: list[lmi.LMISolution]) -> int:
    """Interior-point iterations summed over solves that reported them (-1 = "none reported" is not
    subtracted); -1 only if there were solves and none reported a count."""
    known = [s.iterations for s in sols if s.iterations >= 0]
    return sum(known) if known or not sols else -1


def _accepted_parts(sol: lmi.LMISolution) -> tuple[np.ndarray, np.ndarray, lmi.Verification]:
    """K, N and the verification of an accepted solution, re-checked here: this is the last gate
    before a gain leaves a controller (verified, finite)."""
    if not sol.accepted or sol.K is None or sol.N is None or sol.verification is None:
        raise SolverError(f"internal: solution with status {sol.status!r} is not an accepted one")
    if not (np.isfinite(sol.K).all() and np.isfinite(sol.N).all()):
        raise SolverError("internal: an accepted solution has a non-finite K or N")
    return sol.K, sol.N, sol.verification


#: Statuses of an applied (accepted: verified) answer as a :class:`StepRecord` records them: the
#: solver's optimum, or its reduced-accuracy answer (issue 15: the Rust solver's
#: ``"almost_optimal"``, applied only because :func:`fjms.lmi.verify` passed, never retried). An
#: answer cut short at the deadline (``LMISolution.status == "truncated"``) is recorded as
#: ``"optimal"`` with ``truncated=True``.
ACCEPTED_STATUSES = ("optimal", "almost_optimal")


def _record_status(status: str) -> str:
    """The StepRecord status of an accepted solution with ``status`` (see :data:`ACCEPTED_STATUSES`)."""
    return status if status in ACCEPTED_STATUSES else "optimal"


def _frozen(a: np.ndarray) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


def _inv_spd(N: np.ndarray) -> np.ndarray:
    try:
        Lc = np.linalg.cholesky(0.5 * (N + N.T))
    except np.linalg.LinAlgError:  # verify() checked N ≻ 0 with the same factorisation
        raise SolverError("internal: a verified N is not positive definite") from None
    Li = np.linalg.inv(Lc)
    H = Li.T @ Li
    return 0.5 * (H + H.T)


def _ellipsoid(H: np.ndarray, x: np.ndarray, rho: float) -> float:
    """xᵀHx/ρ; inf (not a warning) for a finite state so large that the quadratic form overflows."""
    with np.errstate(over="ignore", invalid="ignore"):
        v = float(x @ H @ x) / rho
    return v if np.isfinite(v) else float("inf")


def _fallback_sigma(H_prev: np.ndarray, x: np.ndarray, rho_f: float) -> float:
    """σ_fb = max(0, xᵀH_{k-1}x/ρ_f − 1) (policy step 4)."""
    return max(0.0, float(x @ H_prev @ x) / rho_f - 1.0)
