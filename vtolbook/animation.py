"""Drawing the planar VTOL and animating a simulation.

:func:`draw_vehicle` draws the vehicle -- centre pod, arm, two rotors and a
thrust arrow on each rotor -- and returns a :class:`VehicleArtists` whose
:meth:`~VehicleArtists.update` moves the same artists to a new state, so an
animation never redraws from scratch. :func:`animate` turns a
:class:`~vtolbook.dynamics.SimResult` into an HTML/JavaScript player that works
in JupyterLab and in a static HTML page; :func:`snapshot` draws the vehicle at
a few instants on one axes (a strobe picture for printed pages).

Geometry (DESIGN.md, at the repository root): the rotors sit at
``p_l = (z - d cos(theta), h - d sin(theta))`` and
``p_r = (z + d cos(theta), h + d sin(theta))``; thrust acts along the body's up
axis ``(-sin(theta), cos(theta))``. A thrust arrow of length ``1.5 d`` means
``f_max`` (see :func:`thrust_scale`). The left rotor and its arrow are blue,
the right rotor orange, as in :func:`vtolbook.plotting.plot_rotor_forces`.

Setting the environment variable ``VTOLBOOK_TESTING=1`` makes :func:`animate`
render at most :data:`TESTING_MAX_FRAMES` frames, so notebook tests run fast;
it changes nothing else.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from tempfile import TemporaryDirectory

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
from IPython.display import HTML
from matplotlib.animation import FuncAnimation, HTMLWriter
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Ellipse, FancyArrow, Polygon
from matplotlib.text import Text

from vtolbook.params import VTOLParams
from vtolbook.plotting import LEFT_COLOR, RIGHT_COLOR, _check_result, reference_series

__all__ = [
    "TESTING_ENV_VAR",
    "TESTING_MAX_FRAMES",
    "VehicleArtists",
    "rotor_positions",
    "thrust_scale",
    "draw_vehicle",
    "frame_indices",
    "Trajectory",
    "trajectory",
    "animate",
    "jshtml",
    "snapshot",
]

#: Environment variable that, set to ``1``, shortens animations (notebook tests).
TESTING_ENV_VAR = "VTOLBOOK_TESTING"
#: Frame budget of :func:`animate` when ``VTOLBOOK_TESTING=1``.
TESTING_MAX_FRAMES = 8

#: Length of the thrust arrow at ``f_max``, in arm lengths ``d``.
THRUST_ARROW_AT_FMAX = 1.5

# Body-frame sizes, in arm lengths d.
_POD_HALF = 0.25  # half side of the square pod
_POD_CORNER = 0.08  # corner radius of the pod
_ROTOR_WIDTH = 0.6  # rotor disc, seen edge-on: width and height of the ellipse
_ROTOR_HEIGHT = 0.16
_LABEL_OUT = 0.5  # rotor labels sit this far outboard of the rotor centre
# Half extent of the drawn vehicle around its centre, with a full-thrust arrow, in d.
_VEHICLE_REACH = 1.0 + _ROTOR_WIDTH / 2 + THRUST_ARROW_AT_FMAX + 0.2


def _is_testing() -> bool:
    return os.environ.get(TESTING_ENV_VAR, "").strip() not in ("", "0")


def _state(x) -> np.ndarray:
    x = np.asarray(x, dtype=float).reshape(-1)
    if x.size not in (3, 6) or not np.all(np.isfinite(x)):
        raise ValueError(f"x must be a finite state (z, h, theta, ...) with 3 or 6 components, "
                         f"got {x!r}")
    return x


def _forces(u) -> np.ndarray:
    if u is None:
        return np.zeros(2)
    u = np.asarray(u, dtype=float).reshape(-1)
    if u.shape != (2,) or not np.all(np.isfinite(u)):
        raise ValueError(f"u must be two finite rotor forces (f_l, f_r) in N, got {u!r}")
    return u


def rotor_positions(x, params, *, scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Return the positions of the left and right rotor, m.

    Parameters
    ----------
    x : array_like
        State; only ``(z, h, theta)`` (the first three components) are used.
    params : VTOLParams
        The vehicle (only the arm ``d`` is used).
    scale : float, optional
        Drawing magnification of the vehicle about its centre (1: true size).

    Returns
    -------
    p_l, p_r : ndarray, shape (2,)
        ``(z -+ d cos(theta), h -+ d sin(theta))``.
    """
    z, h, theta = _state(x)[:3]
    arm = scale * params.d * np.array([math.cos(theta), math.sin(theta)])
    centre = np.array([z, h])
    return centre - arm, centre + arm


def thrust_scale(params, *, scale: float = 1.0) -> float:
    """Return the length of the thrust arrows per newton, m/N.

    ``f_max`` is drawn :data:`THRUST_ARROW_AT_FMAX` (1.5) arm lengths long.

    Parameters
    ----------
    params : VTOLParams
        The vehicle.
    scale : float, optional
        Drawing magnification of the vehicle.
    """
    return THRUST_ARROW_AT_FMAX * scale * params.d / params.f_max


def _rounded_square(half: float, radius: float, n_arc: int = 5) -> np.ndarray:
    """Outline of a square with rounded corners centred at the origin, shape (4 n_arc, 2)."""
    pts = []
    inner = half - radius
    for k, (cx, cy) in enumerate(((inner, inner), (-inner, inner), (-inner, -inner),
                                  (inner, -inner))):
        a = np.linspace(0.0, 0.5 * math.pi, n_arc) + 0.5 * math.pi * k
        pts.append(np.column_stack([cx + radius * np.cos(a), cy + radius * np.sin(a)]))
    return np.concatenate(pts)


class VehicleArtists:
    """The matplotlib artists of one drawn VTOL, movable to a new state.

    Made by :func:`draw_vehicle`; :meth:`update` changes positions only, so
    it is cheap enough for an animation.

    Attributes
    ----------
    pod : matplotlib.patches.Polygon
        The centre pod (a rounded square, side ``0.5 d``).
    arm : matplotlib.lines.Line2D
        The arm from rotor to rotor.
    rotors : tuple of matplotlib.patches.Ellipse
        Left and right rotor discs; their centres are the rotor positions.
    arrows : tuple of matplotlib.patches.FancyArrow
        Left and right thrust arrows, from the rotor centre along the body's
        up axis, :func:`thrust_scale` m per N (hidden for zero force).
    labels : tuple of matplotlib.text.Text
        "L" and "R" beside the rotors (empty if labels were not asked for).
    target : matplotlib.lines.Line2D or None
        The target marker, if one was drawn.
    params : VTOLParams
        The vehicle.
    scale : float
        Drawing magnification (1: true size).
    """

    def __init__(self, ax: Axes, params, *, scale: float = 1.0, color: str = "0.25",
                 colors: tuple[str, str] = (LEFT_COLOR, RIGHT_COLOR), alpha: float = 1.0,
                 labels: bool = True, thrust: bool = True, zorder: float = 3.0):
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive number, got {scale!r}")
        self.params = params
        self.scale = float(scale)
        self._ax = ax
        self._thrust = thrust
        self._length_per_newton = thrust_scale(params, scale=scale)
        d = self.scale * params.d
        self._d = d
        self._pod_outline = _rounded_square(_POD_HALF * d, _POD_CORNER * d)
        self.pod = Polygon(self._pod_outline, closed=True, facecolor="0.85", edgecolor=color,
                           linewidth=1.5, alpha=alpha, zorder=zorder + 0.2)
        ax.add_patch(self.pod)
        (self.arm,) = ax.plot([0.0, 0.0], [0.0, 0.0], color=color, linewidth=2.5,
                              solid_capstyle="butt", alpha=alpha, zorder=zorder)
        self.rotors = tuple(
            Ellipse((0.0, 0.0), _ROTOR_WIDTH * d, _ROTOR_HEIGHT * d, facecolor=c,
                    edgecolor=color, linewidth=1.0, alpha=alpha, zorder=zorder + 0.1)
            for c in colors
        )
        for rotor in self.rotors:
            ax.add_patch(rotor)
        self._head = 0.22 * d
        self.arrows = tuple(
            FancyArrow(0.0, 0.0, 0.0, 1.0, width=0.06 * d, head_width=0.22 * d,
                       head_length=self._head, length_includes_head=True, facecolor=c,
                       edgecolor="none", alpha=0.9 * alpha, zorder=zorder + 0.3)
            for c in colors
        )
        for arrow in self.arrows:
            ax.add_patch(arrow)
            arrow.set_visible(False)
        self.labels = tuple(
            ax.text(0.0, 0.0, text if labels else "", color=c, fontsize=9, fontweight="bold",
                    ha="center", va="center", alpha=alpha, zorder=zorder + 0.3)
            for text, c in (("L", colors[0]), ("R", colors[1]))
        )
        self.target: Line2D | None = None

    # ------------------------------------------------------------------ geometry
    def rotor_positions(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Return where the rotors of this drawing are for state ``x`` (data units)."""
        return rotor_positions(x, self.params, scale=self.scale)

    def thrust_length(self, f: float) -> float:
        """Return the drawn length of the thrust arrow for a rotor force ``f`` (N), m."""
        return self._length_per_newton * max(float(f), 0.0)

    # -------------------------------------------------------------------- update
    def update(self, x, u=None) -> tuple:
        """Move the drawing to state ``x`` with rotor forces ``u``.

        Parameters
        ----------
        x : array_like
            State (``z, h, theta`` are used), m and rad.
        u : array_like, shape (2,), optional
            Rotor forces ``(f_l, f_r)``, N; no arrows if omitted.

        Returns
        -------
        tuple of matplotlib.artist.Artist
            The artists that changed (for blitting).
        """
        x = _state(x)
        u = _forces(u)
        z, h, theta = x[:3]
        c, s = math.cos(theta), math.sin(theta)
        rot = np.array([[c, -s], [s, c]])
        self.pod.set_xy(self._pod_outline @ rot.T + (z, h))
        p_l, p_r = self.rotor_positions(x)
        self.arm.set_data([p_l[0], p_r[0]], [p_l[1], p_r[1]])
        angle = math.degrees(theta)
        up = np.array([-s, c])
        out = np.array([c, s])
        for rotor, arrow, label, p, f, side in zip(self.rotors, self.arrows, self.labels,
                                                   (p_l, p_r), u, (-1.0, 1.0), strict=True):
            rotor.set_center(p)
            rotor.set_angle(angle)
            length = self.thrust_length(f) if self._thrust else 0.0
            if length > 1e-9 * self._d:
                dx, dy = length * up
                arrow.set_data(x=p[0], y=p[1], dx=dx, dy=dy,
                               head_length=min(self._head, length))
                arrow.set_visible(True)
            else:
                arrow.set_visible(False)
            label.set_position(p + side * _LABEL_OUT * self._d * out - 0.25 * self._d * up)
        return (self.pod, self.arm, *self.rotors, *self.arrows, *self.labels)

    def set_target(self, z: float, h: float) -> Line2D:
        """Draw (or move) a target marker at ``(z, h)``, m."""
        if self.target is None:
            (self.target,) = self._ax.plot([z], [h], marker="P", markersize=12, color="tab:green",
                                           markeredgecolor="k", linestyle="none", zorder=2.5,
                                           label="target")
        else:
            self.target.set_data([z], [h])
        return self.target

    @property
    def artists(self) -> tuple:
        """All artists of the drawing."""
        extra = () if self.target is None else (self.target,)
        return (self.pod, self.arm, *self.rotors, *self.arrows, *self.labels, *extra)

    def remove(self) -> None:
        """Remove the drawing from its axes."""
        for artist in self.artists:
            artist.remove()


def draw_vehicle(
    ax: Axes,
    x,
    u=None,
    params=None,
    *,
    scale: float = 1.0,
    labels: bool = True,
    thrust: bool = True,
    alpha: float = 1.0,
    color: str = "0.25",
    ground: float | None = None,
    target: tuple[float, float] | None = None,
    zorder: float = 3.0,
) -> VehicleArtists:
    """Draw the VTOL at state ``x`` with rotor forces ``u``.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Where to draw. Use an equal aspect ratio (``ax.set_aspect("equal")``)
        for a true picture; this function does not change the axes' limits.
    x : array_like
        State ``(z, h, theta, ...)``, m and rad.
    u : array_like, shape (2,), optional
        Rotor forces ``(f_l, f_r)``, N, drawn as thrust arrows (``f_max`` is
        1.5 arm lengths); no arrows if omitted.
    params : VTOLParams, optional
        The vehicle; :meth:`VTOLParams.seed` by default.
    scale : float, optional
        Magnify the drawing about the vehicle's centre (1: true size).
    labels : bool, optional
        Mark the rotors "L" and "R".
    thrust : bool, optional
        Draw the thrust arrows.
    alpha : float, optional
        Opacity (strobe pictures fade earlier instants).
    color : str, optional
        Colour of the pod outline and the arm.
    ground : float, optional
        Altitude of a ground line to draw, m.
    target : (float, float), optional
        Position ``(z, h)`` of a target marker, m.
    zorder : float, optional
        Drawing order of the vehicle.

    Returns
    -------
    VehicleArtists
        Handles to the artists; ``update(x, u)`` moves them.

    Examples
    --------
    >>> import matplotlib.pyplot as plt
    >>> from vtolbook.params import VTOLParams
    >>> fig, ax = plt.subplots()
    >>> v = draw_vehicle(ax, [0, 1, 0.3], [6, 8], VTOLParams.controlbook())
    >>> v.update([0.1, 1, 0.2], [7, 7])  # doctest: +ELLIPSIS
    (...)
    """
    if params is None:
        from vtolbook.params import VTOLParams

        params = VTOLParams.seed()
    vehicle = VehicleArtists(ax, params, scale=scale, color=color, alpha=alpha, labels=labels,
                             thrust=thrust, zorder=zorder)
    vehicle.update(x, u)
    if ground is not None:
        ax.axhline(ground, color="saddlebrown", linewidth=2.0, zorder=1, label="ground")
    if target is not None:
        vehicle.set_target(*target)
    return vehicle


# ---------------------------------------------------------------------- animation
def frame_indices(t, *, fps: float = 20.0, max_frames: int = 150) -> np.ndarray:
    """Return the sample indices an animation shows.

    At most ``fps`` frames per simulated second and at most ``max_frames`` in
    all, spread evenly over the run; the first and the last sample are always
    shown.

    Parameters
    ----------
    t : array_like, shape (n,)
        Sample times, s (increasing).
    fps : float, optional
        Highest frame rate, frames per simulated second.
    max_frames : int, optional
        Frame budget.

    Returns
    -------
    ndarray of int
        Increasing indices into ``t``.
    """
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size == 0:
        raise ValueError("no samples to animate")
    if not (math.isfinite(fps) and fps > 0):
        raise ValueError(f"fps must be a positive number, got {fps!r}")
    if int(max_frames) < 1:
        raise ValueError(f"max_frames must be at least 1, got {max_frames!r}")
    span = float(t[-1] - t[0])
    n_frames = min(int(max_frames), t.size, int(math.floor(span * fps + 1e-9)) + 1)
    if n_frames <= 1:
        return np.array([0]) if t.size == 1 or span == 0 else np.array([0, t.size - 1])
    targets = np.linspace(t[0], t[-1], n_frames)
    idx = np.clip(np.searchsorted(t, targets), 0, t.size - 1)
    # pick the nearer of the two neighbours
    left = np.clip(idx - 1, 0, t.size - 1)
    idx = np.where(np.abs(t[left] - targets) <= np.abs(t[idx] - targets), left, idx)
    return np.unique(idx)


def _nice_scale(ratio: float) -> float:
    """Smallest of 1, 2, 5, 10, 20, ... that is at least ``ratio``."""
    if ratio <= 1.0:
        return 1.0
    exp = math.floor(math.log10(ratio))
    for m in (1.0, 2.0, 5.0, 10.0):
        if m * 10**exp >= ratio * (1 - 1e-12):
            return m * 10**exp
    return 10.0 ** (exp + 1)  # pragma: no cover


def _fit_limits(zs, hs, reach: float, box_aspect: float):
    """Equal-aspect limits around points, with ``reach`` of room, matching ``box_aspect`` = h/w."""
    z0, z1 = float(np.min(zs)) - reach, float(np.max(zs)) + reach
    h0, h1 = float(np.min(hs)) - reach, float(np.max(hs)) + reach
    width, height = z1 - z0, h1 - h0
    if height / width < box_aspect:
        extra = box_aspect * width - height
        h0, h1 = h0 - extra / 2, h1 + extra / 2
    else:
        extra = height / box_aspect - width
        z0, z1 = z0 - extra / 2, z1 + extra / 2
    return (z0, z1), (h0, h1)


def _style_plane(ax: Axes) -> None:
    """Equal-aspect (z, h) axes in metres with a light grid."""
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("z (m)")
    ax.set_ylabel("h (m)")
    ax.grid(True, alpha=0.3)


class _PixelBackground(Artist):
    """A pre-rendered RGBA picture of the whole figure, drawn pixel for pixel (no resampling)."""

    def __init__(self, rgba: np.ndarray):
        super().__init__()
        # rows top to bottom as rendered; draw_image wants them bottom to top (and writeable)
        self._rgba = np.ascontiguousarray(rgba[::-1])
        self.set_zorder(-1)

    def draw(self, renderer) -> None:
        """Copy the picture to the canvas."""
        gc = renderer.new_gc()
        renderer.draw_image(gc, 0, 0, self._rgba)
        gc.restore()


@dataclass(frozen=True)
class Trajectory:
    """A prescribed motion of the vehicle, shaped like a :class:`~vtolbook.dynamics.SimResult`.

    What :func:`trajectory` returns and :func:`animate` and :func:`snapshot` accept: the
    vehicle follows ``z(t), h(t), theta(t)`` because we say so, not because a simulation
    found it (BYU homework F.2).

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times, s.
    x : ndarray, shape (n, 6)
        State ``(z, h, theta, zdot, hdot, thetadot)``; the rates are numerical derivatives
        (``numpy.gradient``) of the prescribed positions.
    u : ndarray, shape (n, 2)
        Rotor forces ``(f_l, f_r)`` drawn as thrust arrows, N.
    params : VTOLParams
        The vehicle drawn.
    r : None
        No reference (for the interface of ``SimResult``).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    params: VTOLParams
    r: None = None


def _samples(name: str, value, t: np.ndarray, width: int = 1) -> np.ndarray:
    """Evaluate a prescribed signal at ``t``: a constant, an array of len(t) or a function of t."""
    n = t.size
    if callable(value):
        try:
            out = np.asarray(value(t), dtype=float)
        except (TypeError, ValueError):
            out = np.array([np.asarray(value(float(tk)), dtype=float) for tk in t])
        if width == 1 and out.ndim == 0:     # f(t) = constant written as a function
            out = np.full(n, float(out))
        if width > 1 and out.shape == (width, n):
            out = out.T
    else:
        out = np.asarray(value, dtype=float)
        if out.ndim == 0 or (width > 1 and out.shape == (width,)):
            out = np.broadcast_to(out, (n,) if width == 1 else (n, width)).copy()
    shape = (n,) if width == 1 else (n, width)
    if out.shape != shape:
        raise ValueError(f"{name} must be a number, an array of shape {shape} or a function of t "
                         f"returning one; got shape {out.shape}")
    if not np.all(np.isfinite(out)):
        raise ValueError(f"{name} has non-finite values (NaN or inf) at some times")
    return out


def trajectory(params: VTOLParams, t, z=0.0, h=0.0, theta=0.0, forces=None) -> Trajectory:
    """Build a prescribed motion ``z(t), h(t), theta(t)`` to draw or animate.

    Parameters
    ----------
    params : VTOLParams
        The vehicle to draw.
    t : array_like, shape (n,)
        Sample times, s, increasing (e.g. ``np.arange(0, 10, 0.05)``).
    z, h : float, array_like of shape (n,), or callable
        Horizontal position and altitude of the pod centre, m: a constant, the samples at
        ``t``, or a function of time (vectorized ``f(t_array)`` or scalar ``f(t)``).
    theta : float, array_like of shape (n,), or callable
        Pitch angle, rad (counter-clockwise, right rotor up), in the same forms.
    forces : array_like of shape (2,) or (n, 2), or callable, optional
        Rotor forces ``(f_l, f_r)`` for the thrust arrows, N; default the hover forces.

    Returns
    -------
    Trajectory

    Raises
    ------
    ValueError
        If ``t`` is not an increasing 1-D array of at least two times, or a signal has the
        wrong shape or non-finite values (the message names the signal).

    Examples
    --------
    >>> import numpy as np
    >>> from vtolbook import VTOLParams
    >>> t = np.linspace(0.0, 4.0, 81)
    >>> traj = trajectory(VTOLParams.controlbook(), t, z=lambda t: np.sin(t), theta=0.1)
    >>> traj.x.shape, traj.u.shape
    ((81, 6), (81, 2))
    """
    if not isinstance(params, VTOLParams):
        raise TypeError(f"params must be a VTOLParams, got {type(params).__name__}")
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or not np.all(np.diff(t) > 0) or not np.all(np.isfinite(t)):
        raise ValueError(f"t must be an increasing 1-D array of at least two finite times, "
                         f"got shape {t.shape}")
    q = np.column_stack([_samples("z", z, t), _samples("h", h, t), _samples("theta", theta, t)])
    x = np.column_stack([q, np.gradient(q, t, axis=0)])
    u = _samples("forces", params.hover_rotor_forces if forces is None else forces, t, width=2)
    return Trajectory(t=t, x=x, u=u, params=params)



#: A ``<link rel="stylesheet">`` to another host (matplotlib's HTML player adds one).
_REMOTE_STYLESHEET = re.compile(r'<link\s+rel="stylesheet"\s+href="https?://[^"]*"\s*/?>\s*')


def animate(
    result,
    t=None,
    *,
    z=0.0,
    h=0.0,
    theta=0.0,
    forces=None,
    fps: float = 20.0,
    max_frames: int = 150,
    trail: bool = True,
    follow: bool | float = False,
    limits: tuple[tuple[float, float], tuple[float, float]] | None = None,
    title: str | None = None,
    r_names: Sequence[str | None] | None = None,
    ground: float | None = None,
    scale: float | None = None,
    figsize: tuple[float, float] = (6.0, 4.5),
    dpi: float = 80.0,
) -> HTML:
    """Animate a simulation, or a prescribed motion, as an HTML/JavaScript player.

    Two ways to call it: ``animate(result)`` with a :class:`~vtolbook.dynamics.SimResult` (or a
    :class:`Trajectory`), or ``animate(params, t, z=..., h=..., theta=...)`` with the motion
    prescribed as constants, arrays or functions of time (see :func:`trajectory`).

    The frames are rendered once with matplotlib and embedded in the page
    (matplotlib's ``HTMLWriter``, as ``FuncAnimation.to_jshtml`` does; nothing
    is shown as a stray static figure), so the player works in JupyterLab, in a
    static HTML export and without a running kernel. It plays in real time:
    frames are spread evenly over the run and shown at the matching rate.

    Parameters
    ----------
    result : SimResult, Trajectory or VTOLParams
        The run (``t``, ``x``, ``u``, ``params``; ``r`` optional), or the vehicle of a
        prescribed motion.
    t : array_like, optional
        With a ``VTOLParams``: the sample times of the prescribed motion, s.
    z, h, theta, forces : optional
        With a ``VTOLParams``: the prescribed signals, as in :func:`trajectory` (m, m, rad, N).
    fps : float, optional
        Highest frame rate, frames per simulated second.
    max_frames : int, optional
        Frame budget; long runs are decimated to it. A frame costs about
        10-20 ms to render (150 frames, a 20 s run at the default settings,
        take 2-4 s). ``VTOLBOOK_TESTING=1`` lowers it to :data:`TESTING_MAX_FRAMES`.
    trail : bool, optional
        Draw the path of the pod centre so far.
    follow : bool or float, optional
        ``False``: fixed axes holding the whole trajectory. ``True`` or a
        width in m: a window of that width (default 12 arm lengths) that
        follows the vehicle. Following redraws the axes for every frame and
        renders about 2-3 times slower.
    limits : ((z0, z1), (h0, h1)), optional
        Fixed axis limits, m (overrides the automatic ones).
    title : str, optional
        Axes title.
    r_names : sequence of str, optional
        What the columns of ``result.r`` are (default ``("z", "h", "theta")``).
        A ``z`` and/or ``h`` reference is shown as a target marker (or a
        line when only one of them is given).
    ground : float, optional
        Altitude of a ground line, m.
    scale : float, optional
        Drawing magnification of the vehicle. By default 1, or -- when the
        trajectory is much larger than the vehicle (a fall, a long flight) --
        the smallest of 2, 5, 10, 20, ... that keeps the vehicle visible; the
        picture then says so.
    figsize : (float, float), optional
        Figure size, inches.
    dpi : float, optional
        Resolution of the frames.

    Returns
    -------
    IPython.display.HTML
        The player; its ``data`` attribute is the HTML text.

    Raises
    ------
    ValueError
        For an empty or malformed result, bad prescribed signals or bad frame settings.
    """
    if isinstance(result, VTOLParams):
        if t is None:
            raise TypeError("animate(params, t, z=..., h=..., theta=...) needs the times t")
        result = trajectory(result, t, z=z, h=h, theta=theta, forces=forces)
    elif t is not None:
        raise TypeError("animate(result) takes no t: pass the times with animate(params, t, ...)")
    _check_result(result)
    t = np.asarray(result.t, dtype=float)
    x = np.asarray(result.x, dtype=float)
    u = np.asarray(result.u, dtype=float)
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(u))):
        raise ValueError("result contains non-finite states or forces; nothing to animate")
    params = result.params
    budget = min(int(max_frames), TESTING_MAX_FRAMES) if _is_testing() else int(max_frames)
    idx = frame_indices(t, fps=fps, max_frames=budget)

    zs, hs = x[:, 0], x[:, 1]
    d = params.d
    span = max(float(np.ptp(zs)), float(np.ptp(hs)))
    if scale is None:
        scale = 1.0 if follow else _nice_scale(span / (25.0 * d))
    window = None
    if follow:
        window = 12.0 * d * scale if follow is True else float(follow)
        if not (math.isfinite(window) and window > 0):
            raise ValueError(f"follow must be True, False or a positive width in m, got {follow!r}")
    refs = reference_series(result, None, r_names=r_names)
    ref_z, ref_h = refs.get("z"), refs.get("h")

    fig = Figure(figsize=figsize, dpi=dpi)  # not a pyplot figure: nothing stray to close
    left, right, bottom, top = 0.13, 0.97, 0.12, 0.92
    fig.subplots_adjust(left=left, right=right, bottom=bottom, top=top)
    ax = fig.add_subplot()
    box_aspect = (figsize[1] * (top - bottom)) / (figsize[0] * (right - left))
    if window is not None:
        half_w, half_h = window / 2, box_aspect * window / 2
    elif limits is not None:
        (z0, z1), (h0, h1) = limits
        ax.set_xlim(z0, z1)
        ax.set_ylim(h0, h1)
    else:
        pts_z = [zs] + ([ref_z] if ref_z is not None else [])
        pts_h = [hs] + ([ref_h] if ref_h is not None else [])
        if ground is not None:
            pts_h.append(np.array([ground]))
        reach = _VEHICLE_REACH * scale * d
        zl, hl = _fit_limits(np.concatenate(pts_z), np.concatenate(pts_h),
                             reach + 0.05 * span, box_aspect)
        ax.set_xlim(*zl)
        ax.set_ylim(*hl)
    _style_plane(ax)
    if title:
        ax.set_title(title)
    if ground is not None:
        ax.axhline(ground, color="saddlebrown", linewidth=2.0, zorder=1)
    if scale != 1.0:
        ax.text(0.98, 0.02, f"vehicle drawn {scale:g}x its size", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8, color="0.3")
    if window is None:
        # Fixed axes: render axes, ticks, grid and labels once and show that picture behind
        # the moving artists; each frame then draws only the vehicle (4x faster).
        buffer = BytesIO()
        with matplotlib.rc_context({"savefig.bbox": None, "savefig.transparent": False}):
            fig.savefig(buffer, format="rgba", dpi=fig.dpi)
        width = int(fig.bbox.width)  # the Agg renderer truncates the size in pixels
        background = np.frombuffer(buffer.getvalue(), dtype=np.uint8).reshape(-1, width, 4)
        for artist in ax.get_children():
            artist.set_visible(False)
        ax.set_axis_off()
        fig.add_artist(_PixelBackground(background))

    vehicle = VehicleArtists(ax, params, scale=scale)
    trail_line = ax.plot([], [], color="0.5", linewidth=1.0, zorder=2)[0] if trail else None
    marker = None
    if ref_z is not None and ref_h is not None:
        marker = vehicle.set_target(ref_z[0], ref_h[0])
    elif ref_z is not None:
        marker = ax.axvline(ref_z[0], color="tab:green", linestyle="--", zorder=1.5)
    elif ref_h is not None:
        marker = ax.axhline(ref_h[0], color="tab:green", linestyle="--", zorder=1.5)
    time_text: Text = ax.text(0.02, 0.96, "", transform=ax.transAxes, ha="left", va="top",
                              fontsize=10, family="monospace",
                              bbox={"facecolor": "white", "alpha": 0.8, "edgecolor": "none"})

    def draw_frame(k: int):
        i = int(idx[k])
        changed = list(vehicle.update(x[i], u[i]))
        if trail_line is not None:
            trail_line.set_data(zs[: i + 1], hs[: i + 1])
            changed.append(trail_line)
        if marker is not None:
            if ref_z is not None and ref_h is not None:
                marker.set_data([ref_z[i]], [ref_h[i]])
            elif ref_z is not None:
                marker.set_xdata([ref_z[i], ref_z[i]])
            else:
                marker.set_ydata([ref_h[i], ref_h[i]])
            changed.append(marker)
        if window is not None:
            ax.set_xlim(zs[i] - half_w, zs[i] + half_w)
            ax.set_ylim(hs[i] - half_h, hs[i] + half_h)
        time_text.set_text(f"t = {t[i]:6.2f} s")
        changed.append(time_text)
        return changed

    interval_ms = 1000.0 * (t[idx[-1]] - t[idx[0]]) / (len(idx) - 1) if len(idx) > 1 else 100.0
    anim = FuncAnimation(fig, draw_frame, frames=len(idx), interval=interval_ms, repeat=False,
                         blit=False)
    writer = HTMLWriter(fps=1000.0 / interval_ms, embed_frames=True, default_mode="once")
    with TemporaryDirectory() as tmp:
        path = Path(tmp, "animation.html")
        # frames at the figure's own dpi, whatever savefig.dpi says (the background is in pixels)
        anim.save(str(path), writer=writer, dpi=fig.dpi,
                  savefig_kwargs={"pil_kwargs": {"compress_level": 1}})
        html = path.read_text()
    # matplotlib's player links Font Awesome from a CDN for its button icons: a request to
    # another host, which fails offline (JupyterLab ships the same icon font itself)
    html = _REMOTE_STYLESHEET.sub("", html)
    return HTML(html + _repaint_when_visible(html))


def jshtml(anim: FuncAnimation, **kwargs) -> str:
    """Return ``anim.to_jshtml(**kwargs)`` without its link to another host.

    matplotlib's HTML player links the Font Awesome stylesheet for its button icons from a
    CDN (``maxcdn.bootstrapcdn.com``): a request to another host, which fails offline and
    which the book must not make. JupyterLab ships the same icon font, so the buttons keep
    their icons there.

    Parameters
    ----------
    anim : matplotlib.animation.FuncAnimation
        The animation.
    **kwargs
        Passed to ``to_jshtml`` (``fps``, ``embed_frames``, ``default_mode``).

    Returns
    -------
    str
        The player's HTML, for ``IPython.display.HTML``.
    """
    if not isinstance(anim, FuncAnimation):
        raise TypeError(f"jshtml needs a matplotlib FuncAnimation, got {type(anim).__name__}")
    return _REMOTE_STYLESHEET.sub("", anim.to_jshtml(**kwargs))


# JupyterLab's windowed notebook renders an output that arrives while its cell is off
# screen (e.g. during "Run All") with a 0x0 frame image that never repaints; re-setting
# the image's src when the player first scrolls into view makes it paint. Harmless in a
# static page, where the player is visible anyway.
_REPAINT_SCRIPT = """<script>
(function () {
  var img = document.getElementById("%s");
  if (!img || !("IntersectionObserver" in window)) { return; }
  var seen = new IntersectionObserver(function (entries) {
    entries.forEach(function (entry) {
      if (entry.isIntersecting) {
        var src = img.src; img.removeAttribute("src"); img.src = src; seen.disconnect();
      }
    });
  });
  seen.observe(img.parentElement);
})();
</script>
"""


def _repaint_when_visible(html: str) -> str:
    """Return the script that repaints the player's frame image when it becomes visible."""
    match = re.search(r'<img id="(_anim_img[0-9a-f]+)"', html)
    return _REPAINT_SCRIPT % match.group(1) if match else ""


def snapshot(
    result,
    times: Sequence[float] | int = 5,
    ax: Axes | None = None,
    *,
    trail: bool = True,
    thrust: bool = True,
    scale: float | None = None,
    title: str | None = None,
    r_names: Sequence[str | None] | None = None,
) -> Axes:
    """Draw the vehicle at several instants of a run on one axes (a strobe picture).

    Earlier instants are drawn fainter; each copy is labelled with its time.

    Parameters
    ----------
    result : SimResult
        The run.
    times : sequence of float or int, optional
        Instants to draw, s (each snapped to the nearest sample), or a
        number of instants spread evenly over the run.
    ax : matplotlib.axes.Axes, optional
        Where to draw; a new figure by default.
    trail : bool, optional
        Draw the path of the pod centre.
    thrust : bool, optional
        Draw the thrust arrows.
    scale : float, optional
        Drawing magnification of the vehicle (automatic by default, see :func:`animate`).
    title : str, optional
        Axes title.
    r_names : sequence of str, optional
        What the columns of ``result.r`` are; a ``(z, h)`` reference is marked
        at the last instant.

    Returns
    -------
    matplotlib.axes.Axes
    """
    _check_result(result)
    t = np.asarray(result.t, dtype=float)
    x = np.asarray(result.x, dtype=float)
    u = np.asarray(result.u, dtype=float)
    params = result.params
    if isinstance(times, int | np.integer):
        if times < 1:
            raise ValueError(f"need at least one instant, got {times}")
        sample_times = np.linspace(t[0], t[-1], int(times))
    else:
        sample_times = np.asarray(times, dtype=float).reshape(-1)
        if sample_times.size == 0:
            raise ValueError("times is empty: give the instants to draw, s")
        if np.any(sample_times < t[0] - 1e-9) or np.any(sample_times > t[-1] + 1e-9):
            raise ValueError(f"times must lie in the run, [{t[0]:g}, {t[-1]:g}] s; "
                             f"got {sample_times}")
    idx = np.unique(np.abs(t[None, :] - sample_times[:, None]).argmin(axis=1))
    if ax is None:
        _, ax = plt.subplots(figsize=(8.0, 4.5), layout="constrained")
    span = max(float(np.ptp(x[idx, 0])), float(np.ptp(x[idx, 1])), float(np.ptp(x[:, 0])),
               float(np.ptp(x[:, 1])))
    if scale is None:
        scale = _nice_scale(span / (25.0 * params.d))
    if trail:
        ax.plot(x[:, 0], x[:, 1], color="0.6", linewidth=1.0, zorder=1, label="path")
    n = len(idx)
    up_offset = 0.55 * scale * params.d
    labelled: list[np.ndarray] = []
    for k, i in enumerate(idx):
        alpha = 1.0 if n == 1 else 0.3 + 0.7 * k / (n - 1)
        draw_vehicle(ax, x[i], u[i] if thrust else None, params, scale=scale, alpha=alpha,
                     labels=(k == n - 1), zorder=3 + k)
        # a time label per copy, unless an earlier copy sits (almost) on the same spot
        if all(np.hypot(*(x[i, :2] - q)) > up_offset for q in labelled):
            labelled.append(x[i, :2])
            ax.annotate(f"{t[i]:.3g} s", (x[i, 0], x[i, 1] - up_offset), ha="center",
                        va="top", fontsize=8, color="0.2", zorder=10)
    refs = reference_series(result, None, r_names=r_names)
    if "z" in refs and "h" in refs:
        i = idx[-1]
        ax.plot([refs["z"][i]], [refs["h"][i]], marker="P", markersize=12, color="tab:green",
                markeredgecolor="k", linestyle="none", zorder=2.5, label="target")
    reach = _VEHICLE_REACH * scale * params.d
    pts_z = x[:, 0] if trail else x[idx, 0]
    pts_h = x[:, 1] if trail else x[idx, 1]
    fig_w, fig_h = ax.figure.get_size_inches()
    pos = ax.get_position()
    zl, hl = _fit_limits(pts_z, pts_h, reach, (pos.height * fig_h) / (pos.width * fig_w))
    ax.set_xlim(*zl)
    ax.set_ylim(*hl)
    _style_plane(ax)
    if scale != 1.0:
        ax.text(0.98, 0.02, f"vehicle drawn {scale:g}x its size", transform=ax.transAxes,
                ha="right", va="bottom", fontsize=8, color="0.3")
    if title:
        ax.set_title(title)
    return ax
