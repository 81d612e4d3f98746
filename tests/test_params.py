"""fjms.Params: Table 2 defaults, immutability, validation rules and the alphas of eq. (4).

References are the paper's Table 2 (with the J1/J2 reading of docs/paper_errata.md) and the
printed formulas of eq. (4), typed in here independently of the package.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

import fjms
from fjms.errors import FjmsError, ParameterError

# Table 2 of the paper; the row "6.183, 0.858 kg m^2" is J1, J2 (docs/paper_errata.md), I1, I2 = 5.6, 2.8.
TABLE2 = {
    "L1": 0.5,
    "L2": 0.5,
    "Lc1": 0.25,
    "Lc2": 0.25,
    "m1": 20.0,
    "m2": 10.0,
    "I1": 5.6,
    "I2": 2.8,
    "J1": 6.183,
    "J2": 0.858,
    "k1": 1000.0,
    "k2": 1000.0,
    "g": 9.81,
}

POSITIVE_FIELDS = ["L1", "L2", "Lc1", "Lc2", "m1", "m2", "I1", "I2", "J1", "J2", "k1", "k2"]
NOT_POSITIVE = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, -1e-300]


def names_field(message: str, name: str) -> bool:
    """True when ``name`` appears in ``message`` as a separate word (``L1`` is not found in ``Lc1``)."""
    return re.search(rf"(?<![A-Za-z0-9_]){re.escape(name)}(?![A-Za-z0-9_])", message) is not None


def alphas_eq4(p: dict[str, float]) -> tuple[float, float, float, float, float]:
    """alpha_1..alpha_5 exactly as printed below eq. (4)."""
    a1 = p["m1"] * p["Lc1"] ** 2 + p["m2"] * p["L1"] ** 2 + p["I1"]
    a2 = p["m2"] * p["Lc2"] ** 2 + p["I2"]
    a3 = p["m2"] * p["L1"] * p["Lc2"]
    a4 = (p["m1"] * p["Lc1"] + p["m2"] * p["L1"]) * p["g"]
    a5 = p["m2"] * p["g"] * p["Lc2"]
    return a1, a2, a3, a4, a5


def test_defaults_are_table2() -> None:
    p = fjms.Params()
    fields = [f.name for f in dataclasses.fields(p)]
    assert fields == list(TABLE2), "field names/order differ from the issue's list"
    for name, value in TABLE2.items():
        assert getattr(p, name) == value, name
        assert type(getattr(p, name)) is float, name
    assert p.as_dict() == TABLE2


def test_frozen() -> None:
    p = fjms.Params()
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.m1 = 1.0  # type: ignore[misc]
    assert p.m1 == 20.0


def test_overrides_and_replace() -> None:
    p = fjms.Params(m1=12.5, k2=800)
    assert p.m1 == 12.5 and p.k2 == 800.0 and p.m2 == 10.0
    q = p.replace(J1=2.0)
    assert q.J1 == 2.0 and q.m1 == 12.5 and p.J1 == 6.183
    assert q == fjms.Params(m1=12.5, k2=800.0, J1=2.0)


@pytest.mark.parametrize("name", POSITIVE_FIELDS)
@pytest.mark.parametrize("bad", NOT_POSITIVE, ids=repr)
def test_positive_fields_reject(name: str, bad: float) -> None:
    with pytest.raises(ParameterError) as info:
        fjms.Params(**{name: bad})
    assert isinstance(info.value, ValueError)
    assert isinstance(info.value, FjmsError)
    assert names_field(str(info.value), name), str(info.value)


@pytest.mark.parametrize("name", POSITIVE_FIELDS)
def test_replace_validates_again(name: str) -> None:
    with pytest.raises(ParameterError) as info:
        fjms.Params().replace(**{name: -2.0})
    assert names_field(str(info.value), name), str(info.value)


@pytest.mark.parametrize("i", [1, 2])
def test_lc_not_beyond_l(i: int) -> None:
    lc, l_ = f"Lc{i}", f"L{i}"
    # Lc = L is admissible (0 < Lc <= L) ...
    p = fjms.Params(**{lc: 0.5, l_: 0.5})
    assert getattr(p, lc) == 0.5
    # ... Lc > L is not, however it comes about (longer Lc or shorter L).
    for kw in ({lc: 0.5 + 1e-12}, {lc: 0.7}, {l_: 0.2}, {l_: 0.25 * (1 - 1e-15)}):
        with pytest.raises(ParameterError) as info:
            fjms.Params(**kw)
        assert names_field(str(info.value), lc), (kw, str(info.value))


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, -1e-300, -9.81], ids=repr)
def test_g_rejects(bad: float) -> None:
    with pytest.raises(ParameterError) as info:
        fjms.Params(g=bad)
    assert names_field(str(info.value), "g"), str(info.value)


def test_g_zero_accepted() -> None:
    p = fjms.Params(g=0.0)
    assert p.g == 0.0
    a = p.alphas
    assert a[3] == 0.0 and a[4] == 0.0


@pytest.mark.parametrize("bad", ["abc", None, [1.0], object()], ids=repr)
def test_non_numbers_rejected(bad: object) -> None:
    with pytest.raises(ParameterError) as info:
        fjms.Params(m1=bad)  # type: ignore[arg-type]
    assert names_field(str(info.value), "m1"), str(info.value)


def test_alphas_default_values() -> None:
    # Numbers worked out by hand from Table 2:
    # a1 = 20*0.0625 + 10*0.25 + 5.6 = 9.35, a2 = 10*0.0625 + 2.8 = 3.425, a3 = 10*0.5*0.25 = 1.25,
    # a4 = (20*0.25 + 10*0.5)*9.81 = 98.1, a5 = 10*9.81*0.25 = 24.525.
    expected = (9.35, 3.425, 1.25, 98.1, 24.525)
    got = fjms.Params().alphas
    assert len(got) == 5
    np.testing.assert_allclose(got, expected, rtol=1e-15, atol=0)


def test_alphas_random_params() -> None:
    rng = np.random.default_rng(20231111)
    for _ in range(50):
        p = {name: float(rng.uniform(0.1, 50.0)) for name in TABLE2}
        p["Lc1"] = float(p["L1"] * rng.uniform(0.01, 1.0))
        p["Lc2"] = float(p["L2"] * rng.uniform(0.01, 1.0))
        got = fjms.Params(**p).alphas
        np.testing.assert_allclose(got, alphas_eq4(p), rtol=1e-14, atol=0)


def test_integer_too_large_for_float_rejected() -> None:
    with pytest.raises(ParameterError) as info:
        fjms.Params(m1=10**400)
    assert names_field(str(info.value), "m1"), str(info.value)
