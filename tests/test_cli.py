"""The ``fjms`` console script: ``fjms paper`` outputs, exit codes and help."""

from __future__ import annotations

import json
import math
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import scipy.linalg

from fjms import closed_loop, model
from fjms.cli import main
from fjms.errors import SolverError

FIGS = [f"fig{n:02d}.png" for n in range(6, 13)]
PNG_SIZE = (800, 450)  # FIG_SIZE_IN (8, 4.5) in · 100 dpi

SHORT = """\
steps = 20
w_amplitude = 0.1
w_windows = [[0, 10, 1.0]]
stiffness = [[0, 0.8, 0.8], [10, 1.2, 1.2]]
"""


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from the PNG IHDR chunk (read independently of matplotlib)."""
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


def recomputed_violations(df: pd.DataFrame) -> dict[str, list[int]]:
    # section 6: u1,max = 100 N·m, u2,max = 50 N·m, q1,max = q2,max = 0.15 rad
    lim = {"u1": ("u1", 100.0), "u2": ("u2", 50.0), "q1": ("x1", 0.15), "q2": ("x3", 0.15)}
    return {name: [int(k) for k in df.loc[np.abs(df[col]) / m > 1.0, "k"]] for name, (col, m) in lim.items()}


def check_outputs(out: Path, controllers: tuple[str, ...], steps: int,
                  realtime: bool = False) -> tuple[dict, pd.DataFrame]:
    for f in ["summary.json", "trajectories.parquet", *FIGS]:
        assert (out / f).is_file() and (out / f).stat().st_size > 0, f
    for f in FIGS:
        assert png_size(out / f) == PNG_SIZE, f
        assert (out / f).stat().st_size > 10_000, f"{f} looks empty"
    summary = json.loads((out / "summary.json").read_text())
    df = pd.read_parquet(out / "trajectories.parquet")
    want = (["controller", "k", "t"] + [f"x{i}" for i in range(1, 9)] + ["u1", "u2"]
            + [f"K{i}{j}" for i in (1, 2) for j in range(1, 9)]
            + ["z2_1", "z2_2", "lambda", "rho", "sigma", "status", "verified", "fallback"])
    assert set(want) <= set(df.columns), set(want) - set(df.columns)
    assert sorted(df["controller"].unique()) == sorted(controllers)
    assert set(summary) >= {*controllers, "scenario", "versions"}
    assert summary["scenario"]["steps"] == steps
    assert summary["versions"]["numpy"] == np.__version__
    for c in controllers:
        d = df[df["controller"] == c].sort_values("k")
        assert list(d["k"]) == list(range(steps))
        np.testing.assert_allclose(d["t"], np.arange(steps) * 0.01)
        X = d[[f"x{i}" for i in range(1, 9)]].to_numpy()
        K = d[[f"K{i}{j}" for i in (1, 2) for j in range(1, 9)]].to_numpy().reshape(-1, 2, 8)
        U = d[["u1", "u2"]].to_numpy()
        np.testing.assert_allclose(U, np.einsum("kij,kj->ki", K, X), rtol=1e-12, atol=1e-12)  # u = K x
        s = summary[c]
        assert s["violations"] == recomputed_violations(d)
        np.testing.assert_allclose(s["peak_u_norm"], np.max(np.abs(U) / [100.0, 50.0], axis=0), rtol=1e-12)
        np.testing.assert_allclose(s["peak_q_norm"], np.max(np.abs(X[:, [0, 2]]) / 0.15, axis=0), rtol=1e-12)
        lam = d["lambda"].to_numpy()
        assert s["lambda"]["min"] == pytest.approx(lam.min()) and s["lambda"]["max"] == pytest.approx(lam.max())
        assert s["lambda"]["final"] == pytest.approx(lam[-1])
        assert s["sigma_steps"] == [int(k) for k in d.loc[d["sigma"] > 0, "k"]]
        assert s["fallback_steps"] == [int(k) for k in d.loc[d["fallback"], "k"]]
        for key in ("median", "p95", "max"):
            assert s["solve_time_ms"][key] is not None and s["solve_time_ms"][key] >= 0
        assert isinstance(s["final_state_norm"], float) and s["diverged_at"] == -1
        # step wall times and deadline misses (a run that is not paced misses nothing)
        ct = d["compute_time"].to_numpy()
        assert np.all(np.isfinite(ct)) and np.all(ct > 0)
        assert s["compute_time_ms"]["max"] == pytest.approx(1e3 * ct.max())
        assert s["realtime"] is realtime and summary["arguments"]["realtime"] is realtime
        assert s["deadline_missed_steps"] == [int(k) for k in d.loc[~d["deadline_met"], "k"]]
        assert s["deadline_misses"] == len(s["deadline_missed_steps"])
        if not realtime:
            assert s["deadline_misses"] == 0 and s["deadline_s"] is None
        assert s["truncated_steps"] == [int(k) for k in d.loc[d["truncated"], "k"]]
        assert s["n_truncated"] == len(s["truncated_steps"]) and s["n_fallback"] == len(s["fallback_steps"])
    return summary, df


def test_paper_short_scenario_writes_every_file(tmp_path, capsys):
    """Both real controllers on a 20-sample scenario: every output file, consistent with each other."""
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    out = tmp_path / "out"
    assert main(["paper", "--out", str(out), "--scenario", str(f), "--quiet"]) == 0
    cap = capsys.readouterr()
    assert cap.out == "" and cap.err == ""  # --quiet: no table, no progress bar
    summary, df = check_outputs(out, ("rchc", "rcmhhc"), 20)
    rchc = df[df["controller"] == "rchc"]
    assert (rchc[[c for c in df.columns if c.startswith("K")]].nunique() == 1).all()  # one fixed gain
    assert summary["rchc"]["solver_failures"] == [] and summary["rcmhhc"]["diverged_at"] == -1
    # the default backend is the Rust interior-point solver, and summary.json says so
    assert summary["arguments"]["backend"] == "ipm"
    for name in ("rchc", "rcmhhc"):
        assert summary[name]["backend"] == "ipm" and summary[name]["solvers_used"] == ["ipm"]


def test_paper_backend_option(tmp_path, capsys):
    """--backend cvxpy runs the reference path (recorded); an unknown backend exits 2 before any work."""
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    out = tmp_path / "ref"
    assert main(["paper", "--out", str(out), "--scenario", str(f), "--controller", "rchc", "--backend", "cvxpy",
                 "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["arguments"]["backend"] == "cvxpy" and summary["rchc"]["solvers_used"] == ["clarabel"]
    bad = tmp_path / "bad"
    assert main(["paper", "--out", str(bad), "--backend", "bogus", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "--backend" in err and "bogus" in err and "ipm" in err
    assert not bad.exists()


# ------------------------------------------------------------------------ cheap controllers (no SDP solves)
@dataclass(frozen=True)
class Rec:
    lam: float = 1.0
    rho: float = 10.0
    sigma: float = 0.0
    solver: str = "lqr"
    status: str = "optimal"
    iterations: int = 0
    solve_time: float = 2e-3
    min_eig: float = 0.0
    verified: bool = True
    fallback: bool = False
    certified: bool = True
    ellipsoid: float = 0.0


def _lqr(r: float) -> np.ndarray:
    m = model.lft_model()
    M = np.zeros((10, 10))
    M[:8, :8], M[:8, 8:] = m.A, m.Bu
    E = scipy.linalg.expm(M * 0.01)
    Ad, Bd = E[:8, :8], E[:8, 8:]
    Q, R = np.diag([1e4, 1, 1e4, 1, 1e2, 1, 1e2, 1]), np.diag([r, r])
    P = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R)
    return -np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)


class Fixed:
    def __init__(self, K, fail_at=None, nan_at=None, sleep_at=()):
        self.K, self.fail_at, self.nan_at, self.k = K, fail_at, nan_at, 0
        self.sleep_at = set(sleep_at)

    def reset(self, x0):
        self.k = 0

    def step(self, x):
        k, self.k = self.k, self.k + 1
        if k == self.fail_at:
            raise SolverError("no verified solution and no certified fallback")
        if k in self.sleep_at:
            time.sleep(0.1)  # ten periods of Ts = 0.01 s
        K = self.K.copy()
        if k == self.nan_at:
            K[0, 0] = math.nan
        return K, Rec(lam=1.0 + 0.1 * k, sigma=0.3 if 5 <= k < 9 else 0.0, fallback=k == 7,
                      status="fallback" if k == 7 else "optimal")


@pytest.fixture
def cheap(monkeypatch):
    """Replace the SDP controllers by fixed LQR gains; `behaviour` tunes failures per controller."""
    behaviour: dict[str, dict] = {"rchc": {}, "rcmhhc": {}}
    gains = {"rchc": _lqr(1e-2), "rcmhhc": _lqr(1e-1)}

    def build(name, scenario, **kw):
        return Fixed(gains[name], **behaviour[name])

    monkeypatch.setattr(closed_loop, "build_controller", build)
    return behaviour


def test_paper_table_progress_and_parquet_with_cheap_controllers(tmp_path, capsys, cheap):
    out = tmp_path / "o"
    assert main(["paper", "--out", str(out)]) == 0
    cap = capsys.readouterr()
    assert "peak |u1|/u1max" in cap.out and "rchc" in cap.out and "rcmhhc" in cap.out
    assert "RCMHHC" in cap.err  # the progress bar (stderr)
    summary, df = check_outputs(out, ("rchc", "rcmhhc"), 150)
    assert summary["rcmhhc"]["sigma_steps"] == [5, 6, 7, 8]
    assert summary["rcmhhc"]["fallback_steps"] == [7]
    assert summary["rcmhhc"]["solver_failures"] == [7]
    assert summary["scenario"] == closed_loop.Scenario().to_dict()
    assert summary["arguments"]["controller"] == "both"
    json.dumps(summary, allow_nan=False)


def test_paper_realtime_reports_misses_with_cheap_controllers(tmp_path, capsys, cheap):
    """--realtime paces the loops: a step that sleeps ten periods is a miss, in summary.json, the parquet and
    the table; the controllers without a deadline attribute run as they are."""
    cheap["rcmhhc"]["sleep_at"] = {3, 11}
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    out = tmp_path / "o"
    assert main(["paper", "--out", str(out), "--scenario", str(f), "--realtime"]) == 0
    table = capsys.readouterr().out
    summary, df = check_outputs(out, ("rchc", "rcmhhc"), 20, realtime=True)
    s = summary["rcmhhc"]
    assert {3, 11} <= set(s["deadline_missed_steps"])  # an instant step may miss too on a starved machine
    assert s["compute_time_ms"]["max"] >= 100.0 and s["deadline_s"] is None  # Fixed has no deadline attribute
    assert summary["rchc"]["realtime"] is True
    assert "deadline [ms] / misses" in table and f"- / {s['deadline_misses']}" in table
    assert "step ms median/p95/max" in table and "truncated / fallback" in table


def test_paper_without_realtime_says_not_paced(tmp_path, capsys, cheap):
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", str(f), "--controller", "rchc"]) == 0
    assert "- (not paced)" in capsys.readouterr().out
    check_outputs(tmp_path / "o", ("rchc",), 20)


def test_paper_realtime_short_scenario_with_the_real_controllers(tmp_path):
    """The RCMHHC through run_realtime: its deadline is 0.8·Ts for the run, every new field is written."""
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    out = tmp_path / "rt"
    assert main(["paper", "--out", str(out), "--scenario", str(f), "--controller", "rcmhhc", "--realtime",
                 "--quiet"]) == 0
    summary, df = check_outputs(out, ("rcmhhc",), 20, realtime=True)
    s = summary["rcmhhc"]
    assert s["deadline_s"] == pytest.approx(0.008) and s["max_sample_lag_ms"] >= 0
    assert summary["arguments"]["deadline_margin"] is None
    assert summary["arguments"]["feasible_start"] is True and summary["arguments"]["wait"] == "spin"


def test_paper_deadline_margin_reaches_the_controller(tmp_path, monkeypatch):
    """--deadline-margin M (with --realtime) is RCMHHC's deadline_margin, recorded in summary.json; without
    --realtime or outside [0, 1e-3) it is a usage error (exit 2) naming the option."""
    from fjms import closed_loop

    seen = []
    real = closed_loop.build_controller

    def spy(name, scenario=None, **kw):
        c = real(name, scenario, **kw)
        seen.append((name, getattr(c, "deadline_margin", None), getattr(c, "feasible_start", None)))
        return c

    monkeypatch.setattr(closed_loop, "build_controller", spy)
    f = tmp_path / "short.toml"
    f.write_text(SHORT)
    out = tmp_path / "rt"
    assert main(["paper", "--out", str(out), "--scenario", str(f), "--controller", "rcmhhc", "--realtime",
                 "--deadline-margin", "0", "--no-feasible-start", "--wait", "sleep", "--quiet"]) == 0
    assert seen == [("rcmhhc", 0.0, False)]
    summary, _ = check_outputs(out, ("rcmhhc",), 20, realtime=True)
    assert summary["arguments"]["deadline_margin"] == 0.0
    assert summary["arguments"]["feasible_start"] is False and summary["arguments"]["wait"] == "sleep"


@pytest.mark.parametrize("extra, needle", [(["--deadline-margin", "1e-7"], "--realtime"),
                                           (["--no-feasible-start"], "--no-feasible-start applies only with --realtime"),
                                           (["--wait", "sleep"], "--wait applies only with --realtime"),
                                           (["--realtime", "--deadline-margin", "0.5"], "--deadline-margin must be < 0.001"),
                                           (["--realtime", "--deadline-margin=-1e-7"], "--deadline-margin must be finite and >= 0"),
                                           (["--realtime", "--deadline-margin", "nan"], "--deadline-margin must be finite")])
def test_paper_bad_deadline_margin_exits_2(tmp_path, capsys, extra, needle):
    assert main(["paper", "--out", str(tmp_path / "o"), "--quiet", *extra]) == 2
    assert needle in capsys.readouterr().err


def test_single_controller_and_constraint_mode(tmp_path, cheap):
    out = tmp_path / "o"
    assert main(["paper", "--out", str(out), "--controller", "rcmhhc", "--constraint-mode", "consistent",
                 "--quiet"]) == 0
    summary, _ = check_outputs(out, ("rcmhhc",), 150)
    assert "rchc" not in summary
    assert summary["scenario"]["constraint_mode"] == "consistent"


def test_broken_scenario_file_exits_2_naming_the_key(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("steps = 150\nrho_f = -3\n")
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", str(f), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "rho_f" in err and "> 0" in err
    assert not (tmp_path / "o" / "summary.json").exists()
    f.write_text("stepz = 10\n")
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", str(f)]) == 2
    assert "stepz" in capsys.readouterr().err
    f.write_text("steps = [\n")
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", str(f)]) == 2
    assert "TOML" in capsys.readouterr().err
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", str(tmp_path / "nope.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err


def test_scenario_the_model_rejects_exits_2(tmp_path, capsys):
    """Valid Scenario values that the model or the signals reject are a bad scenario (2), not a failed run (3);
    nothing is solved or written."""
    f = tmp_path / "s.toml"
    for text, word in (("Ts = 1e6\n", "Ts"), ("stiffness = [[0, 1e308, 1.0]]\n", "stiffness")):
        f.write_text(text)
        assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", str(f), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert word in err and "error" in err
        assert not (tmp_path / "o" / "summary.json").exists()


@pytest.mark.parametrize(
    "argv",
    [[], ["paper"], ["paper", "--out", "x", "--controller", "lqr"], ["paper", "--out", "x", "--constraint-mode", "x"],
     ["nonsense"]],
)
def test_bad_arguments_exit_2(argv, capsys):
    assert main(argv) == 2
    assert "usage" in capsys.readouterr().err


def test_solver_failure_exits_3_with_reason(tmp_path, capsys, cheap):
    cheap["rcmhhc"]["fail_at"] = 4
    assert main(["paper", "--out", str(tmp_path / "o"), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "RCMHHC" in err and "no certified fallback" in err and "k=4" in err


def test_divergence_exits_3_but_writes_the_outputs(tmp_path, capsys, cheap):
    cheap["rchc"]["nan_at"] = 9
    out = tmp_path / "o"
    assert main(["paper", "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "RCHC" in err and "diverged at k=9" in err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["rchc"]["diverged_at"] == 9 and summary["rcmhhc"]["diverged_at"] == -1
    for f in FIGS:
        assert png_size(out / f) == PNG_SIZE


def test_help_documents_the_paper_command(capsys):
    assert main(["--help"]) == 0
    top = capsys.readouterr().out
    for word in ("paper", "campaign", "report", "worst-case", "Exit codes"):
        assert word in top
    assert main(["paper", "--help"]) == 0
    text = capsys.readouterr().out
    for word in ("--out", "--controller", "--constraint-mode", "--scenario", "--quiet", "summary.json",
                 "trajectories.parquet", "fig06.png", "w_windows", "stiffness", "x0", "Exit codes", "0 done",
                 "2 bad arguments", "3 the run failed", "--realtime", "deadline miss"):
        assert word in text, word


def test_python_dash_m_fjms_runs_the_same_cli():
    r = subprocess.run([sys.executable, "-m", "fjms", "paper", "--help"], capture_output=True, text=True,
                       timeout=120)
    assert r.returncode == 0 and "trajectories.parquet" in r.stdout
    r = subprocess.run([sys.executable, "-m", "fjms", "paper"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--out" in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["paper", "consistent"])
def test_full_paper_run_both_controllers(tmp_path, mode):
    out = tmp_path / mode
    assert main(["paper", "--out", str(out), "--constraint-mode", mode, "--quiet"]) == 0
    summary, df = check_outputs(out, ("rchc", "rcmhhc"), 150)
    assert summary["scenario"]["constraint_mode"] == mode
    assert len(df) == 300


def test_unusable_paths_exit_2(tmp_path, capsys):
    """An --out that is a file or holds a NUL byte, a scenario file that is not UTF-8 or a path with a NUL byte:
    exit 2 with a message, never a traceback."""
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["paper", "--out", str(f), "--quiet"]) == 2
    assert "cannot create output directory" in capsys.readouterr().err
    assert main(["paper", "--out", str(tmp_path / "a\x00b"), "--quiet"]) == 2
    assert "output directory" in capsys.readouterr().err
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"steps = 10 # \xe9\n")
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", str(bad), "--quiet"]) == 2
    assert "scenario file" in capsys.readouterr().err
    assert main(["paper", "--out", str(tmp_path / "o"), "--scenario", "a\x00b.toml", "--quiet"]) == 2
    assert "cannot read scenario file" in capsys.readouterr().err


def test_an_output_that_cannot_be_written_exits_3(tmp_path, capsys, cheap):
    out = tmp_path / "o"
    (out / "fig09.png").mkdir(parents=True)  # a directory where a figure goes: not writable, even as root
    assert main(["paper", "--out", str(out), "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "cannot write the outputs" in err and "Traceback" not in err
