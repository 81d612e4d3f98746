"""Scenario: the paper's section-6 signals (eq. 63, 64), validation and TOML loading."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fjms import model
from fjms.closed_loop import Scenario
from fjms.errors import ScenarioError
from fjms.params import Params


def test_defaults_are_the_papers_section_6():
    s = Scenario()
    assert s.steps == 150 and s.Ts == 0.01 and s.substeps == 10
    assert s.x0 == (0.0,) * 8
    assert s.disturbance == "link_rate"
    assert s.w_amplitude == pytest.approx(math.pi / 6)
    assert (s.rho_f, s.chi1, s.chi2, s.constraint_mode) == (10.0, 0.1, 1.0, "paper")


def test_disturbance_sequence_is_eq_64():
    w = Scenario().disturbance_sequence()
    assert w.shape == (150, 2)
    assert np.array_equal(w[:, 0], w[:, 1])
    # eq. (64) written out independently, sample by sample
    ref = np.zeros(150)
    for k in range(150):
        if 0 <= k <= 20:
            ref[k] = math.pi / 6 * math.sin(k * math.pi / 10)
        elif 60 <= k <= 80:
            ref[k] = -math.pi / 6 * math.sin(k * math.pi / 10)
    np.testing.assert_allclose(w[:, 0], ref, rtol=0, atol=1e-15)
    assert w[5, 0] == pytest.approx(math.pi / 6)  # sin(π/2)
    assert w[75, 0] == pytest.approx(math.pi / 6)  # −sin(7.5π) = +1
    assert w[65, 0] == pytest.approx(-math.pi / 6)
    assert w[21, 0] == 0.0 and w[59, 0] == 0.0 and w[81, 0] == 0.0


def test_phase_shifts_the_sine_inside_the_windows_only():
    w = Scenario(w_phase=math.pi / 2).disturbance_sequence()
    assert w[0, 0] == pytest.approx(math.pi / 6)  # cos(0)
    assert w[60, 0] == pytest.approx(-math.pi / 6 * math.cos(6 * math.pi))
    assert w[30, 0] == 0.0


def test_stiffness_sequence_is_eq_63_with_non_overlapping_bounds():
    p = Params()
    k = Scenario().stiffness_sequence(p)
    assert k.shape == (150, 2)
    assert np.all(k[:30] == [800.0, 800.0])
    assert np.all(k[30:70] == [1200.0, 1200.0])
    assert np.all(k[70:] == [1600.0, 1600.0])
    k2 = Scenario(stiffness=[[0, 1.0, 0.5]]).stiffness_sequence(p.replace(k1=2000.0))
    assert np.all(k2 == [2000.0, 500.0])


def test_Bw_is_the_named_channel():
    for name in model.DISTURBANCE_CHANNELS:
        np.testing.assert_array_equal(
            Scenario(disturbance=name).Bw(Params()), model.disturbance_matrix(name, Params())
        )
    Bw = Scenario().Bw()
    expected = np.zeros((8, 2))
    expected[0, 0] = expected[2, 1] = 1.0  # link rate: dq1/dt += ω1, dq2/dt += ω2 (docs/paper_errata.md)
    np.testing.assert_array_equal(Bw, expected)


def test_lists_are_normalised_to_tuples_and_frozen():
    s = Scenario(x0=[0, 0, 0, 0, 0, 0, 0, 1], w_windows=[[1, 2, -1]], stiffness=[[0, 1, 1]])
    assert s.x0 == (0.0,) * 7 + (1.0,)
    assert s.w_windows == ((1, 2, -1.0),)
    assert s.stiffness == ((0, 1.0, 1.0),)
    hash(s)
    with pytest.raises(AttributeError):
        s.steps = 3  # type: ignore[misc]


BAD = [
    ({"stepz": 3}, "stepz"),
    ({"steps": 0}, "steps"),
    ({"steps": 1.5}, "steps"),
    ({"steps": True}, "steps"),
    ({"steps": "150"}, "steps"),
    ({"Ts": 0.0}, "Ts"),
    ({"Ts": -0.01}, "Ts"),
    ({"Ts": math.inf}, "Ts"),
    ({"Ts": math.nan}, "Ts"),
    ({"Ts": "0.01"}, "Ts"),
    ({"substeps": 0}, "substeps"),
    ({"substeps": 2.0}, "substeps"),
    ({"x0": [0.0] * 7}, "x0"),
    ({"x0": [0.0] * 7 + [math.nan]}, "x0"),
    ({"x0": "00000000"}, "x0"),
    ({"x0": 0.0}, "x0"),
    ({"disturbance": "wind"}, "disturbance"),
    ({"disturbance": 3}, "disturbance"),
    ({"w_amplitude": -1.0}, "w_amplitude"),
    ({"w_amplitude": math.inf}, "w_amplitude"),
    ({"w_phase": math.nan}, "w_phase"),
    ({"w_windows": [[0, 150, 1.0]]}, "w_windows"),
    ({"w_windows": [[-1, 10, 1.0]]}, "w_windows"),
    ({"w_windows": [[10, 5, 1.0]]}, "w_windows"),
    ({"w_windows": [[0, 10, 1.0], [10, 20, 1.0]]}, "w_windows"),
    ({"w_windows": [[0, 10]]}, "w_windows"),
    ({"w_windows": [[0, 10, math.nan]]}, "w_windows"),
    ({"w_windows": "0 20 1"}, "w_windows"),
    ({"stiffness": [[1, 1.0, 1.0]]}, "stiffness"),
    ({"stiffness": [[0, 1.0, 1.0], [0, 1.2, 1.2]]}, "stiffness"),
    ({"stiffness": [[0, 1.0, 1.0], [150, 1.2, 1.2]]}, "stiffness"),
    ({"stiffness": [[0, 0.0, 1.0]]}, "stiffness"),
    ({"stiffness": [[0, 1.0, -1.0]]}, "stiffness"),
    ({"stiffness": [[0, 1.0, math.inf]]}, "stiffness"),
    ({"stiffness": []}, "stiffness"),
    ({"rho_f": 0.0}, "rho_f"),
    ({"rho_f": math.inf}, "rho_f"),
    ({"chi1": -0.1}, "chi1"),
    ({"chi2": math.nan}, "chi2"),
    ({"chi1": 0.0, "chi2": 0.0}, "chi1"),
    ({"constraint_mode": "strict"}, "constraint_mode"),
    ({"constraint_mode": 1}, "constraint_mode"),
]


@pytest.mark.parametrize(("bad", "key"), BAD, ids=[f"{k}-{i}" for i, (_, k) in enumerate(BAD)])
def test_bad_values_raise_ScenarioError_naming_the_key(bad, key):
    with pytest.raises(ScenarioError, match=key):
        Scenario.from_dict(bad)


def test_windows_must_fit_a_shortened_horizon():
    # the paper's windows reach k = 80: a 50-step scenario must say which key to change
    with pytest.raises(ScenarioError, match="w_windows"):
        Scenario(steps=50)
    s = Scenario(steps=50, w_windows=[[0, 20, 1.0]], stiffness=[[0, 0.8, 0.8], [30, 1.2, 1.2]])
    assert s.disturbance_sequence().shape == (50, 2)


def test_replace_validates_and_rejects_unknown_keys():
    assert Scenario().replace(rho_f=20.0).rho_f == 20.0
    with pytest.raises(ScenarioError, match="rho"):
        Scenario().replace(rho=20.0)
    with pytest.raises(ScenarioError, match="rho_f"):
        Scenario().replace(rho_f=-1.0)


def test_from_dict_rejects_a_non_mapping():
    with pytest.raises(ScenarioError):
        Scenario.from_dict([("steps", 3)])  # type: ignore[arg-type]


def _toml(d: dict) -> str:
    """A tiny TOML writer for flat scenario dicts (independent of the code under test)."""
    lines = []
    for k, v in d.items():
        if isinstance(v, str):
            lines.append(f'{k} = "{v}"')
        elif isinstance(v, list):
            lines.append(f"{k} = {v!r}")
        else:
            lines.append(f"{k} = {v!r}")
    return "\n".join(lines) + "\n"


def test_toml_round_trip(tmp_path):
    s = Scenario(steps=40, x0=[0.01, 0, 0.02, 0, 0.01, 0, 0.02, 0], w_windows=[[0, 10, 1.0], [20, 30, -0.5]],
                 stiffness=[[0, 0.9, 1.1], [25, 1.3, 0.7]], disturbance="link_torque", w_phase=0.3,
                 constraint_mode="consistent", chi1=0.0)
    f = tmp_path / "s.toml"
    f.write_text(_toml(s.to_dict()))
    assert Scenario.from_toml(f) == s
    assert Scenario.from_dict(s.to_dict()) == s


def test_toml_partial_file_keeps_defaults(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("rho_f = 20\nconstraint_mode = 'consistent'\n")
    s = Scenario.from_toml(f)
    assert s.rho_f == 20.0 and isinstance(s.rho_f, float) and s.constraint_mode == "consistent"
    assert s.replace(rho_f=10.0, constraint_mode="paper") == Scenario()


def test_toml_errors_name_the_file_and_key(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("steps = 150\nsubsteps = 0\n")
    with pytest.raises(ScenarioError, match=r"bad\.toml.*substeps"):
        Scenario.from_toml(f)
    f.write_text("steps = = 3\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        Scenario.from_toml(f)
    with pytest.raises(ScenarioError, match="cannot read"):
        Scenario.from_toml(tmp_path / "missing.toml")
    f.write_text("[scenario]\nsteps = 3\n")
    with pytest.raises(ScenarioError, match="unknown scenario key 'scenario'"):
        Scenario.from_toml(f)


@given(
    steps=st.integers(1, 300),
    Ts=st.floats(1e-4, 1.0),
    amp=st.floats(0, 10),
    phase=st.floats(-10, 10),
    f=st.floats(0.1, 3.0),
    data=st.data(),
)
def test_signals_have_the_right_shape_and_support(steps, Ts, amp, phase, f, data):
    a = data.draw(st.integers(0, steps - 1))
    b = data.draw(st.integers(a, steps - 1))
    s = Scenario(steps=steps, Ts=Ts, w_amplitude=amp, w_phase=phase, w_windows=[[a, b, -1.0]],
                 stiffness=[[0, f, f]])
    w = s.disturbance_sequence()
    assert w.shape == (steps, 2)
    outside = np.ones(steps, bool)
    outside[a : b + 1] = False
    assert np.all(w[outside] == 0.0)
    assert np.all(np.abs(w) <= amp + 1e-12)
    assert np.all(s.stiffness_sequence() == f * 1000.0)
    assert Scenario.from_dict(s.to_dict()) == s
