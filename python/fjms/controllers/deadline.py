"""The time budget of a step under a deadline: the reserve kept back for the work around a solve.

Owns the constants of the deadline policy (all shares of the deadline or factors on a measurement, never
seconds: machines of our kind differ 2x in speed) and :class:`_Reserve`, the measured reserve
:class:`fjms.controllers.RCMHHC` uses.
"""

from __future__ import annotations

import math

__all__ = ["RESERVE_CAP_FRACTION", "RESERVE_FLOOR_FRACTION", "RESERVE_MARGIN", "RESERVE_WINDOW",
           "RESERVE_DECAY", "MIN_SOLVE_FRACTION", "SEED_STEPS", "DEADLINE_MARGIN",
           "DEADLINE_MARGIN_MAX", "ANYTIME_SIGMA_SLACK", "FEASIBLE_START_BELOW", "ITERATION_WINDOW",
           "FEASIBLE_START_AFTER", "IDLE_MIN_ITERATIONS", "IDLE_RESERVE_FACTOR",
           "ANCHOR_MIN_ITERATIONS"]


# -- the deadline's time budget ---------------------------------------------------------------
# A step under a deadline D runs: set the data of a solve, solve (the Rust solver stops at its
# time limit), verify the answer, then perhaps another σ. The solver's time limit is what is left
# of D after the time spent so far and a *reserve* for the work around the last solve (its data
# set before it, its answer read back and verified after it, the step's bookkeeping). The reserve
# is measured, never assumed: machines of our kind differ 2x in speed, so every constant below is
# a share of D or a factor on a measurement, none a number of seconds.

#: Ceiling of the reserve as a share of the deadline. A measured reserve larger than the time the
#: solver needs would take every step's whole budget and, since a step that does not solve measures
#: nothing new, keep it so for the rest of the run (issue 15: 148 of 150 steps fell back). At 0.5
#: the solver always gets at least half of D when a step starts; where setting data and verifying
#: really take more than half of D, the step overruns its deadline with a verified answer rather
#: than never solving again.
RESERVE_CAP_FRACTION = 0.5

#: Floor of the reserve as a share of the deadline: what the reserve decays to while nothing
#: refreshes it (steps answered without a solver call). 0.05 of 8 ms is 0.4 ms, below one
#: verification on any machine of our kind, so a floor never hides a measured cost; it only stops
#: the decay at a positive value.
RESERVE_FLOOR_FRACTION = 0.05

#: Factor on the largest time around the last solve of the last :data:`RESERVE_WINDOW` steps that
#: measured one (the reserve is that product, kept between the floor and the ceiling): room for
#: the step-to-step spread of those phases on a noisy machine.
RESERVE_MARGIN = 1.25

#: Steps whose measured time around the last solve the reserve remembers: one slow step (a page
#: fault, a preemption, a phase made slow in a test) raises the reserve for at most this many steps
#: that measure something; then the reserve is the fast steps' again.
RESERVE_WINDOW = 4

#: Factor applied to every remembered measurement at a step that measures nothing (no solver call:
#: a kept certificate answered, or no attempt): the reserve falls geometrically to the floor
#: (from the ceiling in log(0.5/0.05)/log(2), i.e. 4 such steps: a measurement is remembered at
#: most at the ceiling's level) instead of holding a stale value for ever.
RESERVE_DECAY = 0.5

#: Least time limit of a step's first solve, as a share of the deadline: every step attempts at
#: least one solve, whatever the step's time so far and the reserve say (with the ceiling above,
#: a step's first solve normally gets 0.5 D or more; this bounds a step that starts late). At 8 ms
#: this is 2 ms, a few warm iterations from the previous step's point.
MIN_SOLVE_FRACTION = 0.25

#: Steps at x0 run untimed by :meth:`RCMHHC.reset` and discarded but for their warm points and
#: their measurement of the reserve. Step 0 and 1 pay every first-call cost (compiling the two
#: per-step problems, without and with (56), building their conic-data maps and Rust work spaces,
#: the first verification); the third, a repeat of step 1's problem, pays none, and its time around
#: the solve is the reserve the first timed step starts from.
SEED_STEPS = 3

#: Relative margin of the cone constraints in a warm-started solve under a deadline
#: (:attr:`fjms.lmi.WarmState.margin`): the solver is given ``b`` with every LMI block i held
#: ``⪰ m‖S_i‖_F I`` and every non-negative row ``≥ m|s_j|``, ``s`` the slack of the start point (the
#: previous step's answer, in the solve's coordinates). Without it the optimum lies on the
#: boundary of the active LMIs, and an iterate cut short by the deadline is outside them by more
#: than :func:`fjms.lmi.verify` allows (λ_min/‖M‖₂ ≥ −1e-7), so it is refused and the step falls
#: back; held inside, most such iterates pass. The price is a more conservative answer: on the
#: six states of tests/test_warm.py (``test_generous_deadline_with_its_margin_gives_a_nearby_verified_answer``,
#: which bounds it by 1 %) λ came out 0.14–0.42 % above the unmargined optimum at 3e-7, against
#: 0.05–0.14 % at 1e-7 and 0.5–1.5 % at 1e-6 (LMI (53), whose norm is set by its largest entries,
#: accounts for nearly all of it). With a deadline of N solver iterations a step on the paper
#: scenario (``python3 benches/warm_bench.py --quick --budget 4 --margins 0,1e-7,3e-7,1e-6``,
#: counted, not timed, so the same on any machine): at N = 4, 150 of 150 steps fall back at m = 0,
#: 55 at 1e-7, 45 at 3e-7 and 36 at 1e-6. Only under a deadline and only from a warm start (a
#: cold start has no slack to scale by); without a deadline every solve is of the problem as
#: formulated.
DEADLINE_MARGIN = 3e-7

#: Largest accepted ``deadline_margin`` of :class:`fjms.controllers.RCMHHC` (exclusive): a margin of
#: this size changes the problem, not just its rounding.
DEADLINE_MARGIN_MAX = 1e-3


class _Reserve:
    """The measured reserve of a deadline (see :data:`RESERVE_CAP_FRACTION` and the constants after it).

    Holds the last :data:`RESERVE_WINDOW` measured times around a step's last solve [s], each
    clipped at the ceiling's level (``RESERVE_CAP_FRACTION · D / RESERVE_MARGIN``: a compile or a
    stall of seconds says no more than "at least the ceiling", and must not take longer to decay);
    a step without a measurement multiplies them by :data:`RESERVE_DECAY`. Nothing measured yet
    (after ``clear``): the reserve is the ceiling.
    """

    def __init__(self) -> None:
        self.kept: list[float] = []

    def clear(self) -> None:
        self.kept = []

    def update(self, measured: float | None, deadline: float | None) -> None:
        """A step's time around its last solve [s], or None when it measured nothing; ``deadline``
        the step's (None: nothing is clipped)."""
        v = math.nan if measured is None else float(measured)
        if not math.isfinite(v):  # nothing measured (or nothing usable): decay
            self.kept = [RESERVE_DECAY * k for k in self.kept]
            return
        v = max(v, 0.0)
        if deadline is not None:
            v = min(v, RESERVE_CAP_FRACTION * deadline / RESERVE_MARGIN)
        self.kept = (self.kept + [v])[-RESERVE_WINDOW:]

    def value(self, deadline: float) -> float:
        """Seconds of ``deadline`` kept back from the solver now."""
        cap = RESERVE_CAP_FRACTION * deadline
        if not self.kept:
            return cap
        return min(cap, max(RESERVE_FLOOR_FRACTION * deadline, RESERVE_MARGIN * max(self.kept)))


#: Under a deadline, where σ_fb > 0 follows σ = 0, the anytime order's first attempt is at
#: ``(1 + σ_fb)(1 + this) − 1``, not at σ_fb itself. σ_fb = xᵀH_{k−1}x/ρ_f − 1 puts the previous answer
#: exactly on the boundary of (60), ρ ≤ ρ_f(1 + σ), so no blend of it with the interior point that
#: moves xᵀN⁻¹x up is inside the cones: the feasible start failed, the cut-short iterate was no feasible
#: point and fell back, and the next step's σ_fb (from the same H_{k−1}) put it on the boundary again
#: (runs of 14–39 fallbacks in the first σ > 0 phase of the paced paper run, issue 15). With this
#: slack the previous answer is strictly inside (60), by ρ_f(1 + σ_fb)·this. A σ above σ_fb is a
#: relaxation (60) allows like any other; the fallback of policy step 4 stays at σ_fb. Used where the
#: solve starts feasible or holds its cones inside (``deadline_margin`` > 0): held inside at σ_fb itself,
#: the problem was often empty, and from the usual warm start the solver spent the deadline certifying
#: that (3 fallbacks in a row at k = 9–11 of a paced paper run).
ANYTIME_SIGMA_SLACK = 0.01


#: Under a deadline, RCMHHC's ``feasible_start`` is used only where the step's first solve is expected
#: to get fewer solver iterations than this (its time limit over the time of an iteration measured on
#: the last :data:`ITERATION_WINDOW` solves, the largest of them, the first from the last solve of
#: ``reset``'s warm-up; none measured: used). From the
#: feasible start a solve to tolerance takes 9–10 iterations, from the usual warm start 7 (the
#: interior blend moves the start off the optimum), while a cut-short iterate of the usual start is no
#: feasible point. With a deadline of N iterations a step on the paper scenario (counted, not timed,
#: ``_IterationBudget`` of benches/warm_bench.py): the usual warm start fell back at 34 / 16 / 5 / 0 / 0
#: steps of 150 for N = 4 / 6 / 8 / 10 / 14, with 116 / 110 / 46 / 38 / 5 cut short; the feasible start
#: at 0 / 0 / 0 / 0 / 0, with 150 / 141 / 103 / 80 / 14 cut short. Below 10 the feasible start, from 10
#: on the usual one: a machine fast enough for 10 iterations gets more answers to tolerance, a slower
#: one keeps the feasible start that never falls back. The paced paper loop (five runs alternated with
#: the feasible start at every step, load 0.6–0.9): 4–26 steps cut short against 10–27, step median
#: 4.0–4.8 ms against 5.3–6.0, no fallback either way.
FEASIBLE_START_BELOW = 10

#: Solves whose time per iteration :data:`FEASIBLE_START_BELOW` is judged by.
ITERATION_WINDOW = 4

#: Steps after a fallback, or after a solve whose problem held inside its cones was certified empty
#: (:attr:`fjms.lmi.WarmState.held_empty`), that start feasible whatever :data:`FEASIBLE_START_BELOW`
#: says: the feasible start finds such a problem out without a solve (no blend is inside the held cones,
#: and it solves the problem as formulated), where the usual warm start spends the deadline on a
#: certificate, and the next step, with the same H_{k−1} and h_{k−1}, would do the same.
FEASIBLE_START_AFTER = 4


# -- the time between samples -----------------------------------------------------------------
#: :meth:`fjms.controllers.RCMHHC.idle` solves σ = 0 between samples only where the time before the next
#: sample holds at least this many solver iterations (at the largest time per iteration of the last
#: :data:`ITERATION_WINDOW` timed solves) after the reserve. A solve cut short there goes on from its last
#: iterate between the next samples, so short idle times add up to a certificate; fewer iterations than
#: this would mostly pay the solve's set-up.
IDLE_MIN_ITERATIONS = 3

#: :meth:`fjms.controllers.RCMHHC.idle`'s solves get the time before the next sample less this many times the
#: reserve (:attr:`fjms.controllers.RCMHHC.deadline_reserve`, measured on the steps' solves). A cold solve cut
#: short there is read back and verified after its time limit: with the reserve once, such solves ended up to
#: 0.55 ms after the sample was due, at 1.5 up to 0.8 ms in a few runs of ten (the paced paper loop, load
#: 0.6–0.9).
IDLE_RESERVE_FACTOR = 2.0

#: :meth:`fjms.controllers.RCMHHC.idle` re-anchors the warm start's coordinates only where a step's budget (the
#: deadline less the reserve) holds at least this many solver iterations at the median time per iteration of
#: the last :data:`ITERATION_WINDOW` timed solves, 1.5 times :data:`FEASIBLE_START_BELOW` (on the 2-core machine
#: of the paced runs, load 0.6–1.3: 17 at the median). The feasible start's interior point is found in the warm-up, in the
#: warm-up's coordinates, and new coordinates have none: where steps may need it (a slower machine, a loaded
#: one), the coordinates stay.
ANCHOR_MIN_ITERATIONS = 15
