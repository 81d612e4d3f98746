"""LMI formulations of RCHC (eq. 51) and RCMHHC (eq. 59), their solution and verification.

This module is the single source of the conic formulation: :func:`lmi_blocks` assembles every
LMI of the paper from a dictionary of model matrices and the decision values, either as cvxpy
expressions (to solve) or as numpy arrays (to verify), so that the solved and the checked
inequalities cannot drift apart. :class:`HinfSDP` wraps it in a DPP-parametrised cvxpy problem.

Conventions (``shared/FACTS.md``)
---------------------------------
* δ = diag(δ1, δ2) has scalar blocks, so the "diagonal T_b with antisymmetric elements" is 0:
  ``T_b = V_b = 0`` is forced, ``T_a = -T_c``, ``V_a = -V_c`` with ``T_c, V_c`` positive diagonal.
  (53)/(42) then is the scaled robust H∞ LMI of size 24 (blocks 8, 2, 2, 8, 2, 2).
* ``form="paper"`` keeps the multipliers V_ci of (50)/(54) and the LMI (56); ``form="reduced"``
  drops V (its limit Vc → ∞, the exact constraint since z∞ carries no δ) and writes (56) as the
  scalar ``ρ <= c_k = x(k)ᵀH_{k-1}x(k) + h0 - h_{k-1}`` — equivalent because ρ is minimised and
  (55) already bounds ``x(k)ᵀN⁻¹x(k) <= ρ``.
* ``constraint_mode="paper"``: (54) with ρ_f as printed; ``"consistent"``: (54) with the bound
  ``ρ_f (1 + σ)`` of (60), which keeps the constraint guarantee when σ > 0.
* The direct term D2ω (ω → z2) sits in the ω column of the z2 row of (53); it is 0 for the
  paper's link-rate channel.

Conditioning
------------
Clarabel fails (NumericalError, or an inaccurate answer that is not robustly stabilising) on
the problem in the physical coordinates. Every problem is therefore solved in coordinates
``x = L x̃`` with ``N ≈ L Lᵀ`` (a Cholesky factor of a near-optimal N: the previous step's, or a
first-stage solve) and with the uncertainty channels balanced by ``E1 δ F1 = (E1 S) δ (S⁻¹ F1)``.
Both are exact congruences: the feasible set, λ and ρ are unchanged, and ``N = L Ñ Lᵀ``,
``R = R̃ Lᵀ``, ``T_c = S T̃_c S`` map the answer back. Verification is done in the physical
coordinates and again in the chol(N) coordinates of the answer itself.

Measured (2-core machine, shared load; scripts /tmp/control/measure_channels.py and
scenario_run.py of the issue-3 report): with the LQR seed (q, r) = (1, 1) Clarabel solves
RCHC for all four channels in one stage (21-28 iterations) and agrees with CVXOPT to <= 1.1e-5
in λ²; along the 150-step paper scenario every σ = 0 problem that is infeasible made Clarabel
report NumericalError / infeasible_inaccurate (never a false "optimal"), CVXOPT then certified
infeasibility, and the σ_fb re-solve in the previous step's coordinates was accepted.
"""

from __future__ import annotations

from .backends.base import RawSolution, raw_outcome
from .backends.clarabel_direct import CompiledSDP, ConicData, compiled, conic_data, reference_conic_data
from .backends.registry import BACKENDS, _check_backend
from .checks import (CONSTRAINT_MODES, FORMS, SOLVERS, X_ABS_MAX, _MATRIX_NAMES, _MATRIX_SHAPES, _check_choice,
                     _check_x_magnitude, _int_at_least, _nonneg, _real, check_dmodel, check_matrices, check_rho_f,
                     check_solver_opts, check_state, check_weights, model_matrices)
from .coordinates import Coordinates, initial_coordinates, seed_coordinates, transform_matrices
from .formulation import HinfSDP, get_sdp, lmi_blocks
from .solve import EXCEPTION_STATUS, LMISolution, solve_rchc, solve_rcmhhc
from .verification import MIN_EIG_REL_TOL, SCHUR_TOL, Verification, ellipsoid_bounds, schur_checks, verify

__all__ = [
    "SOLVERS",
    "FORMS",
    "CONSTRAINT_MODES",
    "BACKENDS",
    "raw_outcome",
    "MIN_EIG_REL_TOL",
    "Coordinates",
    "RawSolution",
    "LMISolution",
    "Verification",
    "HinfSDP",
    "model_matrices",
    "transform_matrices",
    "lmi_blocks",
    "solve_rchc",
    "solve_rcmhhc",
    "verify",
    "schur_checks",
    "ellipsoid_bounds",
]
