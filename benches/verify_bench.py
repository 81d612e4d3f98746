"""Cost of the per-step work around the solver: ``lmi.verify`` (Rust and numpy), the parameter → conic-data map,
the check of a kept infeasibility certificate (Rust and numpy), and the whole non-solver part of an RCMHHC step.

Problems: the accepted per-step answers of RCMHHC (backend ``clarabel_direct``) along the first
``--steps`` samples of the paper scenario (x(0) = 0, ω of eq. 64 on the link-rate channel,
stiffness 0.8·k̄ then 1.2·k̄ from k = 30), closed on the Rust plant. For each step the bench
times, in this one process and on one core (CPU time, ``time.process_time``):

* ``lmi.verify`` with the Rust engine (the default, rust/src/verify) against the numpy engine
  (``engine="numpy"``, the reference) and against ``lmi._verify_loop.verify_loop`` (the
  straightforward one-matrix-at-a-time version), and checks that all three decide alike;
* ``CompiledSDP.conic_data`` (one sparse product per part on the fixed pattern) against
  ``CompiledSDP.conic_data_apply`` (cvxpy's ``apply_parameters``), and checks they are equal.

Then the kept infeasibility certificates: every one the ``ipm`` backend re-tries on a new step's data along the
committed states of the paper run (benches/data/sdp_states.csv, as benches/sdp_bench.py replays them), each timed
as that attempt costs it: ``lmi.certificate.check_projected_certificate`` with a fresh factorisation of AᵀA
(A changes every step), its projection onto the null space of Aᵀ and the check, on the Rust engine (the default,
rust/src/verify/certificate.rs) against the numpy engine (``engine="numpy"``: dense A, ``scipy.linalg.cho_factor``,
two passes, ``eigvalsh``; what the backend did before), and both with the factorisation kept; the engines must
decide alike.

Then the non-solver part of a step: the committed states of the paper run
(benches/data/sdp_states.csv, as benches/sdp_bench.py replays them) through ``RCMHHC`` with the
default ``ipm`` backend, warm; per step the CPU time of ``step`` minus that of the interior-point
solves in it (``fjms.conic.ConicSolver.solve_data``), with ``lmi.verify`` on the numpy engine
("before") and on the Rust engine ("after"), alternated ``--rounds`` times in this one process.

Usage::

    python3 benches/verify_bench.py              # 40 steps, 200 repeats per step and variant
    python3 benches/verify_bench.py --steps 10 --repeats 50
    python3 benches/verify_bench.py --only certificates   # the certificate part alone
"""

from __future__ import annotations

import os

# one core: a multi-threaded BLAS on the shared 2-core machine costs 10-50x on these small matrices
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import functools  # noqa: E402
import importlib.util  # noqa: E402
import subprocess  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from fjms import conic, controllers, lmi, plant  # noqa: E402
from fjms.lmi import certificate as lmi_certificate  # noqa: E402
from fjms.lmi import solve as lmi_solve  # noqa: E402
from fjms.lmi.warm import WarmState  # noqa: E402
from fjms.closed_loop import Scenario  # noqa: E402
from fjms.lmi._verify_loop import verify_loop  # noqa: E402
from fjms.model import lft_model  # noqa: E402
from fjms.params import Params  # noqa: E402


def collect(steps: int) -> tuple[object, list[dict]]:
    """(dmodel, per-step problems): the accepted answer of each step with the data it was verified on."""
    params = Params()
    scen = Scenario()  # the paper scenario; only its first `steps` samples are run
    steps = min(steps, scen.steps)
    dm = lft_model(params=params, disturbance=scen.disturbance).discretize(scen.Ts)
    ctrl = controllers.RCMHHC(dm, rho_f=scen.rho_f, backend="clarabel_direct")
    w, ks, Bw = scen.disturbance_sequence(), scen.stiffness_sequence(params), scen.Bw(params)
    x = np.zeros(8)
    ctrl.reset(x)
    out = []
    for k in range(steps):
        ck = None if ctrl.H_prev is None else max(float(x @ ctrl.H_prev @ x) + ctrl.h0 - ctrl.h_prev, 0.0)
        nh = len(ctrl.history)
        K, rec = ctrl.step(x)
        sols = [s for s in ctrl.history[nh:] if s.accepted]
        if sols and not rec.fallback:
            sol = sols[-1]
            rb = ctrl.rho_f * (1.0 + rec.sigma)
            data = {"x": x.copy(), "rho_bound": rb, "inv_rho54": 1.0 / ctrl.rho_f, "chi1": ctrl.chi1,
                    "chi2": ctrl.chi2, **({"ck": ck} if ck is not None else {})}
            values = {"N": sol.N, "R": sol.R, "lam2": sol.lam2, "tc": sol.tc, "rho": sol.rho, "K": sol.K}
            out.append({"values": values, "data": data, "with_56": ck is not None, "sigma": rec.sigma,
                        "coords": sol.coordinates})
        x = plant.rk4_step(x, K @ x, w[k], params=params, k=ks[k], Bw=Bw)
    return dm, out


def cpu_per_call(fn, repeats: int) -> float:
    fn()
    t0 = time.process_time()
    for _ in range(repeats):
        fn()
    return (time.process_time() - t0) / repeats


def _sdp_bench():
    spec = importlib.util.spec_from_file_location("_sdp_bench", Path(__file__).resolve().parent / "sdp_bench.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def non_solver_times(steps: int, engine: str) -> tuple[np.ndarray, np.ndarray]:
    """(CPU time of each step, of its non-solver part) [s] over the first ``steps`` committed
    states of the paper run, ipm backend (warm), ``lmi.verify`` on ``engine``."""
    sb = _sdp_bench()
    xs = sb.load_states()["paper"][:steps]
    ctrl = sb.controller(sb.scenarios()["paper"], "ipm")
    solver: list[float] = []
    orig_solve, orig_verify = conic.ConicSolver.solve_data, lmi_solve.verify

    def solve_data(self, *a, **kw):
        t0 = time.process_time()
        try:
            return orig_solve(self, *a, **kw)
        finally:
            solver.append(time.process_time() - t0)

    conic.ConicSolver.solve_data = solve_data
    lmi_solve.verify = functools.partial(lmi.verify, engine=engine)
    try:
        ctrl.reset(xs[0])
        step, non = [], []
        for x in xs:
            n0 = len(solver)
            t0 = time.process_time()
            ctrl.step(x)
            dt = time.process_time() - t0
            step.append(dt)
            non.append(dt - sum(solver[n0:]))
    finally:
        conic.ConicSolver.solve_data, lmi_solve.verify = orig_solve, orig_verify
    return np.array(step), np.array(non)


def kept_certificates(steps: int) -> list[tuple]:
    """(z, A, b, cones) of every kept certificate the ipm backend re-tries on new data along the first
    ``steps`` committed states of the paper run (the data as the backend had it at that attempt)."""
    sb = _sdp_bench()
    xs = sb.load_states()["paper"][:steps]
    ctrl = sb.controller(sb.scenarios()["paper"], "ipm")
    out: list[tuple] = []
    orig = WarmState.certificate

    def certificate(self, sdp):
        z = orig(self, sdp)
        if z is not None:
            cd = lmi.compiled(sdp).conic_data()
            out.append((np.array(z), cd.A.copy(), np.array(cd.b), list(cd.cones)))
        return z

    WarmState.certificate = certificate
    try:
        ctrl.reset(xs[0])
        for x in xs:
            ctrl.step(x)
    finally:
        WarmState.certificate = orig
    return out


def certificate_times(steps: int, repeats: int) -> None:
    """Per kept certificate: CPU time of its projection + check on each engine, fresh and with a kept
    factorisation; prints medians and the median per-certificate ratio Rust / numpy."""
    chk = lmi_certificate.check_projected_certificate
    certs = kept_certificates(steps)
    if not certs:
        print("no kept certificate re-tried along the run")
        return
    t: dict[str, list[float]] = {k: [] for k in ("numpy", "rust", "numpy kept", "rust kept")}
    passed = 0
    for z, A, b, cones in certs:
        a, r = chk(A, b, z, cones, engine="numpy"), chk(A, b, z, cones)
        if (a.passed, a.reason) != (r.passed, r.reason):
            raise SystemExit(f"the certificate checks disagree: {a.describe()} vs {r.describe()}")
        passed += r.passed
        gn, gr = lmi_certificate.certificate_gram(A, engine="numpy"), lmi_certificate.certificate_gram(A)
        t["numpy"].append(cpu_per_call(lambda: chk(A, b, z, cones, engine="numpy"), repeats))
        t["rust"].append(cpu_per_call(lambda: chk(A, b, z, cones), repeats))
        t["numpy kept"].append(cpu_per_call(lambda: chk(A, b, z, cones, gn, engine="numpy"), repeats))
        t["rust kept"].append(cpu_per_call(lambda: chk(A, b, z, cones, gr), repeats))
    m, n = certs[0][1].shape
    print(f"kept certificates re-tried: {len(certs)} along {steps} samples ({passed} pass after the projection), "
          f"A {m}x{n}, {certs[0][1].nnz} entries")
    ms = lambda v: 1e3 * float(np.median(v))  # noqa: E731
    for fresh, kept in (("numpy", "numpy kept"), ("rust", "rust kept")):
        print(f"  {fresh:5s} engine: factor + project + check median {ms(t[fresh]):.3f} ms, "
              f"p95 {1e3 * np.percentile(t[fresh], 95):.3f} ms; with the factor kept {ms(t[kept]):.3f} ms")
    ratio = lambda k: float(np.median(np.array(t[k]) / np.array(t[k.replace('rust', 'numpy')])))  # noqa: E731
    print(f"  Rust / numpy: {ratio('rust'):.3f} fresh, {ratio('rust kept'):.3f} with the factor kept")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=40, help="closed-loop samples of the paper scenario (default 40)")
    ap.add_argument("--repeats", type=int, default=200, help="timed calls per step and variant (default 200)")
    ap.add_argument("--rounds", type=int, default=3, help="alternated before/after runs of the step loop (default 3)")
    ap.add_argument("--only", choices=("certificates",), help="run only this part")
    args = ap.parse_args()
    print("load before:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    if args.only == "certificates":
        certificate_times(args.steps, args.repeats)
        print("load after:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
        return
    dm, probs = collect(args.steps)
    print(f"{len(probs)} accepted per-step answers of {args.steps} samples")
    t_rust, t_fast, t_loop, t_map, t_apply = [], [], [], [], []
    for p in probs:
        kw = dict(kind="rcmhhc", form="reduced", with_56=p["with_56"], data=p["data"])
        r = lmi.verify(dm, p["values"], engine="rust", **kw)
        a, b = lmi.verify(dm, p["values"], engine="numpy", **kw), verify_loop(dm, p["values"], **kw)
        if a.passed != b.passed or a.reasons != b.reasons or r.passed != a.passed:
            raise SystemExit(f"the verifications disagree: {r.reasons} vs {a.reasons} vs {b.reasons}")
        t_rust.append(cpu_per_call(lambda: lmi.verify(dm, p["values"], engine="rust", **kw), args.repeats))
        t_fast.append(cpu_per_call(lambda: lmi.verify(dm, p["values"], engine="numpy", **kw), args.repeats))
        t_loop.append(cpu_per_call(lambda: verify_loop(dm, p["values"], **kw), args.repeats))
        # the conic data of this step's problem in the coordinates it was solved in
        sdp = lmi.get_sdp("rcmhhc", "reduced", p["with_56"])
        lmi.solve_rcmhhc(dm, p["data"]["x"], sigma=p["sigma"], ck=p["data"].get("ck"), coords=p["coords"],
                         backend="clarabel_direct", max_stages=1)
        comp = lmi.compiled(sdp)
        f, r = comp.conic_data(), comp.conic_data_apply()
        if not (np.array_equal(f.A.data, r.A.data) and np.array_equal(f.A.indices, r.A.indices)
                and np.array_equal(f.b, r.b) and np.array_equal(f.q, r.q)):
            raise SystemExit("conic_data and apply_parameters disagree")
        t_map.append(cpu_per_call(comp.conic_data, args.repeats))
        t_apply.append(cpu_per_call(comp.conic_data_apply, args.repeats))
    ms = lambda t: 1e3 * float(np.median(t))  # noqa: E731
    p95 = lambda t: 1e3 * float(np.percentile(t, 95))  # noqa: E731
    print(f"verify, Rust engine      median {ms(t_rust):.3f} ms, p95 {p95(t_rust):.3f} ms"
          f"   ratio to numpy {np.median(np.array(t_rust) / np.array(t_fast)):.3f}")
    print(f"verify, numpy engine     median {ms(t_fast):.3f} ms, p95 {p95(t_fast):.3f} ms")
    print(f"verify_loop              median {ms(t_loop):.3f} ms, p95 {p95(t_loop):.3f} ms"
          f"   numpy engine / loop {np.median(np.array(t_fast) / np.array(t_loop)):.2f}")
    print(f"conic_data (one product) median {ms(t_map):.3f} ms, p95 {p95(t_map):.3f} ms")
    print(f"apply_parameters (before) median {ms(t_apply):.3f} ms, p95 {p95(t_apply):.3f} ms"
          f"   ratio {np.median(np.array(t_map) / np.array(t_apply)):.3f}")
    print("load:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    certificate_times(args.steps, args.repeats)
    print("load:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    runs: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {"numpy": [], "rust": []}
    for _ in range(max(1, args.rounds)):
        for engine in ("numpy", "rust"):
            runs[engine].append(non_solver_times(args.steps, engine))
    print(f"RCMHHC.step, paper run, {args.steps} steps, ipm warm, CPU time, {args.rounds} alternated rounds:")
    med = {}
    for engine, label in (("numpy", "before (verify numpy)"), ("rust", "after (verify Rust)")):
        step = np.concatenate([r[0] for r in runs[engine]])
        non = np.concatenate([r[1] for r in runs[engine]])
        med[engine] = float(np.median(non))
        print(f"  {label:22s} step median {1e3 * np.median(step):.3f} ms; non-solver median {1e3 * med[engine]:.3f} ms,"
              f" p90 {1e3 * np.percentile(non, 90):.3f} ms")
    print(f"  non-solver after/before {med['rust'] / med['numpy']:.3f}")
    print("load after:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
