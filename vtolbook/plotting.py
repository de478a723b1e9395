"""The book's standard response figures.

Every chapter that simulates the VTOL shows the same picture: one panel per
output against time, the reference dashed on top of it, and a bottom panel with
the two rotor forces, their saturation band ``[0, f_max]`` and the hover force.
:func:`plot_response` draws it for one :class:`~vtolbook.dynamics.SimResult`,
:func:`compare_responses` overlays several runs, and
:func:`plot_linear_vs_nonlinear` puts a linear-model response next to a
nonlinear simulation.

Inside the package angles are radians; on the plots they are degrees (the
conversion happens here and only here). Every axis label carries its unit.

References
----------
A :class:`~vtolbook.dynamics.SimResult` records the reference as an array
``r`` of shape ``(n, k)`` without names. The plots read its columns as the
outputs ``("z", "h", "theta")`` in that order (so a two-column reference is
``(z_r, h_r)``); pass ``r_names`` when a run records something else, e.g.
``r_names=("h",)`` for an altitude-only reference.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

__all__ = [
    "LEFT_COLOR",
    "RIGHT_COLOR",
    "STATE_LABELS",
    "axis_label",
    "reference_series",
    "plot_rotor_forces",
    "plot_response",
    "compare_responses",
    "plot_linear_vs_nonlinear",
]

#: Colour of everything that belongs to the left rotor (curves, arrows, discs).
LEFT_COLOR = "tab:blue"
#: Colour of everything that belongs to the right rotor.
RIGHT_COLOR = "tab:orange"

_STATE_INDEX = {"z": 0, "h": 1, "theta": 2, "zdot": 3, "hdot": 4, "thetadot": 5}
_DEG = 180.0 / math.pi

#: For each state name: (symbol, unit on the plot, factor from SI to the plot unit).
STATE_LABELS: Mapping[str, tuple[str, str, float]] = {
    "z": ("$z$", "m", 1.0),
    "h": ("$h$", "m", 1.0),
    "theta": (r"$\theta$", "deg", _DEG),
    "zdot": (r"$\dot z$", "m/s", 1.0),
    "hdot": (r"$\dot h$", "m/s", 1.0),
    "thetadot": (r"$\dot\theta$", "deg/s", _DEG),
}

#: Default reading of the columns of ``SimResult.r``.
_DEFAULT_R_NAMES = ("z", "h", "theta")

_REF_STYLE = {"color": "k", "linestyle": "--", "linewidth": 1.2}
_LIMIT_STYLE = {"color": "0.35", "linestyle": "--", "linewidth": 1.0}
_HOVER_STYLE = {"linestyle": ":", "linewidth": 1.4}


def _check_state_name(name: str) -> None:
    if name not in STATE_LABELS:
        raise ValueError(f"unknown state {name!r}; use one of {tuple(STATE_LABELS)}")


def axis_label(name: str) -> str:
    r"""Return the axis label of a state with its plot unit, e.g. ``"$\theta$ (deg)"``.

    Parameters
    ----------
    name : str
        One of ``"z", "h", "theta", "zdot", "hdot", "thetadot"``.
    """
    _check_state_name(name)
    symbol, unit, _ = STATE_LABELS[name]
    return f"{symbol} ({unit})"


def _check_result(result) -> None:
    """Raise ValueError unless ``result`` looks like a non-empty SimResult."""
    try:
        t, x, u = result.t, result.x, result.u
    except AttributeError:
        raise TypeError(
            f"expected a SimResult (with t, x, u, r, params), got {type(result).__name__}"
        ) from None
    t = np.asarray(t)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"the result is empty: t has shape {t.shape}; simulate something first")
    n = t.size
    if np.shape(x) != (n, 6):
        raise ValueError(f"result.x must have shape ({n}, 6), got {np.shape(x)}")
    if np.shape(u) != (n, 2):
        raise ValueError(f"result.u must have shape ({n}, 2), got {np.shape(u)}")


def _evaluate(ref, t: np.ndarray, name: str) -> np.ndarray:
    """Turn an array, a constant or a callable ``ref(t)`` into an array like ``t``."""
    if callable(ref):
        try:
            values = np.asarray(ref(t), dtype=float)
        except (TypeError, ValueError):
            values = None
        if values is None or values.shape != t.shape:
            values = np.array([float(np.asarray(ref(float(ti))).reshape(-1)[0]) for ti in t])
    else:
        values = np.asarray(ref, dtype=float)
        if values.ndim == 0:
            values = np.full(t.shape, float(values))
    if values.shape != t.shape:
        raise ValueError(
            f"reference for {name!r} has shape {values.shape}, but the run has {t.size} samples"
        )
    return values


def reference_series(
    result,
    reference: Mapping[str, object] | bool | None = None,
    *,
    r_names: Sequence[str | None] | None = None,
) -> dict[str, np.ndarray]:
    """Return the reference of each output of a run, in SI units, keyed by state name.

    Parameters
    ----------
    result : SimResult
        The run.
    reference : mapping or bool or None, optional
        ``None`` or ``True``: read ``result.r`` (if recorded). ``False``: no
        references. A mapping ``name -> values``: those references (each an
        array of ``len(result.t)``, a constant, or a callable ``f(t)`` of time
        in s), in SI units (radians for ``theta``); they replace what
        ``result.r`` says for the same name.
    r_names : sequence of str or None, optional
        What the columns of ``result.r`` are; ``None`` entries are skipped.
        Default ``("z", "h", "theta")`` truncated to the number of columns.

    Returns
    -------
    dict of str to ndarray
        Reference samples at ``result.t`` for each output that has one.
    """
    t = np.asarray(result.t, dtype=float)
    out: dict[str, np.ndarray] = {}
    if reference is False:
        return out
    r = getattr(result, "r", None)
    if r is not None:
        r = np.asarray(r, dtype=float)
        if r.ndim == 1:
            r = r[:, None]
        if r.shape[0] != t.size:
            raise ValueError(f"result.r has {r.shape[0]} rows but the run has {t.size} samples")
        names = _DEFAULT_R_NAMES[: r.shape[1]] if r_names is None else tuple(r_names)
        if len(names) > r.shape[1]:
            raise ValueError(f"r_names={tuple(names)} names {len(names)} columns, "
                             f"but result.r has {r.shape[1]}")
        for j, name in enumerate(names):
            if name is not None:
                _check_state_name(name)
                out[name] = r[:, j]
    if isinstance(reference, Mapping):
        for name, ref in reference.items():
            _check_state_name(name)
            out[name] = _evaluate(ref, t, name)
    elif reference not in (None, True):
        raise TypeError(f"reference must be a mapping name -> values, True, False or None, "
                        f"got {type(reference).__name__}")
    return out


def plot_rotor_forces(
    ax: Axes,
    result,
    *,
    limits: bool = True,
    hover: bool = True,
    label_prefix: str = "",
    colors: tuple[str, str] = (LEFT_COLOR, RIGHT_COLOR),
    linestyles: tuple[str, str] = ("-", "-"),
) -> Axes:
    """Plot the two rotor forces of a run, with the saturation band and the hover force.

    The forces are drawn as steps (each is held from one sample to the next,
    as the simulator applies it). The saturation limits ``0`` and ``f_max``
    are grey dashed lines around a lightly shaded band; the hover force of
    each rotor is dotted in the rotor's colour (one grey line when both are
    equal).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw.
    result : SimResult
        The run; ``result.params`` gives ``f_max`` and the hover forces.
    limits : bool, optional
        Draw the saturation band.
    hover : bool, optional
        Draw the hover force of each rotor.
    label_prefix : str, optional
        Put in front of the legend labels (``compare_responses`` passes the run's name).
    colors, linestyles : pair of str, optional
        Style of the left and right curves.

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``.
    """
    _check_result(result)
    t = np.asarray(result.t, dtype=float)
    u = np.asarray(result.u, dtype=float)
    for j, name in enumerate((r"$f_l$ (left)", r"$f_r$ (right)")):
        ax.plot(t, u[:, j], drawstyle="steps-post", color=colors[j], linestyle=linestyles[j],
                label=f"{label_prefix}{name}")
    u_cmd = getattr(result, "u_cmd", None)
    if u_cmd is not None and not np.array_equal(u_cmd, u):
        # the rotors saturated: show what the controller asked for, clipped to the view
        for j in range(2):
            ax.plot(t, u_cmd[:, j], drawstyle="steps-post", color=colors[j], linewidth=0.9,
                    linestyle=":", alpha=0.8, gid=f"commanded-{j}",
                    label=f"{label_prefix}commanded" if j == 0 else None)
    params = getattr(result, "params", None)
    if params is not None and limits:
        f_max = params.f_max
        ax.axhspan(0.0, f_max, color="0.5", alpha=0.08, linewidth=0, zorder=0)
        ax.axhline(0.0, **_LIMIT_STYLE, label=f"limits 0, {f_max:.4g} N", gid="limit-low")
        ax.axhline(f_max, **_LIMIT_STYLE, gid="limit-high")
        span = f_max
        ymin = min(0.0, float(np.min(u))) - 0.08 * span
        ymax = max(f_max, float(np.max(u))) + 0.08 * span
        if hover:
            ymax = max(ymax, max(params.hover_rotor_forces) + 0.08 * span)
        ax.set_ylim(ymin, ymax)
    if params is not None and hover:
        f_l, f_r = params.hover_rotor_forces
        if math.isclose(f_l, f_r, rel_tol=1e-9):
            ax.axhline(f_l, color="0.2", **_HOVER_STYLE, label=f"hover {f_l:.3g} N",
                       gid="hover")
        else:
            ax.axhline(f_l, color=colors[0], **_HOVER_STYLE, label=f"hover left {f_l:.3g} N",
                       gid="hover-left")
            ax.axhline(f_r, color=colors[1], **_HOVER_STYLE, label=f"hover right {f_r:.3g} N",
                       gid="hover-right")
    ax.set_ylabel("rotor force (N)")
    ax.grid(True, alpha=0.4)
    return ax


def _new_figure(fig: Figure | None, nrows: int, figsize) -> tuple[Figure, list[Axes]]:
    if fig is None:
        fig = plt.figure(figsize=figsize, layout="constrained")
    else:
        fig.clear()
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def _check_states(states: Sequence[str]) -> tuple[str, ...]:
    if isinstance(states, str):
        states = (states,)
    states = tuple(states)
    for name in states:
        _check_state_name(name)
    return states


def plot_response(
    result,
    *,
    states: Sequence[str] = ("z", "h", "theta"),
    reference: Mapping[str, object] | bool | None = None,
    r_names: Sequence[str | None] | None = None,
    forces: bool = True,
    fig: Figure | None = None,
    title: str | None = None,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    """Plot the outputs of a run against time, with references and rotor forces.

    One panel per state (``z`` and ``h`` in m, ``theta`` in degrees), the
    reference dashed where there is one, and a bottom panel with the rotor
    forces (see :func:`plot_rotor_forces`).

    Parameters
    ----------
    result : SimResult
        The run.
    states : sequence of str, optional
        Which states to plot, one panel each (any of ``z, h, theta, zdot, hdot, thetadot``).
    reference : mapping or bool or None, optional
        References to draw, see :func:`reference_series` (by default those
        recorded in ``result.r``). Values in SI units (radians for angles).
    r_names : sequence of str, optional
        What the columns of ``result.r`` are; default ``("z", "h", "theta")``.
    forces : bool, optional
        Add the rotor-force panel.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (it is cleared first); a new pyplot figure by default.
    title : str, optional
        Figure title.
    figsize : (float, float), optional
        Size of a new figure, inches; about ``(8, 1.5 * panels)`` by default.

    Returns
    -------
    matplotlib.figure.Figure
        The figure. In a notebook, assign it (``fig = plot_response(...)``) or
        end the line with ``;`` so that it is shown once.

    Raises
    ------
    ValueError
        For an empty result or an unknown state name.

    Examples
    --------
    >>> fig = plot_response(result, states=("h",), reference={"h": 1.0})  # doctest: +SKIP
    """
    _check_result(result)
    states = _check_states(states)
    refs = reference_series(result, reference, r_names=r_names)
    nrows = len(states) + (1 if forces else 0)
    if nrows == 0:
        raise ValueError("nothing to plot: give at least one state or forces=True")
    fig, axes = _new_figure(fig, nrows, figsize or (8.0, max(3.0, 1.5 * nrows)))
    t = np.asarray(result.t, dtype=float)
    for ax, name in zip(axes, states, strict=False):
        _, _, factor = STATE_LABELS[name]
        symbol = STATE_LABELS[name][0]
        ax.plot(t, factor * result.x[:, _STATE_INDEX[name]], color="C0", label=symbol)
        if name in refs:
            ax.plot(t, factor * refs[name], **_REF_STYLE, label=f"{symbol} reference")
            ax.legend(loc="best", fontsize="small")
        ax.set_ylabel(axis_label(name))
        ax.grid(True, alpha=0.4)
    if forces:
        plot_rotor_forces(axes[-1], result)
        axes[-1].legend(loc="best", fontsize="small", ncols=2)
    axes[-1].set_xlabel("time $t$ (s)")
    axes[-1].set_xlim(t[0], t[-1] if t[-1] > t[0] else t[0] + 1.0)
    if title:
        fig.suptitle(title)
    return fig


def compare_responses(
    results: Mapping[str, object],
    *,
    states: Sequence[str] = ("z", "h", "theta"),
    reference: Mapping[str, object] | bool | None = None,
    r_names: Sequence[str | None] | None = None,
    forces: bool = True,
    fig: Figure | None = None,
    title: str | None = None,
    figsize: tuple[float, float] | None = None,
) -> Figure:
    """Overlay several runs (e.g. two vehicles, two controllers) on one set of panels.

    Each run gets one colour; in the force panel its left rotor is solid and
    its right rotor dash-dotted. References (dashed black) are those of the
    first run that has one.

    Parameters
    ----------
    results : mapping of str to SimResult
        Legend label -> run, in drawing order.
    states, reference, r_names, forces, fig, title, figsize
        As in :func:`plot_response`.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(results, Mapping) or len(results) == 0:
        raise ValueError("results must be a non-empty mapping label -> SimResult")
    for res in results.values():
        _check_result(res)
    states = _check_states(states)
    nrows = len(states) + (1 if forces else 0)
    if nrows == 0:
        raise ValueError("nothing to plot: give at least one state or forces=True")
    fig, axes = _new_figure(fig, nrows, figsize or (8.0, max(3.0, 1.5 * nrows)))
    refs: dict[str, tuple[np.ndarray, np.ndarray]] = {}
    for res in results.values():
        for name, values in reference_series(res, reference, r_names=r_names).items():
            refs.setdefault(name, (np.asarray(res.t, dtype=float), values))
    t_min = min(float(res.t[0]) for res in results.values())
    t_max = max(float(res.t[-1]) for res in results.values())
    for ax, name in zip(axes, states, strict=False):
        symbol, _, factor = STATE_LABELS[name]
        for k, (label, res) in enumerate(results.items()):
            ax.plot(res.t, factor * res.x[:, _STATE_INDEX[name]], color=f"C{k}", label=label)
        if name in refs:
            t_ref, values = refs[name]
            ax.plot(t_ref, factor * values, **_REF_STYLE, label=f"{symbol} reference")
        ax.set_ylabel(axis_label(name))
        ax.grid(True, alpha=0.4)
    if states:
        axes[0].legend(loc="best", fontsize="small")
    if forces:
        ax = axes[-1]
        f_maxes: set[float] = set()
        for k, (label, res) in enumerate(results.items()):
            plot_rotor_forces(ax, res, limits=False, hover=False, label_prefix=f"{label}: ",
                              colors=(f"C{k}", f"C{k}"), linestyles=("-", "-."))
            if getattr(res, "params", None) is not None:
                f_maxes.add(res.params.f_max)
        ax.axhline(0.0, **_LIMIT_STYLE, gid="limit-low")
        for f_max in sorted(f_maxes):
            ax.axhline(f_max, **_LIMIT_STYLE, gid="limit-high", label=f"limit {f_max:.4g} N")
        ax.legend(loc="best", fontsize="x-small", ncols=2)
    axes[-1].set_xlabel("time $t$ (s)")
    axes[-1].set_xlim(t_min, t_max if t_max > t_min else t_min + 1.0)
    if title:
        fig.suptitle(title)
    return fig


def plot_linear_vs_nonlinear(
    t,
    y_lin,
    result,
    state: str,
    *,
    equilibrium: float = 0.0,
    ax: Axes | None = None,
    labels: tuple[str, str] = ("linear model", "nonlinear simulation"),
) -> Axes:
    """Overlay a linear-model response on the nonlinear simulation of one state.

    Parameters
    ----------
    t : array_like, shape (m,)
        Times of the linear response, s (e.g. ``resp.time`` of
        ``control.forced_response``).
    y_lin : array_like, shape (m,)
        Linear response of ``state`` in SI units (radians for angles) -- a
        deviation from the equilibrium, as linear models give it.
    result : SimResult
        The nonlinear run.
    state : str
        Which state ``y_lin`` is (``"h"``, ``"theta"``, ...).
    equilibrium : float, optional
        Equilibrium value added to ``y_lin`` (SI units), so both curves are absolute.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.
    labels : pair of str, optional
        Legend labels of the linear and nonlinear curves.

    Returns
    -------
    matplotlib.axes.Axes
    """
    _check_result(result)
    _check_state_name(state)
    t = np.asarray(t, dtype=float).reshape(-1)
    y = np.asarray(y_lin, dtype=float).reshape(-1)
    if t.shape != y.shape:
        raise ValueError(f"t and y_lin must have the same length, got {t.size} and {y.size}")
    if ax is None:
        _, ax = plt.subplots(figsize=(8.0, 3.0), layout="constrained")
    _, _, factor = STATE_LABELS[state]
    ax.plot(result.t, factor * result.x[:, _STATE_INDEX[state]], color="C0", linewidth=2.5,
            alpha=0.6, label=labels[1])
    ax.plot(t, factor * (y + equilibrium), color="C3", linestyle="--", label=labels[0])
    ax.set_xlabel("time $t$ (s)")
    ax.set_ylabel(axis_label(state))
    ax.grid(True, alpha=0.4)
    ax.legend(loc="best", fontsize="small")
    return ax
