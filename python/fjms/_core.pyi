# Type stubs of the Rust extension module fjms._core (hand-written; keep in sync with rust/src/py/mod.rs).
# Users never import _core: the public API is fjms.plant, fjms.discretize, fjms.conic and fjms.Params.

import numpy as np
import numpy.typing as npt

__version__: str
MAX_THREADS: int
MAX_SUBSTEPS: int
PAPER_ZOH_MIN_RCOND: float

_F64 = npt.NDArray[np.float64]

class Params:
    def __init__(
        self,
        *,
        L1: float = 0.5,
        L2: float = 0.5,
        Lc1: float = 0.25,
        Lc2: float = 0.25,
        m1: float = 20.0,
        m2: float = 10.0,
        I1: float = 5.6,
        I2: float = 2.8,
        J1: float = 6.183,
        J2: float = 0.858,
        k1: float = 1000.0,
        k2: float = 1000.0,
        g: float = 9.81,
    ) -> None: ...
    def alphas(self) -> tuple[float, float, float, float, float]: ...

def dynamics(x: _F64, u: _F64, w: _F64, params: Params, k: _F64, bw: _F64) -> _F64: ...
def rk4_step(
    x: _F64, u: _F64, w: _F64, params: Params, k: _F64, bw: _F64, ts: float, substeps: int
) -> _F64: ...
def simulate(
    x0: _F64,
    u_seq: _F64,
    w_seq: _F64,
    k_seq: _F64,
    params: Params,
    bw: _F64,
    ts: float,
    substeps: int,
    threads: int | None = None,
) -> tuple[_F64, _F64, npt.NDArray[np.int64]]: ...
def simulate_fixed_gain(
    gain: _F64,
    x0: _F64,
    w_seq: _F64,
    k_seq: _F64,
    params: Params,
    bw: _F64,
    ts: float,
    substeps: int,
    threads: int | None = None,
) -> tuple[_F64, _F64, npt.NDArray[np.int64]]: ...
def expm(m: _F64) -> _F64: ...
def zoh(a: _F64, b: _F64, ts: float) -> tuple[_F64, _F64]: ...
def paper_zoh(a: _F64, b: _F64, ts: float) -> tuple[_F64, _F64]: ...

class ConicSolver:
    def __init__(
        self,
        m: int,
        n: int,
        indptr: npt.NDArray[np.int64],
        indices: npt.NDArray[np.int64],
        cones: list[tuple[str, int]],
    ) -> None: ...
    @property
    def n(self) -> int: ...
    @property
    def m(self) -> int: ...
    @property
    def nnz(self) -> int: ...
    def solve(
        self,
        q: _F64,
        data: _F64,
        b: _F64,
        settings: list[tuple[str, float]] = ...,
        start: tuple[_F64, _F64, _F64, float, float] | None = None,
    ) -> dict[str, object]:
        """Keys: status, x, s, z, iterations, pobj, dobj, gap_abs, gap_rel, res_primal, res_dual,
        res_primal_inf, res_dual_inf, tau, kappa, solve_time, phase_time, reason, warm, snapshot
        (None or (x, s, z, tau, kappa))."""
        ...
    def supports_feasible_blend(self, data: _F64, j: int) -> bool: ...
    def feasible_blend(
        self,
        data: _F64,
        b: _F64,
        x_prev: _F64,
        x_c: _F64,
        j: int,
        thetas: list[float],
        fraction: float,
        margin: float,
    ) -> tuple[_F64, _F64, float] | None: ...

def conic_default_settings() -> list[tuple[str, float]]: ...
def conic_check_settings(settings: list[tuple[str, float]]) -> None: ...

class LmiVerifier:
    """The checks of ``fjms.lmi.verify`` for one discrete LFT model (rust/src/verify)."""

    def __init__(
        self,
        matrices: dict[str, _F64],
        exact_ad: _F64,
        exact_bud: _F64,
        x_abs_max: float,
    ) -> None:
        """``matrices``: Ad, Bud, Bwd, E1d, F1d, F2d, C2d, D2d, D2wd, E2d, Cinfd, Dinfd (2-D, shapes
        that fit together); ``exact_ad`` (P, n, n), ``exact_bud`` (P, n, nu): the exact-ZOH pairs
        of the δ grid; ``x_abs_max``: largest |x_i| accepted."""
        ...
    @property
    def dims(self) -> tuple[int, int, int, int, int, int]:
        """(n, nu, nw, nq, nz, ni)."""
        ...
    @property
    def n_exact(self) -> int: ...
    def check(
        self,
        kind: str,
        form: str,
        with_56: bool,
        n: _F64,
        r: _F64,
        lam2: float,
        tc: _F64,
        inv_rho54: float,
        *,
        vc: _F64 | None = None,
        rho: float | None = None,
        k: _F64 | None = None,
        x: _F64 | None = None,
        rho_bound: float | None = None,
        ck: float | None = None,
        rho_f: float | None = None,
    ) -> tuple[bool, float, float, list[str], list[float], float, float, _F64 | None, list[str]]:
        """(passed, min_eig, min_eig_scaled, LMI names, their λ_min/‖M‖₂, rho_lft, rho_exact,
        zinf_bound or None, reasons)."""
        ...
    def blocks(
        self,
        kind: str,
        form: str,
        with_56: bool,
        n: _F64,
        r: _F64,
        lam2: float,
        tc: _F64,
        inv_rho54: float,
        *,
        vc: _F64 | None = None,
        rho: float | None = None,
        k: _F64 | None = None,
        x: _F64 | None = None,
        rho_bound: float | None = None,
        ck: float | None = None,
        rho_f: float | None = None,
    ) -> list[tuple[str, _F64]]:
        """The LMIs at the candidate, physical coordinates, in the order of ``lmi_blocks``."""
        ...

def verify_tolerances() -> tuple[float, float]:
    """(MIN_EIG_REL_TOL, SCHUR_TOL) of the Rust verification."""
    ...

_Index = npt.NDArray[np.int32] | npt.NDArray[np.int64]
# A as scipy's compressed arrays: (shape (m, n), format "csc" | "csr", indptr, indices, data)
_Compressed = tuple[tuple[int, int], str, _Index, _Index, _F64]
_Check = tuple[bool, float, float, float, float, str]

class CertificateGram:
    """The projection onto the null space of Aᵀ of one A (rust/src/verify/certificate.rs): the Cholesky
    factor of AᵀA, or the pivoted QR of A where that fails; its own copy of A."""

    def __init__(self, a: _Compressed) -> None: ...
    @property
    def shape(self) -> tuple[int, int]: ...
    @property
    def factored(self) -> bool:
        """The Cholesky factorisation of AᵀA succeeded (else the pivoted QR of A is used)."""
        ...
    @property
    def rank(self) -> int: ...
    def project(self, z: _F64) -> _F64:
        """z (m,) projected onto the null space of Aᵀ (a new array)."""
        ...

def check_infeasibility_certificate(
    a: _Compressed, b: _F64, z: _F64, cones: list[tuple[str, int]], gram: CertificateGram | None = None
) -> _Check:
    """(passed, bz, atz, z_norm, min_eig, reason) of ``fjms.lmi.certificate.check_infeasibility_certificate``;
    of z projected by ``gram`` (a CertificateGram of this A) where given."""
    ...

def certificate_tolerances() -> tuple[float, float]:
    """(ATZ_TOL, CONE_TOL) of the Rust certificate check."""
    ...
