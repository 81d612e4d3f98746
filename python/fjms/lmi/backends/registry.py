"""The backend registry: :data:`BACKENDS`, filled here explicitly (no backend registers itself).

Owns :data:`BACKENDS` and :func:`_check_backend`. Imports the backend modules and nothing above
them (not the verification, not the staged solve).

Adding a backend: write ``fjms/lmi/backends/<name>.py`` with ``NAME = "<name>"`` and
``solve(sdp, solver, solver_opts) -> RawSolution`` (the contract of :mod:`.base`), add ``<name>``
to the import line below and one entry ``<name>.NAME: <name>.solve,`` to :data:`BACKENDS`.
"""

from __future__ import annotations

from typing import Any

from ...errors import ParameterError
from . import clarabel_direct, cvxpy, ipm
from .base import Backend

__all__ = ["BACKENDS", "DEFAULT_BACKEND"]

#: Solve backends: name -> ``solve(sdp, solver, solver_opts) -> RawSolution``; "cvxpy" is the
#: reference path (cvxpy's own canonicalisation), "clarabel_direct" Clarabel on the cached conic
#: data (issue 6), "ipm" the Rust interior-point solver on the same data (issue 9). Tests may add
#: entries (e.g. ``monkeypatch.setitem``); the staged solve reads it at every call.
BACKENDS: dict[str, Backend] = {
    cvxpy.NAME: cvxpy.solve,
    clarabel_direct.NAME: clarabel_direct.solve,
    ipm.NAME: ipm.solve,
}

#: The backend every controller, closed loop, campaign and CLI command uses unless told otherwise:
#: the Rust interior-point solver (issue 9). Its answers are verified exactly as the reference's.
DEFAULT_BACKEND = ipm.NAME


def _check_backend(backend: Any) -> str:
    """A key of :data:`BACKENDS` (checked as a str first: an unhashable value is not a TypeError)."""
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ParameterError(f"backend must be one of {tuple(BACKENDS)}, got {backend!r}")
    return backend
