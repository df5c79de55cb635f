"""The paper's figures (Figs. 3-9 of Deng et al., 2022) with matplotlib.

The same figures as ``hydro paper`` writes as SVG (hydro-sim's ``plot``
module), drawn from :class:`hydro.SimulationResult` objects:

============================  ==============================================
file stem                     content
============================  ==============================================
``fig3_tracking``             q and q_d of PPF-RISE-NN (or the first run)
``fig4_errors_joint1``, ...   e of every run with the envelope, whole run and
                              a zoom on [T/2, T] (Figs. 4-5)
``fig6_nn``                   network estimate Δ̂d against the true Δd
``fig7_inputs``               valve commands u of every run
``fig8_rho``                  ρ of PPF-RISE-NN (log scale)
``fig9_z1``                   transformed error z1 of PPF-RISE-NN
============================  ==============================================

Needs the ``plot`` extra (``pip install 'hydro[plot]'``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Optional, Union

import numpy as np

if TYPE_CHECKING:
    from hydro._hydro import SimulationResult

__all__ = ["COLOURS", "paper_figures"]

#: Line colour of each controller, the same in every figure (as the SVGs).
COLOURS = {"ppf-rise-nn": "#d62728", "rise-nn": "#1f77b4", "rise": "#2ca02c"}
_ORDER = ("ppf-rise-nn", "rise-nn", "rise")


def _pyplot() -> Any:
    try:
        import matplotlib.pyplot as plt
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("hydro.plot needs matplotlib: pip install 'hydro-rise[plot]'") from e
    return plt


def _colour(name: str) -> str:
    return COLOURS.get(name, "#6e6e6e")


def _panels(plt: Any, n: int, title: str, rows_per_joint: int = 1) -> tuple[Any, Any]:
    fig, axes = plt.subplots(
        n * rows_per_joint,
        1,
        figsize=(10, max(7.0, 3.3 * n * rows_per_joint)),
        squeeze=False,
        constrained_layout=True,
    )
    fig.suptitle(title)
    return fig, axes[:, 0]


def paper_figures(
    runs: Mapping[str, SimulationResult],
    out_dir: Optional[Union[str, os.PathLike[str]]] = None,
    fmt: str = "png",
) -> dict[str, Any]:
    """Draws the paper's figures from one or more runs.

    Args:
        runs: results by controller name (``"ppf-rise-nn"``, ``"rise-nn"``,
            ``"rise"``); any subset, in any order.
        out_dir: if given, each figure is also saved there as
            ``<stem>.<fmt>`` (the directory is created).
        fmt: the file format when saving (``"png"``, ``"svg"``, ``"pdf"``).

    Returns:
        The matplotlib figures by file stem (see the module docs).

    Raises:
        ValueError: ``runs`` is empty.
    """
    if not runs:
        raise ValueError("paper_figures: no runs")
    plt = _pyplot()
    present = sorted(runs.items(), key=lambda kv: (_ORDER + (kv[0],)).index(kv[0]))
    primary_name, primary = present[0]
    ppf = runs.get("ppf-rise-nn")
    n = max(r.n_joints for _, r in present)
    figs: dict[str, Any] = {}

    fig, axes = _panels(plt, primary.n_joints, f"Fig. 3: joint tracking of {primary_name}, q and q_d")
    for j, ax in enumerate(axes):
        ax.plot(primary.t, primary.qd[:, j], "k--", lw=1.5, label=f"q_d{j + 1} (desired)")
        ax.plot(primary.t, primary.q[:, j], color=_colour(primary_name), lw=1.5,
                label=f"q{j + 1} ({primary_name})")
        ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel="angle (rad)")
        ax.legend(loc="upper right")
    figs["fig3_tracking"] = fig

    env = ppf if ppf is not None else primary
    for j in range(n):
        fig, (full, zoom) = _panels(
            plt, 1, f"Fig. {4 + j}: tracking error of joint {j + 1} with the prescribed envelope", 2
        )
        for ax in (full, zoom):
            for name, r in present:
                if j < r.n_joints:
                    ax.plot(r.t, r.e[:, j], color=_colour(name), lw=1.5 if name == primary_name else 1.0,
                            label=f"e{j + 1} {name}")
            ax.plot(env.t, env.env_hi[:, j], "k--", lw=1, label="upper bound δ̄μ(t)")
            ax.plot(env.t, env.env_lo[:, j], "k--", lw=1, label="lower bound −δμ(t)")
            ax.set(xlabel="t (s)", ylabel="e (rad)")
        full.set_title(f"joint {j + 1}, whole run")
        full.legend(loc="upper right")
        t0, t1 = float(env.t[0]), float(env.t[-1])
        late = env.t >= t0 + 0.5 * (t1 - t0)
        zoom.set_xlim(t0 + 0.5 * (t1 - t0), t1)
        shown = [env.env_hi[late, j], env.env_lo[late, j]]
        if ppf is not None and j < ppf.n_joints:
            shown.append(ppf.e[ppf.t >= t0 + 0.5 * (t1 - t0), j])
        finite = np.concatenate(shown)
        finite = finite[np.isfinite(finite)]
        if finite.size:
            lo, hi = float(finite.min()), float(finite.max())
            pad = 0.08 * max(hi - lo, 1e-12)
            zoom.set_ylim(lo - pad, hi + pad)
        zoom.set_title(f"joint {j + 1}, zoom on t in [T/2, T] (other errors clipped)")
        figs[f"fig{4 + j}_errors_joint{j + 1}"] = fig

    with_net = [(name, r) for name, r in present if name != "rise"]
    if with_net:
        fig, axes = _panels(plt, n, "Fig. 6: NN estimate of Δd against the true lumped uncertainty Δd")
        for j, ax in enumerate(axes):
            for name, r in with_net:
                if j < r.n_joints:
                    ax.plot(r.t, r.delta[:, j], "--", color="0.3", lw=1, label=f"Δd{j + 1} true, {name}")
                    ax.plot(r.t, r.delta_hat[:, j], color=_colour(name), lw=1.5,
                            label=f"Δd{j + 1} NN estimate, {name}")
            ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel="Δd (N·m)")
            ax.legend(loc="upper right")
        figs["fig6_nn"] = fig

    fig, axes = _panels(plt, n, "Fig. 7: control inputs u")
    for j, ax in enumerate(axes):
        for name, r in present:
            if j < r.n_joints:
                ax.plot(r.t, r.u[:, j], color=_colour(name), lw=1, label=f"u{j + 1} {name}")
        ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel="u (V)")
        ax.legend(loc="upper right")
    figs["fig7_inputs"] = fig

    if ppf is not None:
        for stem, signal, title, ylabel, log in (
            ("fig8_rho", "rho", "Fig. 8: rho (ρ) of ppf-rise-nn", "ρ (1/rad)", True),
            ("fig9_z1", "z1", "Fig. 9: transformed error z1 of ppf-rise-nn", "z1", False),
        ):
            fig, axes = _panels(plt, ppf.n_joints, title)
            for j, ax in enumerate(axes):
                y = getattr(ppf, signal)[:, j]
                ax.plot(ppf.t, y, color=_colour("ppf-rise-nn"), lw=1.5, label=f"{signal} ppf-rise-nn")
                if log and np.all(y[np.isfinite(y)] > 0) and np.nanmax(y) > 100 * np.nanmin(y):
                    ax.set_yscale("log")
                ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel=ylabel)
                ax.legend(loc="upper right")
            figs[stem] = fig

    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for stem, fig in figs.items():
            fig.savefig(out / f"{stem}.{fmt}", dpi=120)
    return figs
