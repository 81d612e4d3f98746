"""Per-step RCMHHC SDP: the whole verified ``RCMHHC.step`` on a committed problem set, per backend, in one process.

Problem set (``benches/data/sdp_states.csv``, committed; ``--regenerate`` rebuilds it): the plant
states x(k) of five closed-loop runs of the reference controller (``RCMHHC(backend="clarabel_direct")``,
whose answers equal the cvxpy reference path bit for bit), reduced form, paper constraint mode,
on the Rust plant with 10 substeps:

* ``paper``: the paper scenario (150 steps: x0 = 0, ω of eq. 64 through the link-rate channel,
  stiffness 0.8/1.2/1.6·k̄ from k = 0/30/70);
* ``seed0`` … ``seed3``: 50 steps each from a random x0 (link angles ~U[-0.01, 0.01] rad, link
  rates ~U[-0.1, 0.1] rad/s, motor = link), random phase of ω, windows 0-20 and 30-45, stiffness
  0.8/1.2·k̄ from k = 0/30.

For every backend each run is replayed as the closed loop calls the controller: ``reset(x0)``
(untimed: it compiles the problems and solves RCHC's gain), then ``step(x(k))`` for the committed
x(k), timed (CPU time of this process, one core, and wall time). The controller's own state
(H_{k-1}, h_{k-1}, coordinates) evolves from its own answers, exactly as in closed loop, so the
σ = 0 problems that are infeasible (and need a certificate, or a CVXOPT retry) are included. Each
step's answer is compared with the reference backend's on the same x(k).

For the ``ipm`` backend the interior-point solver's own numbers are also collected (iterations,
ms per iteration split into Schur build, Cholesky, NT scaling, direction solves and step lengths,
and an operation count per iteration from the problem's sparsity, see :func:`flop_estimate`).

Usage::

    python3 benches/sdp_bench.py                    # ipm against the reference, all 350 steps
    python3 benches/sdp_bench.py --quick            # the first 40 steps of the paper run
    python3 benches/sdp_bench.py --backends ipm,clarabel_direct,cvxpy
    python3 benches/sdp_bench.py --regenerate       # rebuild benches/data/sdp_states.csv (~5 min)
    python3 benches/sdp_bench.py --cold             # every step from the cold start (issue 9's figures)
"""

from __future__ import annotations

import os

# one core: a multi-threaded BLAS on the shared 2-core machine costs 10-50x on these small matrices
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from fjms import conic, controllers, lmi, model, plant  # noqa: E402
from fjms.closed_loop import Scenario  # noqa: E402
from fjms.params import Params  # noqa: E402

DATA = Path(__file__).resolve().parent / "data"
STATES = DATA / "sdp_states.csv"
REFERENCE = "clarabel_direct"


def scenarios() -> dict[str, Scenario]:
    """The paper scenario and the four seeded runs (see the module docstring)."""
    out = {"paper": Scenario()}
    for seed in range(4):
        rng = np.random.default_rng(seed)
        q = rng.uniform(-0.01, 0.01, 2)
        qd = rng.uniform(-0.1, 0.1, 2)
        x0 = (q[0], qd[0], q[1], qd[1], q[0], qd[0], q[1], qd[1])
        out[f"seed{seed}"] = Scenario().replace(
            steps=50, x0=x0, w_phase=float(rng.uniform(0.0, 2.0 * math.pi)),
            w_windows=((0, 20, 1.0), (30, 45, -1.0)), stiffness=((0, 0.8, 0.8), (30, 1.2, 1.2)))
    return out


def controller(scen: Scenario, backend: str, **kw) -> controllers.RCMHHC:
    dmodel = model.lft_model(params=Params(), W=(0.2, 0.2), disturbance=scen.disturbance).discretize(scen.Ts)
    return controllers.RCMHHC(dmodel, rho_f=scen.rho_f, chi1=scen.chi1, chi2=scen.chi2,
                              constraint_mode=scen.constraint_mode, form="reduced", backend=backend, **kw)


def regenerate() -> None:
    """Closed loops of the reference controller; writes x(k) of every step to :data:`STATES`."""
    params = Params()
    rows = []
    for name, scen in scenarios().items():
        ctrl = controller(scen, REFERENCE)
        w, ks, Bw = scen.disturbance_sequence(), scen.stiffness_sequence(params), scen.Bw(params)
        x = np.array(scen.x0, dtype=float)
        ctrl.reset(x)
        for k in range(scen.steps):
            rows.append([name, k, *map(repr, x.tolist())])
            K, _ = ctrl.step(x)
            x = plant.rk4_step(x, K @ x, w[k], params=params, k=ks[k], Bw=Bw, Ts=scen.Ts, substeps=scen.substeps)
        print(f"  {name}: {scen.steps} steps", flush=True)
    DATA.mkdir(exist_ok=True)
    tmp = STATES.with_suffix(".tmp")
    with open(tmp, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(["run", "k"] + [f"x{i}" for i in range(8)])
        wr.writerows(rows)
    os.replace(tmp, STATES)
    print(f"wrote {STATES} ({len(rows)} steps)")


def load_states() -> dict[str, np.ndarray]:
    runs: dict[str, list] = {}
    with open(STATES, newline="") as fh:
        for row in csv.DictReader(fh):
            runs.setdefault(row["run"], []).append([float(row[f"x{i}"]) for i in range(8)])
    return {k: np.array(v) for k, v in runs.items()}


class IpmProbe:
    """Collects every :class:`fjms.conic.ConicSolution` the ipm backend produces (wraps solve_data)."""

    def __init__(self, clarabel_check: bool = False) -> None:
        self.solutions: list[conic.ConicSolution] = []
        self.flops: list[np.ndarray] = []
        self.clarabel_check = clarabel_check
        #: per optimal ipm solve: |pobj − Clarabel's objective at 1e-10| / max(1, |Clarabel's|), and
        #: Clarabel's status on the problems the ipm certified infeasible
        self.objective_diffs: list[float] = []
        self.clarabel_on_infeasible: dict[str, int] = {}
        #: per ipm solve, the same conic data by Clarabel and by CVXOPT's conelp at their defaults
        #: (one core, CPU time): (seconds, iterations, status)
        self.others: dict[str, list[tuple[float, int, str]]] = {"clarabel": [], "cvxopt": []}
        self._pending: list[tuple] = []
        self._orig = conic.ConicSolver.solve_data
        self._cache: dict[int, np.ndarray] = {}

    def __enter__(self) -> "IpmProbe":
        probe = self

        def solve_data(solver, q, data, b, **settings):
            sol = probe._orig(solver, q, data, b, **settings)
            probe.solutions.append(sol)
            if probe.clarabel_check:  # checked after the replay, outside every timed region
                probe._pending.append((solver, np.array(q, float), np.array(data, float), np.array(b, float), sol))
            key = id(solver)
            if key not in probe._cache:
                probe._cache[key] = flop_estimate(solver)
            probe.flops.append(probe._cache[key])
            return sol

        conic.ConicSolver.solve_data = solve_data
        return self

    def __exit__(self, *exc) -> None:
        conic.ConicSolver.solve_data = self._orig
        for args in self._pending:
            self._check(*args)
        self._pending.clear()

    def _check(self, solver: conic.ConicSolver, q, data, b, sol: conic.ConicSolution) -> None:
        """The same conic data solved by Clarabel at 1e-10 (not timed)."""
        import clarabel
        import scipy.sparse as sp

        m, n = solver.shape
        A = sp.csc_matrix((np.asarray(data, float), solver.indices, solver.indptr), shape=(m, n))
        st = clarabel.DefaultSettings()
        st.verbose, st.max_threads = False, 1
        st.tol_gap_abs = st.tol_gap_rel = st.tol_feas = 1e-10
        cones = [clarabel.NonnegativeConeT(k) if kind == "l" else clarabel.PSDTriangleConeT(k) for kind, k in solver.cones]
        res = clarabel.DefaultSolver(sp.csc_matrix((n, n)), np.asarray(q, float), A, np.asarray(b, float), cones, st).solve()
        st = clarabel.DefaultSettings()
        st.verbose, st.max_threads = False, 1
        t0 = time.process_time()
        dres = clarabel.DefaultSolver(sp.csc_matrix((n, n)), np.asarray(q, float), A, np.asarray(b, float), cones,
                                      st).solve()
        self.others["clarabel"].append((time.process_time() - t0, int(dres.iterations), str(dres.status)))
        self.others["cvxopt"].append(_cvxopt_conelp(q, A, b, solver.cones))
        if sol.status in ("optimal", "almost_optimal"):
            if str(res.status) == "Solved":
                self.objective_diffs.append(abs(sol.pobj - res.obj_val) / max(1.0, abs(res.obj_val)))
            else:
                self.objective_diffs.append(float("nan"))
        elif sol.status == "primal_infeasible":
            k = str(res.status)
            self.clarabel_on_infeasible[k] = self.clarabel_on_infeasible.get(k, 0) + 1


def flop_estimate(solver: conic.ConicSolver) -> np.ndarray:
    """Floating-point operations per iteration, [Schur build, Cholesky, scaling, solves, step], counted
    from the problem's sparsity and the kernels of rust/src/conic (a multiply-add counts 2):

    * Schur build, per PSD block of order k and touching column j with e_j entries on r_j rows:
      T = G_j P on those rows (2·2·e_j·k), the upper triangle of Y = P T (2·r_j·k(k+1)/2), the inner
      products ⟨G_i, Y⟩ over i ≤ j (2·e_i); the orthant: 2 per pair of entries in a row;
    * Cholesky of the n×n Schur complement: n³/3;
    * NT scaling per PSD block: two Cholesky factorisations (2·k³/3), three k×k products (6k³), the
      one-sided Jacobi SVD of cones/psd.rs (U and Λ only: ≈ 7.5 sweeps of k(k−1)/2 rotations of two
      rows, 6k flops each, measured 7–9 sweeps on the 24×24 block);
    * solves: ≈ 25 applications of W⁻ᵀ or W⁻¹ per iteration (a k×k product and the upper triangle of
      a second one, 3k³) and as many products with A or Aᵀ (2·nnz);
    * step lengths: four symmetric eigenvalue problems per block (tridiagonal reduction 4k³/3).
    """
    m, n = solver.shape
    indptr, indices = solver.indptr, solver.indices
    schur = 0.0
    off = 0
    scal = solves = steps = 0.0
    for kind, size in solver.cones:
        rows = size if kind == "l" else size * (size + 1) // 2
        if kind == "l":
            counts = np.zeros(size)
            for j in range(n):
                r = indices[indptr[j]:indptr[j + 1]]
                counts += np.bincount(r[(r >= off) & (r < off + rows)] - off, minlength=size)
            schur += float(np.sum(counts * (counts + 1)))  # pairs in each row, 2 flops each
        else:
            k = size
            iu, ju = np.triu_indices(k)
            order = np.lexsort((iu, ju))  # svec order: column by column
            a_of, b_of = iu[order], ju[order]
            ent = []
            for j in range(n):
                r = indices[indptr[j]:indptr[j + 1]]
                r = r[(r >= off) & (r < off + rows)] - off
                if r.size:
                    ent.append((r.size, len(set(a_of[r]) | set(b_of[r]))))
            e = np.array([t[0] for t in ent], float)
            rr = np.array([t[1] for t in ent], float)
            schur += float(np.sum(4 * e * k + rr * k * (k + 1)) + np.sum(2 * np.cumsum(e)))
            scal += 2 * k ** 3 / 3 + 6 * k ** 3 + 7.5 * (k * (k - 1) / 2) * 6 * k
            solves += 25 * 3 * k ** 3
            steps += 4 * 4 * k ** 3 / 3
        off += rows
    solves += 25 * 2 * solver.nnz
    return np.array([schur, n ** 3 / 3, scal, solves, steps])


def replay(backend: str, states: dict[str, np.ndarray], steps: int | None, warm_start: bool = True) -> dict:
    """Replays every run with ``backend``; returns per-step records and timings."""
    scen = scenarios()
    out = {"cpu": [], "wall": [], "rec": [], "Kx": [], "run": [], "k": []}
    for name, xs in states.items():
        ctrl = controller(scen[name], backend, warm_start=warm_start)
        ctrl.reset(xs[0])
        n = len(xs) if steps is None else min(steps, len(xs))
        for k in range(n):
            c0, t0 = time.process_time(), time.perf_counter()
            K, rec = ctrl.step(xs[k])
            out["cpu"].append(time.process_time() - c0)
            out["wall"].append(time.perf_counter() - t0)
            out["rec"].append(rec)
            out["Kx"].append(K @ xs[k])
            out["run"].append(name)
            out["k"].append(k)
        if steps is not None:
            break
    return out


def report(name: str, r: dict, ref: dict | None) -> None:
    cpu, wall = np.array(r["cpu"]) * 1e3, np.array(r["wall"]) * 1e3
    recs = r["rec"]
    st = np.array([rec.solve_time for rec in recs]) * 1e3
    its = [rec.iterations for rec in recs]
    print(f"\n[{name}] {len(recs)} steps: step cpu median {np.median(cpu):.2f} ms, p95 {np.percentile(cpu, 95):.2f},"
          f" p99 {np.percentile(cpu, 99):.2f}, max {cpu.max():.2f} (wall median {np.median(wall):.2f}, max {wall.max():.2f});"
          f" solver time median {np.median(st):.2f} ms; iterations median {np.median(its):.0f}")
    solvers: dict[str, int] = {}
    for rec in recs:
        solvers[rec.solver] = solvers.get(rec.solver, 0) + 1
    print(f"  applied: verified {sum(rec.verified for rec in recs)}, fallback {sum(rec.fallback for rec in recs)}"
          f" (certified {sum(rec.fallback and rec.certified for rec in recs)}); sigma>0 {sum(rec.sigma > 0 for rec in recs)};"
          f" retries {sum(rec.retries for rec in recs)}; almost_optimal {sum(rec.status == 'almost_optimal' for rec in recs)};"
          f" infeasible sigma steps {sum(rec.infeasible for rec in recs)};"
          f" answered by {solvers}")
    if ref is not None and ref is not r:
        lam = max(abs(a.lam - b.lam) / abs(b.lam) for a, b in zip(recs, ref["rec"]))
        rho = max(abs(a.rho - b.rho) / max(abs(b.rho), 1.0) for a, b in zip(recs, ref["rec"]))
        kx = max(float(np.linalg.norm(a - b)) / max(float(np.linalg.norm(b)), 1e-12)
                 for a, b in zip(r["Kx"], ref["Kx"]))
        print(f"  vs reference on the same x(k): max rel dlam {lam:.1e}, drho {rho:.1e} (rel. to max(rho,1)), dKx {kx:.1e}")
        ratio = np.median(np.array(ref["cpu"])) / np.median(np.array(r["cpu"]))
        print(f"  speed-up of the median step against the reference, same process: {ratio:.1f}x")


def _cvxopt_conelp(q, A, b, cones) -> tuple[float, int, str]:
    """CVXOPT's conelp at its defaults on Clarabel-form data (``A x + s = b``, PSD blocks as svec):
    each svec block becomes the full column-major matrix CVXOPT expects. Returns (CPU seconds,
    iterations, status); the conversion is not timed."""
    import cvxopt
    import scipy.sparse as sp

    A = sp.csr_matrix(A)
    rows, h, dims_l, dims_s = [], [], 0, []
    off = 0
    for kind, k in cones:
        if kind == "l":
            rows += [A[off + i] for i in range(k)]
            h += [b[off + i] for i in range(k)]
            dims_l += k
            off += k
    off = 0
    for kind, k in cones:
        if kind == "l":
            off += k
            continue
        r = 0
        idx = {}
        for j in range(k):  # upper triangle column by column = lower triangle row by row
            for i in range(j + 1):
                idx[(i, j)] = idx[(j, i)] = r
                r += 1
        for j in range(k):
            for i in range(k):  # column-major entries (i, j)
                f = 1.0 if i == j else 1.0 / np.sqrt(2.0)
                rows.append(A[off + idx[(i, j)]] * f)
                h.append(b[off + idx[(i, j)]] * f)
        dims_s.append(k)
        off += r
    G = sp.vstack(rows).tocoo()
    Gc = cvxopt.spmatrix(G.data.tolist(), G.row.tolist(), G.col.tolist(), size=G.shape)
    cvxopt.solvers.options["show_progress"] = False
    t0 = time.process_time()
    try:
        res = cvxopt.solvers.conelp(cvxopt.matrix(np.asarray(q, float)), Gc, cvxopt.matrix(np.asarray(h, float)),
                                    {"l": dims_l, "q": [], "s": dims_s})
    except (ValueError, ArithmeticError) as exc:
        return time.process_time() - t0, -1, type(exc).__name__
    return time.process_time() - t0, int(res["iterations"]), str(res["status"])


def report_ipm(probe: IpmProbe) -> None:
    sols = probe.solutions
    if not sols:
        return
    it = np.array([s.iterations for s in sols], float)
    t = np.array([s.solve_time for s in sols]) * 1e3
    ph = np.array([s.phase_time for s in sols]) * 1e3
    fl = np.array(probe.flops)
    ok = it > 0
    status: dict[str, int] = {}
    for s in sols:
        status[s.status] = status.get(s.status, 0) + 1
    per_it = np.median(ph[ok] / it[ok, None], axis=0)
    mfl = np.median(fl[ok], axis=0) / 1e6
    names = ("Schur build", "Cholesky", "NT scaling", "solves", "step lengths")
    print(f"\n[ipm solver] {len(sols)} solves {status}: solve median {np.median(t):.2f} ms, p95 {np.percentile(t, 95):.2f},"
          f" max {t.max():.2f}; iterations median {np.median(it):.0f}, max {it.max():.0f};"
          f" {np.median(t[ok] / it[ok]):.3f} ms per iteration")
    print("  per iteration: " + ", ".join(f"{nm} {p:.3f} ms / {f:.2f} Mflop" for nm, p, f in zip(names, per_it, mfl))
          + f"  (total {mfl.sum():.2f} Mflop, {mfl.sum() / max(per_it.sum(), 1e-9):.2f} Gflop/s)")
    if probe.clarabel_check:
        d = np.array(probe.objective_diffs)
        print(f"  against Clarabel at 1e-10 on the same conic data: {np.isfinite(d).sum()} of {d.size} optimal solves"
              f" compared ({int(np.sum(~np.isfinite(d)))} where Clarabel did not report Solved), max relative objective"
              f" difference {np.nanmax(d) if np.isfinite(d).any() else float('nan'):.1e} (goal <= 2e-6); Clarabel on the"
              f" {sum(probe.clarabel_on_infeasible.values())} problems the ipm certified infeasible: {probe.clarabel_on_infeasible}")
        it_ipm = np.array([s.iterations for s in sols], float)
        t_ipm = np.array([s.solve_time for s in sols]) * 1e3
        for name, rows in probe.others.items():
            if not rows:
                continue
            tt = np.array([r[0] for r in rows]) * 1e3
            ii = np.array([r[1] for r in rows], float)
            stats: dict[str, int] = {}
            for r in rows:
                stats[r[2]] = stats.get(r[2], 0) + 1
            print(f"  {name} at its defaults on the same {len(rows)} problems (one core, CPU): median {np.median(tt):.2f} ms,"
                  f" {np.median(ii):.0f} iterations, statuses {stats}; ipm median {np.median(t_ipm):.2f} ms,"
                  f" {np.median(it_ipm):.0f} iterations: {np.median(tt) / max(np.median(t_ipm), 1e-9):.1f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="the first 40 steps of the paper run only")
    ap.add_argument("--backends", default="ipm", help=f"comma-separated backends besides the reference {REFERENCE!r}")
    ap.add_argument("--regenerate", action="store_true", help=f"rebuild {STATES.name} first (~5 min)")
    ap.add_argument("--cold", action="store_true",
                    help="controllers with warm_start=False (issue 9's cold solves; benches/warm_bench.py compares)")
    ap.add_argument("--no-clarabel-check", action="store_true",
                    help="skip solving every ipm problem again with Clarabel at 1e-10 (untimed, ~0.1 s each)")
    args = ap.parse_args()
    if args.regenerate or not STATES.exists():
        regenerate()
    states = load_states()
    steps = 40 if args.quick else None
    print(f"load {os.getloadavg()[0]:.2f} (2 cores); {sum(min(len(v), steps or len(v)) for v in states.values())} steps"
          f"; timing = whole RCMHHC.step (CPU time of this process)")
    names = [REFERENCE] + [b for b in args.backends.split(",") if b and b != REFERENCE]
    results = {}
    probe = IpmProbe(clarabel_check=not args.no_clarabel_check)
    for b in names:
        lmi._check_backend(b)
        if b == "ipm":
            with probe:
                results[b] = replay(b, states, steps, not args.cold)
        else:
            results[b] = replay(b, states, steps, not args.cold)
    for b in names:
        report(b, results[b], results[REFERENCE])
    report_ipm(probe)
    print("\ngoals (issue 15, on the slower machines of our kind): whole step median <= 2 ms, p99 <= 6 ms, max <= 8 ms"
          " (warm, infeasible samples counted); cold step median <= 6 ms; an iteration <= 1.5 Mflop at >= 8 Gflop/s"
          " (<= 0.2 ms); every step verified, every infeasible sigma=0 certified")


if __name__ == "__main__":
    main()
