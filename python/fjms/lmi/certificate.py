"""Independent numpy check of a primal infeasibility (Farkas) certificate of conic data.

Owns :func:`check_infeasibility_certificate`. It is what lets a solver's "infeasible" count: a
backend may report ``status="infeasible"`` only when this check passes on the solver's ``z``.
It shares no code with any solver (numpy only) and must not import a backend, the staged solve
or anything above :mod:`fjms.lmi`.

For ``min qᵀx s.t. A x + s = b, s ∈ K`` (Clarabel's form, K self-dual), a ``z`` with
``Aᵀz = 0``, ``bᵀz < 0`` and ``z ∈ K`` proves that no ``x`` exists: ``0 = xᵀAᵀz = (b − s)ᵀz
= bᵀz − sᵀz < 0`` for every ``s ∈ K``. With ``z`` normalised to ``bᵀz = −1`` the check asks
(issue 9) ``‖Aᵀz‖∞ ≤ 1e-8 · max(1, ‖z‖∞)`` and ``λ_min ≥ −1e-9 · ‖z‖∞`` in every PSD block
(entries ``≥ −1e-9 · ‖z‖∞`` in the orthant).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

__all__ = ["ATZ_TOL", "CONE_TOL", "CertificateCheck", "check_infeasibility_certificate"]

#: ``‖Aᵀz‖∞ ≤ ATZ_TOL · max(1, ‖z‖∞)`` for ``bᵀz = −1``.
ATZ_TOL = 1e-8
#: Cone membership: ``λ_min ≥ −CONE_TOL · ‖z‖∞``.
CONE_TOL = 1e-9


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
        if not self.passed and self.reason == "z not finite or of the wrong length":
            return "certificate failed: z not finite or of the wrong length"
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


def check_infeasibility_certificate(A: Any, b: np.ndarray, z: np.ndarray, cones: Sequence[Any]) -> CertificateCheck:
    """Check that ``z`` certifies ``{x : b − A x ∈ K}`` empty (see the module docstring).

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray (m, n)
    b, z : ndarray (m,)
    cones : list
        ``("l", n)`` / ``("s", k)`` tuples or Clarabel cone objects in row order; any other cone
        fails the check (its dual cone is not tested here).
    """
    z = np.asarray(z, dtype=float).reshape(-1)
    b = np.asarray(b, dtype=float).reshape(-1)
    bz = float(b @ z)
    nan = float("nan")
    if not np.all(np.isfinite(z)) or z.shape != b.shape:
        return CertificateCheck(False, bz, nan, nan, nan, "z not finite or of the wrong length")
    if not bz < 0.0:
        return CertificateCheck(False, bz, nan, nan, nan, "b'z >= 0")
    zc = z / -bz
    atz = float(np.max(np.abs(A.T @ zc))) if zc.size else 0.0
    zn = float(np.max(np.abs(zc)))
    min_eig = np.inf
    off = 0
    blocks: dict[int, list[np.ndarray]] = {}  # PSD blocks by order, one stacked eigvalsh each
    for kind, size in _cone_sizes(cones):
        if kind == "l":
            seg = zc[off:off + size]
            off += size
            if seg.size:
                min_eig = min(min_eig, float(seg.min()))
        elif kind == "s":
            d = size * (size + 1) // 2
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
