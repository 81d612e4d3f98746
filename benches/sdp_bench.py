"""Per-step RCMHHC SDP: fast backends against the reference path, measured in one process (issue 6).

Benchmark problems: the (x(k), H_{k-1}, h_{k-1}) triples (with the σ the reference controller
accepted, c_k of (56) and the congruence coordinates it started from) of the paper scenario
(150 steps: x0 = 0, ω of eq. 64 through the link-rate channel, stiffness 0.8/1.2/1.6·k̄ from
k = 0/30/70) and of four seeded closed-loop runs of 50 steps (x0-scale 1: link angles
~U[-0.01, 0.01] rad, link rates ~U[-0.1, 0.1] rad/s, motor = link; random phase of ω; windows
0-20 and 30-45, stiffness 0.8/1.2·k̄ from k = 0/30), generated with the reference controller
``RCMHHC(backend="cvxpy")`` closed on the Rust plant (rk4_step, 10 substeps) and cached under
/tmp/fastsdp (never committed).

For every problem and backend the whole verified solve ``lmi.solve_rcmhhc(...)`` is timed (wall
and CPU time of this process: the machine is shared, CPU time is the one-core cost), and the
answer is compared with the reference path (backend "cvxpy", Clarabel defaults) solved in the
same process. Usage::

    python3 benches/sdp_bench.py            # all problems (generates the cache first, ~6 min)
    python3 benches/sdp_bench.py --quick    # 12 problems, about a minute
"""

from __future__ import annotations

import os

# one core: a multi-threaded BLAS on the shared 2-core machine costs 10-50x on these small matrices
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import math  # noqa: E402
import pickle  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from fjms import controllers, fastsdp, lmi, model, plant  # noqa: F401,E402  (fastsdp registers its backends)
from fjms.closed_loop import Scenario  # noqa: E402
from fjms.params import Params  # noqa: E402

CACHE_DIR = "/tmp/fastsdp"


def scenarios() -> list[tuple[str, Scenario]]:
    """The paper scenario and the four seeded runs (see the module docstring)."""
    out = [("paper", Scenario())]
    for seed in range(4):
        rng = np.random.default_rng(seed)
        q = rng.uniform(-0.01, 0.01, 2)
        qd = rng.uniform(-0.1, 0.1, 2)
        x0 = (q[0], qd[0], q[1], qd[1], q[0], qd[0], q[1], qd[1])
        out.append((f"seed{seed}", Scenario().replace(
            steps=50, x0=x0, w_phase=float(rng.uniform(0.0, 2.0 * math.pi)),
            w_windows=((0, 20, 1.0), (30, 45, -1.0)), stiffness=((0, 0.8, 0.8), (30, 1.2, 1.2)))))
    return out


def generate(form: str = "reduced", progress: bool = True) -> list[dict]:
    """Run the reference controller on every scenario and record each step's problem."""
    params = Params()
    problems: list[dict] = []
    for name, scen in scenarios():
        dmodel = model.lft_model(params=params, W=(0.2, 0.2), disturbance=scen.disturbance).discretize(scen.Ts)
        ctrl = controllers.RCMHHC(dmodel, rho_f=scen.rho_f, chi1=scen.chi1, chi2=scen.chi2,
                                  constraint_mode=scen.constraint_mode, form=form, backend="cvxpy")
        w = scen.disturbance_sequence()
        ks = scen.stiffness_sequence(params)
        Bw = scen.Bw(params)
        x = np.array(scen.x0, dtype=float)
        ctrl.reset(x)
        for k in range(scen.steps):
            H_prev = None if ctrl.H_prev is None else ctrl.H_prev.copy()
            ck = None if H_prev is None else max(float(x @ H_prev @ x) + ctrl.h0 - ctrl.h_prev, 0.0)
            coords = ctrl.coords
            nh = len(ctrl.history)
            K, rec = ctrl.step(x)
            acc = [s for s in ctrl.history[nh:] if s.accepted]
            problems.append(dict(
                run=name, k=k, x=x.copy(), ck=ck, sigma=rec.sigma, coords=coords, form=form,
                rho_f=scen.rho_f, chi1=scen.chi1, chi2=scen.chi2, constraint_mode=scen.constraint_mode,
                fallback=rec.fallback, solves=len(ctrl.history) - nh,
                ref_solver=acc[0].solver if acc else None,
            ))
            x = plant.rk4_step(x, K @ x, w[k], params=params, k=ks[k], Bw=Bw, Ts=scen.Ts, substeps=scen.substeps)
        if progress:
            print(f"  generated {name}: {scen.steps} steps", flush=True)
    return problems


def load_problems(form: str = "reduced") -> list[dict]:
    path = os.path.join(CACHE_DIR, f"bench_problems_{form}.pkl")
    if os.path.exists(path):
        with open(path, "rb") as fh:
            return pickle.load(fh)
    os.makedirs(CACHE_DIR, exist_ok=True)
    print(f"generating benchmark problems ({form} form) into {path} ...", flush=True)
    probs = generate(form)
    with open(path, "wb") as fh:
        pickle.dump(probs, fh)
    return probs


_DMODEL = None


def dmodel():
    global _DMODEL
    if _DMODEL is None:
        _DMODEL = model.lft_model(params=Params(), W=(0.2, 0.2), disturbance="link_rate").discretize(0.01)
    return _DMODEL


def solve_problem(p: dict, form: str, backend: str, solver_opts=None) -> tuple[lmi.LMISolution, float, float]:
    """One verified solve of (59) as the controller does it; returns (solution, wall s, cpu s)."""
    t0, c0 = time.perf_counter(), time.process_time()
    sol = lmi.solve_rcmhhc(
        dmodel(), p["x"], rho_f=p["rho_f"], sigma=p["sigma"], ck=p["ck"], chi1=p["chi1"], chi2=p["chi2"],
        constraint_mode=p["constraint_mode"], form=form, solver="clarabel", backend=backend,
        solver_opts=solver_opts, coords=p["coords"], max_stages=2,
    )
    return sol, time.perf_counter() - t0, time.process_time() - c0


#: ρ below this is compared absolutely (x(0) = 0 gives ρ ≈ 0, where ρ is flat and a relative
#: difference is noise; elsewhere on the benchmark ρ is 5-75, ρ_f = 10).
RHO_FLOOR = 1.0


def rel(a: float, b: float, floor: float = 1e-300) -> float:
    return abs(a - b) / max(abs(b), floor)


def compare(sol: lmi.LMISolution, ref: lmi.LMISolution, x: np.ndarray) -> dict[str, float] | None:
    """Relative differences; None unless both answers were accepted (the pass rate counts those)."""
    if not (sol.accepted and ref.accepted):
        return None
    Kx_ref = ref.K @ x
    nrm = float(np.linalg.norm(Kx_ref))
    return dict(obj=rel(sol.objective, ref.objective), lam=rel(sol.lam, ref.lam), rho=rel(sol.rho, ref.rho, RHO_FLOOR),
                Kx=float(np.linalg.norm((sol.K - ref.K) @ x)) / nrm if nrm > 0 else float(np.linalg.norm(sol.K @ x)))


CONFIGS: dict[str, tuple[str, dict | None, str | None]] = {
    # name: (backend, solver_opts, form; None = --form)
    "cvxpy+clarabel (reference)": ("cvxpy", None, None),
    "cvxpy+clarabel faer": ("cvxpy", {"direct_solve_method": "faer"}, None),
    "clarabel_direct (faer)": ("clarabel_direct", None, None),
    "clarabel_direct qdldl": ("clarabel_direct", {"direct_solve_method": "qdldl"}, None),
    "direct, update (UPDATE_SETTINGS, 1e-9)": ("clarabel_direct", fastsdp.UPDATE_SETTINGS, None),
    "direct, update, tol 1e-8": ("clarabel_direct", {**fastsdp.UPDATE_SETTINGS, "tol_gap_abs": 1e-8,
                                                     "tol_gap_rel": 1e-8, "tol_feas": 1e-8}, None),
    "direct, update, no equilibration": ("clarabel_direct", {**fastsdp.UPDATE_SETTINGS,
                                                             "equilibrate_enable": False}, None),
    # lever 1 seen from the other side: the paper form (V multipliers, LMI 56) against the reference
    "cvxpy+clarabel, paper form": ("cvxpy", None, "paper"),
    "clarabel_direct, paper form": ("clarabel_direct", None, "paper"),
}


def cvxopt_schur(p: dict, form: str) -> tuple[str, int, float, float]:
    """Design measurement (not a backend): CVXOPT ``conelp`` with its Schur-complement KKT solver
    (``kktsolver="chol"``: normal equations Gᵀ W⁻¹W⁻ᵀ G, Cholesky) on the fast path's conic data of
    this problem in the coordinates of its reference solve. Returns (status, iterations,
    objective, cpu s of conelp alone)."""
    import cvxopt
    import cvxopt.solvers as cs

    ref, _, _ = solve_problem(p, form, "clarabel_direct", None)  # leaves the sdp's parameters set
    sdp = lmi.get_sdp("rcmhhc", form, p["ck"] is not None)
    comp = fastsdp.compiled(sdp)
    cd = comp.conic_data()
    A, b = cd.A.toarray(), cd.b
    nl = comp.dims.nonneg
    Gs, hs, r = [A[:nl]], [b[:nl]], nl
    for n in comp.dims.psd:  # Clarabel's scaled upper triangle -> CVXOPT's full column-major n×n
        t = n * (n + 1) // 2
        i, j = np.tril_indices(n)
        w = np.where(i == j, 1.0, 1.0 / np.sqrt(2.0))
        Gb, hb = np.zeros((n * n, A.shape[1])), np.zeros(n * n)
        for idx in (j * n + i, i * n + j):
            Gb[idx] = A[r:r + t] * w[:, None]
            hb[idx] = b[r:r + t] * w
        Gs.append(Gb)
        hs.append(hb)
        r += t
    # CVXOPT's default tolerances (abstol 1e-7, reltol 1e-6, feastol 1e-7): at 1e-8 it stops at its
    # numerical floor ("unknown") on most of these problems
    opts = {"show_progress": False}
    c0 = time.process_time()
    res = cs.conelp(cvxopt.matrix(cd.q), cvxopt.matrix(np.vstack(Gs)), cvxopt.matrix(np.concatenate(hs)),
                    {"l": nl, "q": [], "s": list(comp.dims.psd)}, kktsolver="chol", options=opts)
    cpu = time.process_time() - c0
    obj = float(res["primal objective"]) + cd.d if res["primal objective"] is not None else float("nan")
    return str(res["status"]), int(res["iterations"]), obj, cpu


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="12 problems only (about a minute)")
    ap.add_argument("--form", choices=lmi.FORMS, default="reduced", help="formulation solved (default reduced)")
    ap.add_argument("--configs", default="all", help="comma-separated config indices (default all)")
    ap.add_argument("--cvxopt-schur", action="store_true",
                    help="also measure CVXOPT conelp's Schur-complement solver on the same conic data (design data)")
    args = ap.parse_args()
    probs = [p for p in load_problems("reduced") if p["ref_solver"] == "clarabel"]
    if args.quick:
        idx = np.linspace(0, len(probs) - 1, 12).round().astype(int)
        probs = [probs[i] for i in idx]
    names = list(CONFIGS)
    if args.configs != "all":
        names = [names[int(i)] for i in args.configs.split(",")]
    if names[0] != "cvxpy+clarabel (reference)":
        names.insert(0, "cvxpy+clarabel (reference)")
    print(f"{len(probs)} problems, form={args.form}; timing = whole verified lmi.solve_rcmhhc call")
    for n in names:  # warm-up: cvxpy compilation and the fast paths' one-off data maps are not timed
        for with_56 in (False, True):
            p0 = next(p for p in probs if (p["ck"] is not None) == with_56)
            backend, opts, form = CONFIGS[n]
            solve_problem(p0, form or args.form, backend, opts)
    res: dict[str, dict[str, list]] = {n: {"wall": [], "cpu": [], "it": [], "ok": [], "d": []} for n in names}
    for p in probs:
        refsol = None
        for n in names:
            backend, opts, form = CONFIGS[n]
            sol, wall, cpu = solve_problem(p, form or args.form, backend, opts)
            if refsol is None:
                refsol = sol
            r = res[n]
            r["wall"].append(wall)
            r["cpu"].append(cpu)
            r["it"].append(sol.iterations)
            r["ok"].append(sol.accepted)
            r["d"].append(compare(sol, refsol, p["x"]))
            r.setdefault("why", []).append("" if sol.accepted else f"{p['run']} k={p['k']}: {sol.status} {sol.message}")
    ref_med = float(np.median(res[names[0]]["cpu"])) * 1e3
    hdr = (f"{'config':36s} {'cpu med':>8s} {'p95':>7s} {'max':>7s} {'wall med':>8s} {'it med':>6s} {'it max':>6s}"
           f" {'verified':>8s} {'dobj':>8s} {'dlam':>8s} {'drho':>8s} {'dKx':>8s} {'speed-up':>8s}")
    print(hdr)
    for n in names:
        r = res[n]
        cpu = np.array(r["cpu"]) * 1e3
        wall = np.array(r["wall"]) * 1e3
        dd_ok = [dd for dd in r["d"] if dd is not None]
        d = {k: max(dd[k] for dd in dd_ok) if dd_ok else np.nan for k in ("obj", "lam", "rho", "Kx")}
        print(f"{n:36s} {np.median(cpu):8.1f} {np.percentile(cpu, 95):7.1f} {cpu.max():7.1f} {np.median(wall):8.1f}"
              f" {np.median(r['it']):6.0f} {max(r['it']):6d} {100.0 * np.mean(r['ok']):7.1f}%"
              f" {d['obj']:8.1e} {d['lam']:8.1e} {d['rho']:8.1e} {d['Kx']:8.1e} {ref_med / np.median(cpu):7.2f}x")
    for n in names:
        bad = [w for w in res[n].get("why", []) if w]
        for w in bad[:5]:
            print(f"  not accepted [{n}] {w[:200]}")
        worst = int(np.argmax([-1.0 if dd is None else dd["rho"] for dd in res[n]["d"]]))
        if res[n]["d"][worst] is not None and res[n]["d"][worst]["rho"] > 1e-5:
            p = probs[worst]
            print(f"  worst drho [{n}]: {p['run']} k={p['k']} sigma={p['sigma']:.3g} {res[n]['d'][worst]}")
    if args.cvxopt_schur:
        rows = []
        for p in probs:
            st, it, obj, cpu = cvxopt_schur(p, args.form)
            ref, _, _ = solve_problem(p, args.form, "cvxpy", None)
            rows.append((st, it, cpu * 1e3, rel(obj, ref.objective)))
        its = np.array([r[1] for r in rows])
        ms = np.array([r[2] for r in rows])
        print(f"design data, CVXOPT conelp kktsolver=chol (default tol) on the conic data: status optimal "
              f"{sum(r[0] == 'optimal' for r in rows)}/{len(rows)}, iterations median {np.median(its):.0f} max {its.max()},"
              f" cpu median {np.median(ms):.1f} ms, {np.median(ms / its):.2f} ms/iteration,"
              f" max dobj {max(r[3] for r in rows):.1e} (not verified; not a backend)")
    print("ms per step (cpu = process CPU time on one core; wall is inflated when the 2-core machine is shared);"
          " d* = max relative difference to the reference over the problems both accepted (rho: relative to"
          " max(|rho_ref|, 1)); goal: cpu median <= 10, p95 <= 20,"
          " dobj <= 1e-6, dlam, drho <= 1e-5, dKx <= 1e-4, verified 100 %")


if __name__ == "__main__":
    main()
