"""Solve backends of :mod:`fjms.lmi`: one module per backend, the registry filled in :mod:`.registry`.

* :mod:`.base` — the contract (:class:`RawSolution`, :func:`raw_outcome`, the ``Backend`` type);
* :mod:`.cvxpy` — ``"cvxpy"``, the reference path (``problem.solve``, Clarabel or CVXOPT);
* :mod:`.clarabel_direct` — ``"clarabel_direct"``, Clarabel on the cached conic data of
  :mod:`fjms.lmi.conic_form`;
* :mod:`.ipm` — ``"ipm"``, the Rust interior-point solver (:mod:`fjms.conic`) on the same data;
* :mod:`.registry` — :data:`BACKENDS`, the name → backend map, written out explicitly.

A backend must not import the verification or the staged solve (they sit above it); it may use
the formulation, the conic-data map and :mod:`.base`. To add one, see :mod:`.registry`.
"""

from .base import Backend, RawSolution, raw_outcome
from .registry import BACKENDS

__all__ = ["BACKENDS", "Backend", "RawSolution", "raw_outcome"]
