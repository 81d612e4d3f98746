"""LMI formulations of RCHC (eq. 51) and RCMHHC (eq. 59), their solution and verification.

A package with one topic per module, data flowing one way (each module imports only those above
it in this list; tests/test_lmi.py::test_package_import_rules checks it):

========================== ===================================================================
``lmi.checks``             argument checks of the package, the model-matrix dictionary
``lmi.coordinates``        congruence coordinates ``x = L x̃`` (:class:`Coordinates`, seeds)
``lmi.formulation``        the single source of the LMIs (:func:`lmi_blocks`) and the DPP
                           problem (:class:`HinfSDP`, :func:`get_sdp`)
``lmi.conic_form``         the parameter → conic-data map (:class:`CompiledSDP`, :func:`conic_data`)
``lmi.certificate``        the independent check of an infeasibility certificate (Rust by
                           default, numpy the reference) and the projection of a kept one
``lmi.backends``           one module per solve backend (``cvxpy``, ``clarabel_direct``, ``ipm``),
                           :data:`BACKENDS` filled in ``lmi.backends.registry``
``lmi.verification``       :func:`verify` in numpy (shares no code with any backend)
``lmi._stacked``           its numpy engine: every LMI of a set of answers evaluated at once
``lmi._verify_loop``       the straightforward verify, the reference of tests and benches only
``lmi.solve``              the staged solve (:func:`solve_rchc`, :func:`solve_rcmhhc`)
========================== ===================================================================

This package is the single source of the conic formulation: :func:`lmi_blocks` assembles every
LMI of the paper from a dictionary of model matrices and the decision values, either as cvxpy
expressions (to solve) or as numpy arrays (to verify), so that the solved and the checked
inequalities cannot drift apart. It must not import the controllers, the closed loop or anything
above them.

Sizes (issue 16)
----------------
Every function takes any "discrete LFT system": an object with the twelve matrices ``Ad … Dinfd``
of consistent sizes, ``Ts`` and ``continuous``. The sizes (:class:`Dims`) are read off the
matrices: n states (Ad (n, n)), m inputs (Bud (n, m)), nw disturbances (Bwd (n, nw)), nd
uncertainty channels (E1d (n, nd), Δ = diag(δ_1 … δ_nd), |δ_i| <= 1), nz performance outputs
(C2d (nz, n)), ni constrained outputs (Cinfd (ni, n), |z∞,i| <= 1). Nothing in the package
assumes the manipulator's (8, 2, 2, 2, 2, 4); :data:`PAPER_DIMS` is only the default of the few
calls that name no system (``get_sdp(kind, form, with_56)``, ``Coordinates.identity()``,
``check_state(x)``). The verification checks the closed loop at the 2**nd δ vertices and, where
``dmodel.continuous is not None``, on the exact discretisation at :func:`exact_points`
(``Verification.exact_checked`` records whether it did).

Conventions (docs/paper_errata.md, section 2)
---------------------------------------------
* δ = diag(δ_1 … δ_nd) has scalar blocks, so the "diagonal T_b with antisymmetric elements" is 0:
  ``T_b = V_b = 0`` is forced, ``T_a = -T_c``, ``V_a = -V_c`` with ``T_c, V_c`` positive diagonal.
  (53)/(42) then is the scaled robust H∞ LMI of size 2n + nz + nw + 2nd (blocks n, nz, nd, n,
  nw, nd; 24 = 8, 2, 2, 8, 2, 2 for the manipulator).
* ``form="paper"`` keeps the multipliers V_ci of (50)/(54) and the LMI (56); ``form="reduced"``
  drops V (its limit Vc → ∞, the exact constraint since z∞ carries no δ) and writes (56) as the
  scalar ``ρ <= c_k = x(k)ᵀH_{k-1}x(k) + h0 - h_{k-1}`` — equivalent because ρ is minimised and
  (55) already bounds ``x(k)ᵀN⁻¹x(k) <= ρ``.
* ``constraint_mode="paper"``: (54) with ρ_f as printed; ``"consistent"``: (54) with the bound
  ``ρ_f (1 + σ)`` of (60), which keeps the constraint guarantee when σ > 0.
* The direct term D2ω (ω → z2) sits in the ω column of the z2 row of (53); it is 0 for the
  paper's link-rate channel.

Conditioning (docs/paper_errata.md, section 3)
----------------------------------------------
Clarabel fails (NumericalError, or an inaccurate answer that is not robustly stabilising) on
the problem in the physical coordinates. Every problem is therefore solved in coordinates
``x = L x̃`` with ``N ≈ L Lᵀ`` (a Cholesky factor of a near-optimal N: the previous step's, or a
first-stage solve) and with the uncertainty channels balanced by ``E1 δ F1 = (E1 S) δ (S⁻¹ F1)``.
Both are exact congruences: the feasible set, λ and ρ are unchanged, and ``N = L Ñ Lᵀ``,
``R = R̃ Lᵀ``, ``T_c = S T̃_c S`` map the answer back. Verification is done in the physical
coordinates and again in the chol(N) coordinates of the answer itself. With the LQR seed
(q, r) = (1, 1) Clarabel solves RCHC for all four disturbance channels and agrees with CVXOPT
(tests/test_lmi.py::test_rchc_all_channels_two_solvers, slow); on infeasible σ = 0 problems it
reports a solver error, never a false "optimal", and CVXOPT certifies infeasibility
(test_rcmhhc_infeasible_at_sigma0_certified_by_cvxopt, test_solver_error_is_unknown_never_a_solution).
"""

from __future__ import annotations

from .backends.base import Backend, RawSolution, raw_outcome
from .backends.registry import BACKENDS, DEFAULT_BACKEND, _check_backend
from .checks import (CONSTRAINT_MODES, FORMS, PAPER_DIMS, SOLVERS, X_ABS_MAX, _MATRIX_NAMES, Dims, _check_choice,
                     _check_x_magnitude, _int_at_least, _nonneg, _real, check_dmodel, check_matrices, check_rho_f,
                     check_solver_opts, check_state, check_weights, has_exact, matrix_shapes, model_dims,
                     model_matrices)
from .conic_form import CompiledSDP, ConicData, compiled, conic_data, reference_conic_data
from .coordinates import Coordinates, initial_coordinates, seed_coordinates, transform_matrices
from .formulation import HinfSDP, get_sdp, lmi_blocks
from .solve import EXCEPTION_STATUS, LMISolution, solve_rchc, solve_rcmhhc
from .warm import WARM_MAX_ITER, WarmState
from .verification import (MIN_EIG_REL_TOL, SCHUR_TOL, Verification, delta_vertices, ellipsoid_bounds, exact_points,
                           schur_checks, verify)

__all__ = [
    "SOLVERS",
    "FORMS",
    "CONSTRAINT_MODES",
    "BACKENDS",
    "DEFAULT_BACKEND",
    "Backend",
    "raw_outcome",
    "MIN_EIG_REL_TOL",
    "Coordinates",
    "RawSolution",
    "LMISolution",
    "Verification",
    "HinfSDP",
    "ConicData",
    "CompiledSDP",
    "compiled",
    "conic_data",
    "reference_conic_data",
    "get_sdp",
    "model_matrices",
    "model_dims",
    "matrix_shapes",
    "has_exact",
    "Dims",
    "PAPER_DIMS",
    "delta_vertices",
    "exact_points",
    "transform_matrices",
    "seed_coordinates",
    "initial_coordinates",
    "lmi_blocks",
    "solve_rchc",
    "solve_rcmhhc",
    "verify",
    "schur_checks",
    "ellipsoid_bounds",
    "WarmState",
    "WARM_MAX_ITER",
]
