"""Independent check of a primal infeasibility (Farkas) certificate of conic data, and the projection of a kept one.

Owns :func:`check_infeasibility_certificate` (the check), :func:`check_projected_certificate` (the
check of a certificate projected onto the null space of ``Aᵀ``), :func:`project_null_space` and
:func:`certificate_gram` (that projection and its kept factorisation), :class:`CertificateCheck`
and :data:`ENGINES`. The check is what lets a solver's "infeasible" count: a backend may report
``status="infeasible"`` only when it passes on the solver's ``z``. Two engines: ``"rust"`` (the
default, ``rust/src/verify/certificate.rs`` through ``fjms._core``) and ``"numpy"``, this module's
reference implementation; they decide alike, with the same reasons, and report the same numbers
to rounding (tests/test_certificate_rust.py). Neither shares code with any solver (the Rust one
lives in the verification module, which does not use ``crate::conic``): this module must not
import a backend, the staged solve or anything above :mod:`fjms.lmi`.

For ``min qᵀx s.t. A x + s = b, s ∈ K`` (Clarabel's form, K self-dual), a ``z`` with
``Aᵀz = 0``, ``bᵀz < 0`` and ``z ∈ K`` proves that no ``x`` exists: ``0 = xᵀAᵀz = (b − s)ᵀz
= bᵀz − sᵀz < 0`` for every ``s ∈ K``. With ``z`` normalised to ``bᵀz = −1`` the check asks
(issue 9) ``‖Aᵀz‖∞ ≤ 1e-8 · max(1, ‖z‖∞)`` and ``λ_min ≥ −1e-9 · ‖z‖∞`` in every PSD block
(entries ``≥ −1e-9 · ‖z‖∞`` in the orthant).

What is checked is ``z``: a ``z`` that is not finite or not of ``b``'s length, ``bᵀz ≥ 0``, a
normalisation that overflows, cones that do not cover ``z`` or a cone of another kind fail the
check, with a reason; they never raise. ``A`` and ``b`` are the problem's data: ``b`` not of
``A``'s rows, ``A`` or ``b`` not finite, a cone of negative size raise (both engines alike).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from .. import _core
from ..errors import ParameterError, ShapeError

__all__ = ["ATZ_TOL", "CONE_TOL", "ENGINES", "CertificateCheck", "certificate_gram", "check_infeasibility_certificate",
           "check_projected_certificate", "project_null_space"]

#: ``‖Aᵀz‖∞ ≤ ATZ_TOL · max(1, ‖z‖∞)`` for ``bᵀz = −1``.
ATZ_TOL = 1e-8
#: Cone membership: ``λ_min ≥ −CONE_TOL · ‖z‖∞``.
CONE_TOL = 1e-9
#: The engines of the check and the projection: ``"rust"`` (the default) and ``"numpy"`` (the reference).
ENGINES: tuple[str, ...] = ("rust", "numpy")

if _core.certificate_tolerances() != (ATZ_TOL, CONE_TOL):  # pragma: no cover - build mismatch
    raise ImportError("fjms._core was built with other certificate tolerances than fjms.lmi.certificate")

_NOT_FINITE = "z not finite or of the wrong length"
_OVERFLOW = "b'z or z/|b'z| overflows"


@dataclass(frozen=True)
class CertificateCheck:
    """Outcome of :func:`check_infeasibility_certificate` (all on ``z`` normalised to ``bᵀz = −1``)."""

    passed: bool
    bz: float
    atz: float
    z_norm: float
    min_eig: float
    reason: str = ""

    def describe(self) -> str:
        """One line for a record: passed or failed, the normalised residuals, and why it failed.

        Returns
        -------
        str
            E.g. ``"certificate passed: |A'z|=1.00e-12 |z|=2.00e+00 min_eig=0.00e+00"``.
        """
        if not self.passed and self.reason == "b'z >= 0":  # nothing was normalised: no residuals
            return f"certificate failed: b'z >= 0 (b'z = {self.bz:.3g})"
        if not self.passed and self.reason in (_NOT_FINITE, _OVERFLOW):
            return f"certificate failed: {self.reason}"
        return (f"certificate {'passed' if self.passed else 'failed'}: |A'z|={self.atz:.2e} "
                f"|z|={self.z_norm:.2e} min_eig={self.min_eig:.2e} {self.reason}").strip()


@functools.lru_cache(maxsize=64)
def _triangle(k: int) -> tuple[np.ndarray, np.ndarray]:
    """For Clarabel's triangle of order k (upper triangle column by column = numpy's lower triangle
    row by row): the triangle index of every entry of a row-major k×k matrix and its scale (1 on
    the diagonal, 1/√2 off it), read-only."""
    rows, cols = np.tril_indices(k)
    idx = np.zeros((k, k), dtype=np.intp)
    idx[rows, cols] = np.arange(rows.size)
    idx[cols, rows] = np.arange(rows.size)
    scale = np.full((k, k), 1.0 / np.sqrt(2.0))
    np.fill_diagonal(scale, 1.0)
    idx, scale = idx.ravel(), scale.ravel()
    idx.setflags(write=False)
    scale.setflags(write=False)
    return idx, scale


def _smat(v: np.ndarray, k: int) -> np.ndarray:
    """Clarabel's triangle (upper triangle column by column, off-diagonals × √2) → symmetric k×k (a
    new array, by one gather)."""
    idx, scale = _triangle(k)
    return (v[idx] * scale).reshape(k, k)


def _cone_sizes(cones: Sequence[Any]) -> list[tuple[str, int]]:
    out = []
    for c in cones:
        if isinstance(c, tuple):
            out.append((str(c[0]), int(c[1])))
            continue
        name = type(c).__name__
        if "Nonnegative" in name:
            out.append(("l", int(c.dim)))
        elif "PSDTriangle" in name:
            out.append(("s", int(c.dim)))
        else:
            out.append((name, int(getattr(c, "dim", 0))))
    return out


def _engine(engine: str) -> str:
    if engine not in ENGINES:
        raise ParameterError(f"engine must be one of {ENGINES}, got {engine!r}")
    return engine


def _vectors(b: Any, z: Any) -> tuple[np.ndarray, np.ndarray]:
    return np.asarray(b, dtype=float).reshape(-1), np.asarray(z, dtype=float).reshape(-1)


def _check_data(A: Any, b: np.ndarray, sizes: list[tuple[str, int]]) -> None:
    """The data errors of the Rust engine, raised alike by the numpy engine."""
    m = A.shape[0]
    if b.shape != (m,):
        raise ShapeError(f"b must have shape ({m},) (the rows of A), got {b.shape}")
    for name, v in (("A.data", _compressed(A)[4]), ("b", b)):
        bad = np.flatnonzero(~np.isfinite(v))
        if bad.size:
            raise ParameterError(f"{name}[{bad[0]}] must be finite, got {v[bad[0]]}")
    for i, (_, size) in enumerate(sizes):
        if size < 0:
            raise ParameterError(f"cones[{i}] must be of size >= 0, got {size}")


def _check_numpy(A: Any, b: np.ndarray, z: np.ndarray, sizes: list[tuple[str, int]]) -> CertificateCheck:
    """The reference check (numpy) of validated data."""
    nan = float("nan")
    if z.shape != b.shape:
        return CertificateCheck(False, nan, nan, nan, nan, _NOT_FINITE)
    with np.errstate(over="ignore", invalid="ignore"):  # an overflow fails the check below, never warns
        bz = float(b @ z)
    if not np.all(np.isfinite(z)):
        return CertificateCheck(False, bz, nan, nan, nan, _NOT_FINITE)
    if not bz < 0.0:
        return CertificateCheck(False, bz, nan, nan, nan, "b'z >= 0")
    with np.errstate(over="ignore"):
        zc = z / -bz
    if not (np.isfinite(bz) and np.all(np.isfinite(zc))):  # b'z = -inf would make every z/|b'z| zero
        return CertificateCheck(False, bz, nan, nan, nan, _OVERFLOW)
    atz_v = np.abs(A.T @ zc)
    atz = float(np.max(atz_v)) if atz_v.size else 0.0
    zn = float(np.max(np.abs(zc)))
    min_eig = np.inf
    off = 0
    blocks: dict[int, list[np.ndarray]] = {}  # PSD blocks by order, one stacked eigvalsh each
    for kind, size in sizes:
        if kind == "l":
            seg = zc[off:off + size]
            off += size
            if seg.size:
                min_eig = min(min_eig, float(seg.min()))
        elif kind == "s":
            d = size * (size + 1) // 2
            if size and off + d <= zc.size:  # a block past the end of z: the cones do not cover it
                blocks.setdefault(size, []).append(_smat(zc[off:off + d], size))
            off += d
        else:
            return CertificateCheck(False, -1.0, atz, zn, nan, f"unsupported cone {kind!r}")
    for mats in blocks.values():
        min_eig = min(min_eig, float(np.linalg.eigvalsh(np.stack(mats))[:, 0].min()))
    if off != zc.size:
        return CertificateCheck(False, -1.0, atz, zn, float(min_eig), "cones do not cover z")
    ok_atz = atz <= ATZ_TOL * max(1.0, zn)
    ok_cone = min_eig >= -CONE_TOL * zn
    reason = "" if ok_atz and ok_cone else ("A'z too large" if not ok_atz else "z outside the cone")
    return CertificateCheck(bool(ok_atz and ok_cone), -1.0, atz, zn, float(min_eig), reason)


def _compressed(A: Any) -> tuple:
    """(shape, format, indptr, indices, data) of ``A`` for ``fjms._core``: a CSC or CSR matrix as it
    is (no copy where its values are float64), any other sparse format or array as CSC."""
    fmt = getattr(A, "format", None)
    if fmt not in ("csc", "csr"):
        import scipy.sparse as sp

        A = A.tocsc() if fmt is not None else sp.csc_matrix(np.asarray(A, dtype=float))
        fmt = "csc"
    data, indices, nnz = A.data, A.indices, int(A.indptr[-1])
    if data.dtype != np.float64:
        data = data.astype(np.float64)
    if indices.size != nnz:  # storage past the last entry (scipy allows it)
        data, indices = data[:nnz], indices[:nnz]
    return A.shape, fmt, A.indptr, indices, data


def check_infeasibility_certificate(A: Any, b: np.ndarray, z: np.ndarray, cones: Sequence[Any], *,
                                    engine: str = "rust") -> CertificateCheck:
    """Check that ``z`` certifies ``{x : b − A x ∈ K}`` empty (see the module docstring).

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray (m, n)
        CSC (the conic data's form) or CSR is read as it is; any other form is converted to CSC.
    b, z : ndarray (m,)
        Anything numpy turns into float vectors (flattened).
    cones : list
        ``("l", n)`` / ``("s", k)`` tuples or Clarabel cone objects in row order; any other cone
        fails the check (its dual cone is not tested here).
    engine : {"rust", "numpy"}
        ``"rust"`` (default): ``fjms._core.check_infeasibility_certificate``
        (rust/src/verify/certificate.rs; λ_min by the verification's own symmetric eigenvalue
        kernels). ``"numpy"``: the reference in this module (one ``eigvalsh`` per PSD order).

    Returns
    -------
    CertificateCheck
        Pass/fail, the normalised residuals and the reason of a failure.

    Raises
    ------
    ShapeError, ParameterError
        ``b`` not of ``A``'s rows, ``A`` or ``b`` not finite, a cone of negative size, an unknown
        engine. Never for ``z``: its trouble fails the check.
    """
    engine = _engine(engine)
    b, z = _vectors(b, z)
    sizes = _cone_sizes(cones)
    if engine == "numpy":
        _check_data(A, b, sizes)
        return _check_numpy(A, b, z, sizes)
    return CertificateCheck(*_core.check_infeasibility_certificate(_compressed(A), b, z, sizes))


def _gram_numpy(A: Any) -> tuple:
    """The numpy engine's (dense A, Cholesky factor of AᵀA, or None where it fails)."""
    import scipy.linalg as sla

    Ad = A.toarray() if hasattr(A, "toarray") else np.asarray(A, dtype=float)
    try:
        return Ad, sla.cho_factor(Ad.T @ Ad, check_finite=False)
    except (np.linalg.LinAlgError, ValueError):
        return Ad, None


def _project_numpy(gram: tuple, z: np.ndarray) -> np.ndarray:
    """z − A y with AᵀA y = Aᵀz, two passes (the reference; ``lstsq`` where AᵀA was not factored)."""
    import scipy.linalg as sla

    Ad, factor = gram
    if factor is None:
        y, *_ = np.linalg.lstsq(Ad, z, rcond=None)
        return z - Ad @ y
    zr = np.array(z, dtype=float)
    for _ in range(2):
        zr = zr - Ad @ sla.cho_solve(factor, Ad.T @ zr, check_finite=False)
    return zr


def certificate_gram(A: Any, *, engine: str = "rust") -> Any:
    """The factorisation :func:`project_null_space` needs for ``A``, to keep while ``A`` stays the same.

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray (m, n)
        As for :func:`check_infeasibility_certificate`.
    engine : {"rust", "numpy"}
        ``"rust"`` (default): a ``fjms._core.CertificateGram``, which owns a copy of ``A`` and the
        Cholesky factor of the Gram matrix ``AᵀA`` (n, n), formed from A's sparse rows; where that
        factorisation fails (``A`` without full column rank) the Householder QR of ``A`` with column
        pivoting instead (``.factored`` says which, ``.rank`` the rank it uses). ``"numpy"``: the
        tuple (dense ``A`` (m, n), ``scipy.linalg.cho_factor`` of ``AᵀA`` or None where it fails,
        then ``lstsq`` is used).

    Returns
    -------
    fjms._core.CertificateGram or tuple
        For the same engine's :func:`project_null_space` and :func:`check_projected_certificate`.
    """
    if _engine(engine) == "numpy":
        return _gram_numpy(A)
    return _core.CertificateGram(_compressed(A))


def _gram_of(A: Any, gram: Any, engine: str) -> Any:
    if gram is None:
        return certificate_gram(A, engine=engine)
    rust = isinstance(gram, _core.CertificateGram)
    if rust != (engine == "rust"):
        raise ParameterError(f"gram must be certificate_gram(A, engine={engine!r}), got {type(gram).__name__}")
    shape = gram.shape if rust else gram[0].shape
    if tuple(shape) != tuple(A.shape):
        raise ShapeError(f"gram must have shape of A's shape {tuple(A.shape)}, got {tuple(shape)}")
    return gram


def project_null_space(A: Any, z: np.ndarray, gram: Any = None, *, engine: str = "rust") -> np.ndarray:
    """``z`` projected onto the null space of ``Aᵀ``: ``z − A y`` with ``AᵀA y = Aᵀz``.

    Two passes of the Cholesky solve (the second corrects the rounding of the first); where ``AᵀA``
    could not be factored, ``z`` minus its least-squares projection onto the range of ``A``. A
    certificate of the previous step's data then has ``Aᵀz = 0`` on the new data to rounding;
    whether it still certifies anything is for :func:`check_infeasibility_certificate` to say.

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray (m, n)
    z : ndarray (m,)
        Entries that are not finite spread through the result; they do not raise.
    gram : optional
        :func:`certificate_gram` of this ``A`` and engine, when kept; built here if None.
    engine : {"rust", "numpy"}
        As for :func:`certificate_gram`.

    Returns
    -------
    ndarray (m,)
        A new array.

    Raises
    ------
    ShapeError, ParameterError
        ``z`` not of ``A``'s rows, a ``gram`` of another engine or shape, an unknown engine.
    """
    engine = _engine(engine)
    g = _gram_of(A, gram, engine)
    z = np.asarray(z, dtype=float).reshape(-1)
    if engine == "rust":
        return g.project(z)
    if z.shape != (A.shape[0],):
        raise ShapeError(f"z must have shape ({A.shape[0]},) (the rows of A), got {z.shape}")
    return _project_numpy(g, z)


def check_projected_certificate(A: Any, b: np.ndarray, z: np.ndarray, cones: Sequence[Any], gram: Any = None, *,
                                engine: str = "rust") -> CertificateCheck:
    """:func:`check_infeasibility_certificate` of ``z`` projected by :func:`project_null_space`, in one call.

    The step a kept certificate of the previous step's data takes on the new data. With the Rust
    engine the projection and the check run in one call into ``fjms._core`` (the projected ``z``
    is not copied back to Python). The check always uses ``A`` itself, so a ``gram`` of another
    matrix of ``A``'s shape can only make it fail.

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray (m, n)
    b, z : ndarray (m,)
        ``z``: the certificate to project and check.
    cones : list
        As for :func:`check_infeasibility_certificate`.
    gram : optional
        :func:`certificate_gram` of this ``A`` and engine, when kept; built here if None.
    engine : {"rust", "numpy"}
        As for :func:`check_infeasibility_certificate`.

    Returns
    -------
    CertificateCheck
        The check of the projected ``z``; a ``z`` that is not of ``b``'s length fails it
        unprojected.

    Raises
    ------
    ShapeError, ParameterError
        As :func:`check_infeasibility_certificate`, and for a ``gram`` of another engine or shape.

    Notes
    -----
    Cost (``python3 benches/verify_bench.py --only certificates``: the 15 kept certificates the ipm
    backend re-tries along the first 40 samples of the paper run, A 527×56 with 1561 entries, one
    process, CPU time, load 0.9-1.6): the Rust engine takes 0.21 of the numpy engine's time with a
    fresh factorisation (0.090 ms against 0.432 ms) and 0.18 with the factorisation kept (0.055 ms
    against 0.311 ms). Of a fresh Rust call about 28 µs is the Gram matrix and its Cholesky factor,
    25 µs the λ_min of the PSD blocks (one of order 24, five of order 9), 11 µs the two projection
    passes, 4-5 µs the Python side.
    """
    engine = _engine(engine)
    g = _gram_of(A, gram, engine)
    b, z = _vectors(b, z)
    sizes = _cone_sizes(cones)
    if engine == "numpy":
        _check_data(A, b, sizes)
        return _check_numpy(A, b, _project_numpy(g, z) if z.shape == b.shape else z, sizes)
    return CertificateCheck(*_core.check_infeasibility_certificate(_compressed(A), b, z, sizes, g))
