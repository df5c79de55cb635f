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

Figures carry no "Fig. N" title unless ``titles=True``; ``figsize=`` sets
their size, ``axes=`` draws into the caller's axes, and the figures a call
made are closed once saved (``close=``), so repeated calls do not pile up
open pyplot figures.

Needs the ``plot`` extra (``pip install 'hydro[plot]'``).
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, Mapping, Optional, Sequence, Union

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


def _legend(ax: Any) -> None:
    """The axes' legend, one entry per label (the first line drawn with it)."""
    seen: dict[str, Any] = {}
    for handle, label in zip(*ax.get_legend_handles_labels()):
        seen.setdefault(label, handle)
    if seen:
        ax.legend(list(seen.values()), list(seen), loc="upper right")


class _Figures:
    """Makes (or takes from ``axes``) the figure of each stem; remembers
    which ones this call created, to close them."""

    def __init__(
        self,
        plt: Any,
        titles: bool,
        figsize: Optional[tuple[float, float]],
        axes: Optional[Mapping[str, Sequence[Any]]],
    ) -> None:
        self.plt, self.titles, self.figsize = plt, titles, figsize
        self.axes = dict(axes or {})
        self.made: list[Any] = []

    def panels(self, stem: str, rows: int, title: str) -> tuple[Any, list[Any]]:
        if stem in self.axes:
            given = list(np.ravel(np.asarray(self.axes[stem], dtype=object)))
            if len(given) != rows:
                raise ValueError(f"axes[{stem!r}]: expected {rows} axes, got {len(given)}")
            fig = given[0].figure
        else:
            fig, grid = self.plt.subplots(
                rows,
                1,
                figsize=self.figsize if self.figsize is not None else (10, max(7.0, 3.3 * rows)),
                squeeze=False,
                constrained_layout=True,
            )
            given = list(grid[:, 0])
            self.made.append(fig)
        if self.titles:
            fig.suptitle(title)
        return fig, given


def paper_figures(
    runs: Mapping[str, SimulationResult],
    out_dir: Optional[Union[str, os.PathLike[str]]] = None,
    fmt: str = "png",
    *,
    titles: bool = False,
    figsize: Optional[tuple[float, float]] = None,
    axes: Optional[Mapping[str, Sequence[Any]]] = None,
    close: Optional[bool] = None,
) -> dict[str, Any]:
    """Draws the paper's figures from one or more runs.

    Args:
        runs: results by controller name (``"ppf-rise-nn"``, ``"rise-nn"``,
            ``"rise"``); any subset, in any order.
        out_dir: if given, each figure is also saved there as
            ``<stem>.<fmt>`` (the directory is created).
        fmt: the file format when saving (``"png"``, ``"svg"``, ``"pdf"``).
        titles: give each figure its title (``"Fig. 3: joint tracking of
            ..."``); by default only the panels are labelled (``joint 1``),
            for use in a document that captions its own figures.
        figsize: ``(width, height)`` in inches of every figure this call
            makes; default ``(10, max(7, 3.3 × panels))``.
        axes: draw into the caller's axes instead of new figures: a mapping
            from file stem to the figure's axes, one per panel (per joint;
            two, the whole run and the zoom, for ``fig4_errors_joint1``, ...),
            any stem left out is made as usual.
        close: close the figures this call made (``plt.close``; they stay
            usable, e.g. ``fig.savefig``, but pyplot forgets them, so
            repeated calls do not pile up open figures); default: close them
            when they were saved to ``out_dir``. Figures of ``axes`` are the
            caller's and never closed.

    Returns:
        The matplotlib figures by file stem (see the module docs).

    Raises:
        ValueError: ``runs`` is empty, or ``axes`` has the wrong number of
            axes for a figure.
        KeyError: a key of ``axes`` names no figure (the message lists the stems).
    """
    if not runs:
        raise ValueError("paper_figures: no runs")
    present = sorted(runs.items(), key=lambda kv: (_ORDER + (kv[0],)).index(kv[0]))
    primary_name, primary = present[0]
    ppf = runs.get("ppf-rise-nn")
    n = max(r.n_joints for _, r in present)
    stems = ["fig3_tracking", *(f"fig4_errors_joint{j + 1}" for j in range(n)),
             "fig6_nn", "fig7_inputs", "fig8_rho", "fig9_z1"]
    unknown = sorted(set(axes or {}) - set(stems))
    if unknown:
        raise KeyError(f"axes: no figure {', '.join(unknown)} (stems: {', '.join(stems)})")
    plt = _pyplot()
    make = _Figures(plt, titles, figsize, axes)
    figs: dict[str, Any] = {}

    fig, panels = make.panels(
        "fig3_tracking", primary.n_joints, f"Fig. 3: joint tracking of {primary_name}, q and q_d"
    )
    for j, ax in enumerate(panels):
        ax.plot(primary.t, primary.qd[:, j], "k--", lw=1.5, label=f"q_d{j + 1} (desired)")
        ax.plot(primary.t, primary.q[:, j], color=_colour(primary_name), lw=1.5,
                label=f"q{j + 1} ({primary_name})")
        ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel="angle (rad)")
        _legend(ax)
    figs["fig3_tracking"] = fig

    env = ppf if ppf is not None else primary
    for j in range(n):
        stem = f"fig{4 + j}_errors_joint{j + 1}"
        fig, (full, zoom) = make.panels(
            stem, 2, f"Fig. {4 + j}: tracking error of joint {j + 1} with the prescribed envelope"
        )
        for ax in (full, zoom):
            for name, r in present:
                if j < r.n_joints:
                    ax.plot(r.t, r.e[:, j], color=_colour(name), lw=1.5 if name == primary_name else 1.0,
                            label=f"e{j + 1} {name}")
            ax.plot(env.t, env.env_hi[:, j], "k--", lw=1, label="upper bound δ̄μ(t)")
            ax.plot(env.t, env.env_lo[:, j], "k:", lw=1, label="lower bound −δμ(t)")
            ax.set(xlabel="t (s)", ylabel="e (rad)")
        full.set_title(f"joint {j + 1}, whole run")
        _legend(full)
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
        figs[stem] = fig

    with_net = [(name, r) for name, r in present if name != "rise"]
    if with_net:
        fig, panels = make.panels(
            "fig6_nn", n, "Fig. 6: NN estimate of Δd against the true lumped uncertainty Δd"
        )
        for j, ax in enumerate(panels):
            for name, r in with_net:
                if j < r.n_joints:
                    # Each run has its own true Δd (it depends on the state):
                    # dashed in the run's colour, the estimate solid.
                    ax.plot(r.t, r.delta[:, j], "--", color=_colour(name), lw=1, alpha=0.6,
                            label=f"Δd{j + 1} true, {name}")
                    ax.plot(r.t, r.delta_hat[:, j], color=_colour(name), lw=1.5,
                            label=f"Δd{j + 1} NN estimate, {name}")
            ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel="Δd (N·m)")
            _legend(ax)
        figs["fig6_nn"] = fig

    fig, panels = make.panels("fig7_inputs", n, "Fig. 7: control inputs u")
    for j, ax in enumerate(panels):
        for name, r in present:
            if j < r.n_joints:
                ax.plot(r.t, r.u[:, j], color=_colour(name), lw=1, label=f"u{j + 1} {name}")
        ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel="u (V)")
        _legend(ax)
    figs["fig7_inputs"] = fig

    if ppf is not None:
        for stem, signal, title, ylabel, log in (
            ("fig8_rho", "rho", "Fig. 8: rho (ρ) of ppf-rise-nn", "ρ (1/rad)", True),
            ("fig9_z1", "z1", "Fig. 9: transformed error z1 of ppf-rise-nn", "z1", False),
        ):
            fig, panels = make.panels(stem, ppf.n_joints, title)
            for j, ax in enumerate(panels):
                y = getattr(ppf, signal)[:, j]
                ax.plot(ppf.t, y, color=_colour("ppf-rise-nn"), lw=1.5, label=f"{signal} ppf-rise-nn")
                if log and np.all(y[np.isfinite(y)] > 0) and np.nanmax(y) > 100 * np.nanmin(y):
                    ax.set_yscale("log")
                ax.set(title=f"joint {j + 1}", xlabel="t (s)", ylabel=ylabel)
                _legend(ax)
            figs[stem] = fig

    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        for stem, fig in figs.items():
            fig.savefig(out / f"{stem}.{fmt}", dpi=120)
    if close if close is not None else out_dir is not None:
        for fig in make.made:
            plt.close(fig)
    return figs
