"""The paper's Figures 6–12 from closed-loop results (matplotlib, Agg canvas; no global backend change).

Each figure shows every controller of the run on one axis against the sample index k (t = k·Ts), with the
constraint bounds ±1 drawn on the normalised outputs and the samples that violate them marked; the
disturbance windows of eq. (64) are shaded and the stiffness switches of eq. (63) drawn as dash-dotted lines.
Face layer, beside :mod:`fjms.report`: imports ``fjms.closed_loop`` (the results it draws) and matplotlib (in
:func:`draw_figure` only, so that :func:`figure_data` is cheap to import); it must not import
:mod:`fjms.campaign` or :mod:`fjms.cli`.

=========  =====================================================  ================
file       content (paper caption)                                unit
=========  =====================================================  ================
fig06.png  performance output q̈1 (z2,1)                           rad/s²
fig07.png  performance output q̈2 (z2,2)                           rad/s²
fig08.png  constrained output q1/q1,max                           1
fig09.png  constrained output q2/q2,max                           1
fig10.png  control input u1/u1,max                                1
fig11.png  control input u2/u2,max                                1
fig12.png  performance indicator λ_k                              1 (ℓ2 gain bound)
=========  =====================================================  ================
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from .closed_loop import ClosedLoopResult

__all__ = ["FIGURES", "FIG_SIZE_IN", "FIG_DPI", "paper_figures", "figure_data", "draw_figure", "figure_pixels"]

#: Figure size [inch]; the PNGs are FIG_SIZE_IN · FIG_DPI pixels (800 × 450).
FIG_SIZE_IN = (8.0, 4.5)
#: Figure resolution [dpi].
FIG_DPI = 100

#: One row per figure: (file stem, paper figure number, caption, y label, quantity key, column, constrained?).
FIGURES = (
    ("fig06", 6, "Performance output: joint angular acceleration of q₁", "q̈₁ [rad/s²]", "z2", 0, False),
    ("fig07", 7, "Performance output: joint angular acceleration of q₂", "q̈₂ [rad/s²]", "z2", 1, False),
    ("fig08", 8, "Constrained output: normalised joint angle of q₁", "q₁/q₁,ₘₐₓ [–]", "zinf", 2, True),
    ("fig09", 9, "Constrained output: normalised joint angle of q₂", "q₂/q₂,ₘₐₓ [–]", "zinf", 3, True),
    ("fig10", 10, "Control input: normalised control torque u₁", "u₁/u₁,ₘₐₓ [–]", "zinf", 0, True),
    ("fig11", 11, "Control input: normalised control torque u₂", "u₂/u₂,ₘₐₓ [–]", "zinf", 1, True),
    ("fig12", 12, "Performance indicator λₖ", "λₖ [–]", "lam", None, False),
)

_STYLE = {
    "rchc": {"color": "tab:blue", "linestyle": "--", "label": "RCHC (fixed gain, (51))"},
    "rcmhhc": {"color": "tab:red", "linestyle": "-", "label": "RCMHHC (moving horizon, (59))"},
}
_EXTRA_COLORS = ("tab:green", "tab:purple", "tab:brown", "tab:gray")
#: Fixed subplot margins (figure fractions) that fit the title, the labels and tick labels of up to 7
#: characters at FIG_SIZE_IN: ``tight_layout`` would draw every figure once more to measure them.
_MARGINS = {"left": 0.1, "right": 0.985, "bottom": 0.115, "top": 0.93}


def figure_pixels() -> tuple[int, int]:
    """The size in pixels of every PNG written by :func:`paper_figures`.

    Returns
    -------
    (int, int)
        (width, height) = FIG_SIZE_IN · FIG_DPI.
    """
    return int(round(FIG_SIZE_IN[0] * FIG_DPI)), int(round(FIG_SIZE_IN[1] * FIG_DPI))


def _series(res: ClosedLoopResult, key: str, col: int | None) -> np.ndarray:
    a = getattr(res, key)
    return np.asarray(a if col is None else a[:, col], dtype=float)


def figure_data(results: Mapping[str, ClosedLoopResult]) -> dict[str, Any]:
    """What :func:`draw_figure` needs of ``results``, as plain data (numpy arrays, lists, floats).

    Small and picklable (a few hundred kB for the paper's run): a figure can be drawn again, or
    elsewhere, without the results.

    Parameters
    ----------
    results : mapping name -> ClosedLoopResult
        Controllers to overlay, in legend order.

    Returns
    -------
    dict
        ``"series"``: {figure stem: [(controller name, values, shape (S,)), …]}; ``"w_windows"``: the
        first result's disturbance windows [(k_start, k_end), …] (eq. 64, without their signs);
        ``"switches"``: the sample indices of its stiffness switches (eq. 63); ``"Ts"``: the last
        result's sample time [s] or None.
    """
    series = {stem: [(name, _series(res, key, col)) for name, res in results.items()]
              for stem, _num, _cap, _ylab, key, col, _c in FIGURES}
    data: dict[str, Any] = {"series": series, "w_windows": [], "switches": [], "Ts": None}
    if results:
        first = next(iter(results.values())).scenario
        data["w_windows"] = [(float(a), float(b)) for a, b, _ in first.w_windows]
        data["switches"] = [float(a) for a, _, _ in first.stiffness[1:]]
        data["Ts"] = float(list(results.values())[-1].scenario.Ts)
    return data


def draw_figure(stem: str, data: Mapping[str, Any], out_dir: str | Path) -> Path:
    """Draw one of Figures 6–12 from :func:`figure_data`'s output and write it as a PNG.

    Parameters
    ----------
    stem : str
        A file stem of :data:`FIGURES` (``"fig06"`` … ``"fig12"``).
    data : mapping
        :func:`figure_data` of the results to draw.
    out_dir : path
        Existing directory.

    Returns
    -------
    Path
        ``out_dir / f"{stem}.png"``, the file written.
    """
    spec = {row[0]: row for row in FIGURES}
    if stem not in spec:
        raise ValueError(f"stem must be one of {', '.join(spec)}, got {stem!r}")
    _stem, num, caption, ylabel, _key, _col, constrained = spec[stem]
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # here: figure_data needs no matplotlib
    from matplotlib.figure import Figure

    fig = Figure(figsize=FIG_SIZE_IN, dpi=FIG_DPI)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for i, (name, y) in enumerate(data["series"][stem]):
        style = dict(_STYLE.get(name, {"color": _EXTRA_COLORS[i % len(_EXTRA_COLORS)], "linestyle": "-",
                                       "label": name}))
        k = np.arange(y.size)
        ax.plot(k, y, linewidth=1.4, **style)
        if constrained:
            bad = np.flatnonzero(np.abs(y) > 1.0)
            if bad.size:
                ax.plot(bad, y[bad], "o", color=style["color"], markersize=3.5, linestyle="none",
                        label=f"{style['label'].split(' ')[0]}: |·| > 1 at {bad.size} samples")
    for j, (a, b) in enumerate(data["w_windows"]):
        ax.axvspan(a, b, color="0.5", alpha=0.08, linewidth=0,
                   label="disturbance window (ω ≠ 0)" if j == 0 else None)
    for j, a in enumerate(data["switches"]):
        ax.axvline(a, color="0.5", linestyle="-.", linewidth=0.7,
                   label="real stiffness switch (eq. 63)" if j == 0 else None)
    if constrained:
        for b in (1.0, -1.0):
            ax.axhline(b, color="black", linestyle=":", linewidth=1.0,
                       label="constraint |z∞,ᵢ| ≤ 1" if b > 0 else None)
    ax.axhline(0.0, color="0.8", linewidth=0.6, zorder=0)
    ax.set_title(f"Figure {num}. {caption}", fontsize=11)
    Ts = data["Ts"]
    ax.set_xlabel(f"sample k  (t = k·Tₛ, Tₛ = {Ts:g} s)" if Ts else "sample k")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    fig.subplots_adjust(**_MARGINS)
    path = Path(out_dir) / f"{stem}.png"
    fig.savefig(path, dpi=FIG_DPI)
    return path


def paper_figures(results: Mapping[str, ClosedLoopResult], out_dir: str | Path) -> list[Path]:
    """Write fig06.png … fig12.png into ``out_dir``.

    Parameters
    ----------
    results : mapping name -> ClosedLoopResult
        Controllers to overlay (names "rchc" / "rcmhhc" get the paper's legend; others a generic style).
    out_dir : path
        Existing directory.

    Returns
    -------
    list of Path
        The files written, in figure order.
    """
    data = figure_data(results)
    return [draw_figure(row[0], data, out_dir) for row in FIGURES]
