"""Independent references shared by the tests (not a test module).

The paper's linearisation, eq. (11)–(12), typed in from the printed formulas with the motor rows corrected as in
``docs/paper_errata.md`` (A61 = k1/J1, A65 = −k1/J1, b6 = 1/J1, A83 = k2/J2, A87 = −k2/J2, b8 = 1/J2), and the α's of
eq. (4) computed here from the raw fields, so that no test compares fjms with fjms.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

#: Table 2, typed in (J1, J2 = rotor inertias, docs/paper_errata.md), independent of fjms.Params' defaults.
TABLE2 = SimpleNamespace(
    L1=0.5, L2=0.5, Lc1=0.25, Lc2=0.25, m1=20.0, m2=10.0, I1=5.6, I2=2.8, J1=6.183, J2=0.858,
    k1=1000.0, k2=1000.0, g=9.81,
)


def alphas(p: Any = TABLE2) -> tuple[float, float, float, float, float]:
    """(α1, …, α5) of eq. (4) from the fields of ``p`` (any object with the Table 2 attribute names)."""
    a1 = p.m1 * p.Lc1**2 + p.m2 * p.L1**2 + p.I1
    a2 = p.m2 * p.Lc2**2 + p.I2
    a3 = p.m2 * p.L1 * p.Lc2
    a4 = (p.m1 * p.Lc1 + p.m2 * p.L1) * p.g
    a5 = p.m2 * p.g * p.Lc2
    return a1, a2, a3, a4, a5


def paper_A_Bu(k1: float = 1000.0, k2: float = 1000.0, p: Any = TABLE2) -> tuple[np.ndarray, np.ndarray]:
    """A (8×8) and Bu (8×2) of eq. (11)–(12) at stiffness (k1, k2) [N·m/rad] for parameters ``p``."""
    a1, a2, a3, a4, a5 = alphas(p)
    d = a1 * a2 - a3**2
    A = np.zeros((8, 8))
    A[0, 1] = A[2, 3] = A[4, 5] = A[6, 7] = 1.0
    A[1, 0] = (a2 * a4 - a3 * a5 - k1 * a2) / d
    A[1, 2] = (-a3 * a5 + k2 * (a2 + a3)) / d
    A[1, 4] = k1 * a2 / d
    A[1, 6] = -k2 * (a2 + a3) / d
    A[3, 0] = (a1 * a5 - a3 * a4 - a2 * a4 + a3 * a5 + k1 * (a2 + a3)) / d
    A[3, 2] = ((a1 + a3) * a5 - k2 * (a1 + a2 + 2 * a3)) / d
    A[3, 4] = -k1 * (a2 + a3) / d
    A[3, 6] = k2 * (a1 + a2 + 2 * a3) / d
    A[5, 0], A[5, 4] = k1 / p.J1, -k1 / p.J1
    A[7, 2], A[7, 6] = k2 / p.J2, -k2 / p.J2
    Bu = np.zeros((8, 2))
    Bu[5, 0] = 1.0 / p.J1
    Bu[7, 1] = 1.0 / p.J2
    return A, Bu
