"""numpy cone algebra shared by the conic tests (tests/test_conic.py, tests/test_conic_endgame.py):
Clarabel's triangle vectors (upper triangle by columns, off-diagonal × √2), blocks of a cone vector,
random orthogonal matrices. Independent of the solver it is used to check."""

from __future__ import annotations

import math

import numpy as np

SQRT2 = math.sqrt(2.0)


def svec(M: np.ndarray) -> np.ndarray:
    """Clarabel's triangle vector of the symmetric ``M``."""
    k = M.shape[0]
    W = M * SQRT2
    W[np.diag_indices(k)] = np.diag(M)
    return W[np.tril_indices(k)]


def smat(v: np.ndarray, k: int) -> np.ndarray:
    """Inverse of :func:`svec`."""
    L = np.zeros((k, k))
    L[np.tril_indices(k)] = v
    M = (L + L.T) / SQRT2
    M[np.diag_indices(k)] = np.diag(L)
    return M


def cone_rows(cones) -> int:
    return sum(n if kind == "l" else n * (n + 1) // 2 for kind, n in cones)


def blocks(v: np.ndarray, cones):
    """``(kind, order, block)`` per cone; PSD blocks as symmetric matrices."""
    o = 0
    for kind, n in cones:
        d = n if kind == "l" else n * (n + 1) // 2
        yield kind, n, (np.asarray(v[o:o + d]) if kind == "l" else smat(v[o:o + d], n))
        o += d


def rand_orth(rng: np.random.Generator, k: int) -> np.ndarray:
    Q, R = np.linalg.qr(rng.standard_normal((k, k)))
    return Q * np.sign(np.diag(R))


def ninf(v) -> float:
    return float(np.max(np.abs(v))) if np.size(v) else 0.0


def cone_min(v: np.ndarray, cones) -> float:
    """Smallest orthant entry / PSD eigenvalue of ``v`` (>= 0 iff ``v ∈ K``; K is self-dual)."""
    lo = math.inf
    for kind, _, blk in blocks(v, cones):
        lo = min(lo, float(np.min(blk)) if kind == "l" else float(np.linalg.eigvalsh(blk)[0]))
    return lo


def cone_violation(v: np.ndarray, cones) -> float:
    """``max(0, −min)`` over the orthant entries and the PSD blocks' smallest eigenvalues."""
    return max(0.0, -cone_min(v, cones))


def interior_point(rng: np.random.Generator, cones) -> np.ndarray:
    """A random point of ``int K``."""
    parts = []
    for kind, n in cones:
        if kind == "l":
            parts.append(rng.uniform(0.5, 2.0, n))
        else:
            U = rand_orth(rng, n)
            parts.append(svec(U @ np.diag(rng.uniform(0.5, 2.0, n)) @ U.T))
    return np.concatenate(parts)
