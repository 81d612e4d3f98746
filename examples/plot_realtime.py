"""
The real-time loop: compute time against Ts, misses, truncated and fallback steps
=================================================================================

:func:`fjms.run_realtime` runs the paper's scenario paced at Ts = 10 ms of *wall-clock* time: sample k is
taken at t0 + k·Ts, and the moving-horizon controller gets a per-step ``deadline`` of 0.8·Ts. Inside the
deadline RCMHHC either finishes its SDP (59), applies the last iterate if it passes the verification
(``truncated``), or applies the previous, certified gain (``fallback``). So that a cut-short iterate can pass,
the warm solves hold the LMIs 3e-7 inside their boundary (``deadline_margin``) and, where the deadline leaves
fewer than 10 solver iterations by the controller's own measure, start primal feasible (``feasible_start``:
every iterate is then a feasible point). A step whose call takes longer
than Ts is a *deadline miss*: its answer comes after the next sample was due, so the gain applied at that
sample is the previous one. The loop waits for each sample with its core kept busy (``wait="spin"``).

The numbers below depend on this machine and on its load when the site was built (printed first): on a
2-core machine of the project's kind a warm solve of the per-step problem takes 7–10 iterations of about
0.4 ms; the steps where the deadline leaves fewer are truncated (their ρ put at xᵀN⁻¹x, the least value (55)
allows for the N found), and those whose last iterate does not pass fall back (README "Speed").
"""

# %%
# Run RCMHHC in real time
# -----------------------
import os

import matplotlib.pyplot as plt
import numpy as np

import fjms
from fjms.closed_loop import Scenario, build_controller

print("load average (1, 5, 15 min):", os.getloadavg())
scenario = Scenario()  # the paper's section 6, Ts = 0.01 s
res = fjms.run_realtime(build_controller("rcmhhc", scenario), scenario)

ms = 1e3 * res.compute_time
fallback = np.array([r.fallback for r in res.records])
print(f"deadline per step: {1e3 * res.deadline:.1f} ms of Ts = {1e3 * scenario.Ts:.0f} ms")
print(f"compute time median / p95 / max: {np.median(ms):.1f} / {np.percentile(ms, 95):.1f} / {ms.max():.1f} ms")
print(f"deadline misses: {res.deadline_misses} of {res.steps_run}; truncated steps: {int(res.truncated.sum())}; "
      f"fallback steps: {int(fallback.sum())}")
print("steps solved from a feasible start:", sum("feasible start" in r.message for r in res.records))
print("constraints violated at:", {c: ks for c, ks in res.violations().items() if ks} or "none")

# %%
# Per-step compute time against Ts
# --------------------------------
# Each step coloured by what was applied: a solve run to tolerance, a verified iterate cut short by the
# deadline, or the fallback; the misses (compute time > Ts) are circled.
k = np.arange(res.steps_run)
kind = np.where(fallback, "fallback", np.where(res.truncated, "truncated", "solved"))
fig, (ax, ax2) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, height_ratios=(2, 1))
for label, color in (("solved", "tab:green"), ("truncated", "tab:orange"), ("fallback", "tab:red")):
    sel = kind == label
    ax.plot(k[sel], ms[sel], "o", ms=3.5, color=color, label=f"{label} ({sel.sum()})")
miss = ~res.deadline_met
ax.plot(k[miss], ms[miss], "o", ms=9, mfc="none", color="k", label=f"deadline miss ({miss.sum()})")
ax.axhline(1e3 * scenario.Ts, color="k", ls="--", lw=1, label="Ts")
ax.axhline(1e3 * res.deadline, color="0.4", ls=":", lw=1, label="deadline 0.8·Ts")
ax.set_ylabel("step compute time [ms]")
ax.legend(fontsize=8, ncol=3)
ax.grid(alpha=0.3)
ax2.plot(k, 1e3 * res.sample_lag, color="tab:blue", lw=1)
ax2.set_ylabel("sample lag [ms]")
ax2.set_xlabel("sample k")
ax2.grid(alpha=0.3)
fig.tight_layout()
plt.show()

# %%
# What a fallback step records
# ----------------------------
# Every step's :class:`fjms.controllers.StepRecord` says what happened; a fallback's message names where the
# step's time went (the phases ``set data``, ``solve``, ``verify`` per attempt, and the reserve).
first_fb = next((r for r in res.records if r.fallback), None)
if first_fb is not None:
    print(f"k = {first_fb.k}: status {first_fb.status!r}, certified {first_fb.certified}, "
          f"λ = {first_fb.lam:.3f}, σ = {first_fb.sigma:g}")
    print("message:", first_fb.message[:300])
