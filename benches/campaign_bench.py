"""Campaign throughput (issue 5): fixed-gain (RCHC) cases per second, moving-horizon (RCMHHC) cases per hour.

Measured in one process, against a baseline run in the same process:

* baseline: one direct call of the Rust batched closed loop ``fjms.plant.simulate_fixed_gain`` over all N cases
  (same gain, same per-case stiffness / disturbance / x0 arrays, built the way the evaluator builds them, all
  rayon threads) — the ceiling for what a campaign can reach;
* ``fjms.campaign.run`` with 1 and 2 local worker processes (150 samples, 10 RK4 substeps per sample,
  δ ~ U[−3, 3]², random phase, x0 scale 1), each in a fresh directory: everything included (process start-up,
  planning, durable SQLite commits, compaction to runs.parquet), the RCHC gain pre-solved once (``gain.json``
  copied in) so that the SDP solve is not counted per campaign;
* RCMHHC: ``campaign.run(controller="rcmhhc")`` with 2 workers over a few full 150-sample cases.

Each fixed-gain figure is the median of ``--repeat`` runs (default 3; the baseline is run before each
campaign run), so that one burst of load on a shared machine does not decide the ratio.

Usage::

    python3 benches/campaign_bench.py            # N = 2000 fixed-gain cases, 4 moving-horizon cases
    python3 benches/campaign_bench.py --quick    # N = 400, 2 moving-horizon cases
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from fjms import campaign, plant
from fjms.campaign.evaluators import _case_arrays


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--n", type=int, default=None, help="fixed-gain cases (default 2000, --quick 400)")
    ap.add_argument("--backend", default="ipm", help="RCMHHC SDP backend (default ipm, fjms.lmi.DEFAULT_BACKEND)")
    ap.add_argument("--mh", type=int, default=None, help="moving-horizon cases (default 4, --quick 2; 0 = skip)")
    ap.add_argument("--repeat", type=int, default=3, help="fixed-gain runs per figure, median reported (default 3)")
    args = ap.parse_args()
    n = args.n or (400 if args.quick else 2000)
    n_mh = args.mh if args.mh is not None else (2 if args.quick else 4)
    kw = dict(controller="rchc", delta_scale=3.0, random_phase=True, x0_scale=1.0)
    root = Path(tempfile.mkdtemp(prefix="fjms_campaign_bench_"))
    try:
        # the gain of (51), solved once and shared by every fixed-gain campaign below
        t0 = time.perf_counter()
        seed_dir = root / "seed"
        campaign.run(seed_dir, 1, 0, workers=1, **kw)
        t_gain = time.perf_counter() - t0
        gain_file = seed_dir / "gain.json"

        # baseline: one direct batched call over the same cases
        cfg = campaign.CampaignConfig(n=n, seed=1, evaluator="fixed_gain", **kw)
        ev = campaign.FixedGainEvaluator(cfg)
        prepared = ev.prepare(seed_dir)
        cases = campaign.plan(cfg)
        base = prepared["scenario"]
        params = campaign._params(prepared["params"])

        def baseline() -> float:
            t0 = time.perf_counter()
            x0, w, k = _case_arrays(base, cases, cfg.W, params)
            traj = plant.simulate_fixed_gain(np.asarray(prepared["gain"]["K"]), x0, w, k, params=params,
                                             Bw=base.Bw(params), Ts=base.Ts, substeps=base.substeps)
            t_raw = time.perf_counter() - t0
            if traj.states.shape != (n, base.steps + 1, 8):  # not assert: must hold under python -O too
                raise RuntimeError(f"baseline trajectory has shape {traj.states.shape}, expected {(n, base.steps + 1, 8)}")
            return n / t_raw

        raw_rates, rates = [], {1: [], 2: []}
        for rep in range(max(1, args.repeat)):
            for workers in (1, 2):
                raw_rates.append(baseline())
                d = root / f"w{workers}-{rep}"
                d.mkdir()
                shutil.copy(gain_file, d / "gain.json")
                t0 = time.perf_counter()
                res = campaign.run(d, n, 1, workers=workers, **kw)
                dt = time.perf_counter() - t0
                if res.n_run != n or res.n_errors:  # a rate over failed or skipped cases would be meaningless
                    raise RuntimeError(f"campaign with {workers} workers ran {res.n_run}/{n} cases, {res.n_errors} errors")
                rates[workers].append(n / dt)
        rate_raw = float(np.median(raw_rates))
        rates = {w: float(np.median(r)) for w, r in rates.items()}

        print(f"fixed gain (RCHC), N = {n} cases, {base.steps} samples, {base.substeps} substeps "
              f"(gain of (51) solved once in {t_gain:.2f} s, not counted below; medians of {max(1, args.repeat)} runs)")
        print(f"  baseline: direct simulate_fixed_gain, 1 call : {rate_raw:9.1f} cases/s")
        print(f"  campaign.run, 1 worker                      : {rates[1]:9.1f} cases/s  "
              f"(ratio to baseline {rates[1] / rate_raw:.3f})")
        print(f"  campaign.run, 2 workers                     : {rates[2]:9.1f} cases/s  "
              f"(ratio to baseline {rates[2] / rate_raw:.3f}, to 1 worker {rates[2] / rates[1]:.3f})")

        if n_mh == 0:
            return
        d = root / "mh"
        t0 = time.perf_counter()
        res = campaign.run(d, n_mh, 1, controller="rcmhhc", workers=2, delta_scale=3.0, random_phase=True,
                           x0_scale=1.0, backend=args.backend)
        dt = time.perf_counter() - t0
        import pandas as pd

        df = pd.read_parquet(d / "runs.parquet")
        per_case = df.wall_time.to_numpy(dtype=float)
        print(f"moving horizon (RCMHHC, backend {args.backend}), {n_mh} cases x {base.steps} samples, 2 workers: {n_mh / dt * 3600:9.1f} "
              f"cases/hour (per case {np.median(per_case):.1f} s median, {res.n_errors} errors, "
              f"median solve {np.nanmedian(df.solve_time_median) * 1e3:.1f} ms; ratio to RCHC campaign with "
              f"2 workers {n_mh / dt / rates[2]:.2e})")
    finally:
        shutil.rmtree(root, ignore_errors=True)


if __name__ == "__main__":
    main()
