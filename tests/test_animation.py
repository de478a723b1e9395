"""Tests of vtolbook.animation: the vehicle drawing, frame decimation, the HTML player."""

from __future__ import annotations

import math
import re

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from IPython.display import HTML  # noqa: E402
from matplotlib.animation import HTMLWriter  # noqa: E402
from matplotlib.patches import Ellipse, Polygon  # noqa: E402

from vtolbook import animation  # noqa: E402
from vtolbook.animation import (  # noqa: E402
    TESTING_ENV_VAR,
    TESTING_MAX_FRAMES,
    animate,
    draw_vehicle,
    frame_indices,
    rotor_positions,
    snapshot,
    thrust_scale,
)
from vtolbook.dynamics import SimResult, simulate  # noqa: E402
from vtolbook.params import VTOLParams  # noqa: E402

FRAME_RE = re.compile(r'frames\[(\d+)\] = "data:image/png;base64,')


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture
def params():
    return VTOLParams.controlbook()


@pytest.fixture
def ax():
    fig, ax = plt.subplots()
    ax.set_aspect("equal")
    return ax


class RecordingWriter(HTMLWriter):
    """matplotlib's HTMLWriter that also records what each saved frame shows.

    For every frame grabbed: the drawn pod centre, the two rotor centres, the axes limits,
    the target marker's position (if any) and the time label, read from the figure's artists
    at the moment the frame is rendered.
    """

    frames: list[dict] = []

    def grab_frame(self, **savefig_kwargs):
        ax = self.fig.axes[0]
        pod = next(p for p in ax.patches if type(p) is Polygon)
        rotors = [p for p in ax.patches if type(p) is Ellipse]
        target = [line for line in ax.lines if line.get_marker() == "P"]
        clock = [t.get_text() for t in ax.texts if t.get_text().startswith("t = ")]
        RecordingWriter.frames.append({
            "pod": pod.get_xy()[:-1].mean(axis=0),
            "rotors": np.array([r.center for r in rotors]),
            "xlim": ax.get_xlim(), "ylim": ax.get_ylim(),
            "target": np.array(target[0].get_xydata()[0]) if target else None,
            "t": float(clock[0].split()[2]) if clock else None,
        })
        super().grab_frame(**savefig_kwargs)


@pytest.fixture
def recorded(monkeypatch):
    """The frames animate() saves, as RecordingWriter records them (a fresh list per test)."""
    RecordingWriter.frames = []
    monkeypatch.setattr(animation, "HTMLWriter", RecordingWriter)
    return RecordingWriter.frames


def frame_images(html):
    """The embedded frames of a player, in order, as their base64 PNG text."""
    return re.findall(r'frames\[\d+\] = "data:image/png;base64,([^"]*)"', html)


def drawn_pitch(frame):
    """The pitch angle of a recorded frame, from its two rotor centres (rad)."""
    (zl, hl), (zr, hr) = frame["rotors"]
    return math.atan2(hr - hl, zr - zl)


def synthetic_result(params, t_final=2.0, dt=0.01, r=None):
    """A run with known states: a slow climb and a pitch oscillation."""
    t = np.arange(int(round(t_final / dt)) + 1) * dt
    x = np.zeros((t.size, 6))
    x[:, 0] = 0.2 * t
    x[:, 1] = 0.1 * t
    x[:, 2] = 0.3 * np.sin(t)
    u = np.tile(params.hover_rotor_forces, (t.size, 1))
    return SimResult(t=t, x=x, u=u, r=r, params=params)


def arrow_extent(arrow, theta):
    """Measure a drawn FancyArrow along the body's up axis, from its polygon alone.

    Returns the centre of the stem's base, the tip, and the largest distance of any
    vertex from the line through the base along the up axis (small for an arrow that
    points along that axis, about its length for one that does not).
    """
    verts = arrow.get_xy()
    up = np.array([-math.sin(theta), math.cos(theta)])
    side = np.array([math.cos(theta), math.sin(theta)])
    along = verts @ up
    base = verts[np.isclose(along, along.min(), atol=1e-12)].mean(axis=0)
    tip = verts[np.argmax(along)]
    spread = np.max(np.abs((verts - base) @ side))
    return base, tip, spread


# ---------------------------------------------------------------- geometry of the drawing
def test_rotor_positions_follow_the_convention_for_a_tilted_vehicle(params):
    theta = math.radians(30)
    p_l, p_r = rotor_positions([1.0, 2.0, theta], params)
    d = params.d
    np.testing.assert_allclose(p_l, [1.0 - d * math.cos(theta), 2.0 - d * math.sin(theta)])
    np.testing.assert_allclose(p_r, [1.0 + d * math.cos(theta), 2.0 + d * math.sin(theta)])
    assert p_r[1] > p_l[1]  # positive theta: right rotor up


def test_drawn_rotors_sit_at_p_l_and_p_r(ax, params):
    theta = math.radians(30)
    x = [0.5, 1.0, theta, 0, 0, 0]
    v = draw_vehicle(ax, x, [5.0, 5.0], params)
    p_l, p_r = rotor_positions(x, params)
    np.testing.assert_allclose(v.rotors[0].center, p_l)
    np.testing.assert_allclose(v.rotors[1].center, p_r)
    assert v.rotors[1].center[1] > v.rotors[0].center[1]
    assert v.rotors[0].angle == pytest.approx(30.0)
    np.testing.assert_allclose(v.arm.get_xydata(), [p_l, p_r])
    # the pod is centred on (z, h) and turned by theta
    pod = v.pod.get_xy()
    np.testing.assert_allclose(pod[:-1].mean(axis=0), [0.5, 1.0], atol=1e-12)
    assert pod[:-1].max(axis=0)[0] - pod[:-1].min(axis=0)[0] > 0.5 * params.d  # rotated square


def test_thrust_arrow_length_is_proportional_to_force(ax, params):
    x = [0.0, 0.0, 0.0]
    v = draw_vehicle(ax, x, [2.0, 4.0], params)

    def length(arrow):
        base, tip, _ = arrow_extent(arrow, 0.0)
        return np.linalg.norm(tip - base)

    assert length(v.arrows[1]) == pytest.approx(2 * length(v.arrows[0]), rel=1e-9)
    assert length(v.arrows[0]) == pytest.approx(2.0 * thrust_scale(params), rel=1e-9)
    # doubling the force doubles the length
    short = length(v.arrows[0])
    v.update(x, [4.0, 4.0])
    assert length(v.arrows[0]) == pytest.approx(2 * short, rel=1e-9)


def test_full_thrust_is_one_and_a_half_arm_lengths_along_body_up(ax, params):
    theta = math.radians(30)
    x = [0.0, 0.0, theta]
    v = draw_vehicle(ax, x, [params.f_max, params.f_max], params)
    p_l, p_r = rotor_positions(x, params)
    for arrow, p in zip(v.arrows, (p_l, p_r), strict=True):
        base, tip, spread = arrow_extent(arrow, theta)
        np.testing.assert_allclose(base, p, atol=1e-12)
        np.testing.assert_allclose(tip - base, 1.5 * params.d * np.array(
            [-math.sin(theta), math.cos(theta)]), atol=1e-12)
        assert spread < 0.15 * params.d  # the arrow lies along the up axis
        assert tip[1] > base[1] and tip[0] < base[0]  # tilted right-rotor-up: thrust leans left


def test_zero_force_hides_the_arrow_and_update_moves_the_same_artists(ax, params):
    v = draw_vehicle(ax, [0, 0, 0], [0.0, 3.0], params)
    assert not v.arrows[0].get_visible()
    assert v.arrows[1].get_visible()
    pod, rotor = v.pod, v.rotors[1]
    n_patches = len(ax.patches)
    changed = v.update([1.0, 2.0, 0.0], [3.0, 0.0])
    assert v.pod is pod and v.rotors[1] is rotor and len(ax.patches) == n_patches
    assert pod in changed and rotor in changed
    np.testing.assert_allclose(rotor.center, [1.0 + params.d, 2.0])
    assert v.arrows[0].get_visible() and not v.arrows[1].get_visible()


def test_left_and_right_are_coloured_differently(ax, params):
    v = draw_vehicle(ax, [0, 0, 0], [3.0, 3.0], params)
    assert v.rotors[0].get_facecolor() != v.rotors[1].get_facecolor()
    assert [lab.get_text() for lab in v.labels] == ["L", "R"]


def test_ground_and_target(ax, params):
    v = draw_vehicle(ax, [0, 1, 0], None, params, ground=0.0, target=(2.0, 3.0))
    assert v.target is not None
    np.testing.assert_allclose(v.target.get_xydata(), [[2.0, 3.0]])
    assert any(line.get_label() == "ground" for line in ax.lines)


def test_draw_vehicle_rejects_bad_input(ax, params):
    with pytest.raises(ValueError, match="rotor forces"):
        draw_vehicle(ax, [0, 0, 0], [1.0, 2.0, 3.0], params)
    with pytest.raises(ValueError, match="state"):
        draw_vehicle(ax, [0, np.nan, 0], None, params)


# ------------------------------------------------------------------------ decimation
def test_frame_indices_decimate_a_long_run():
    t = np.arange(2001) * 0.01  # 20 s
    idx = frame_indices(t, fps=20, max_frames=150)
    assert len(idx) == 150
    assert idx[0] == 0 and idx[-1] == t.size - 1
    assert np.all(np.diff(idx) > 0)
    # evenly spread: the steps differ by at most one sample
    assert np.ptp(np.diff(idx)) <= 1


def test_frame_indices_respect_the_frame_rate_for_a_short_run():
    t = np.arange(101) * 0.01  # 1 s
    idx = frame_indices(t, fps=20, max_frames=150)
    assert len(idx) == 21
    np.testing.assert_allclose(np.diff(t[idx]), 0.05, atol=1e-9)


def test_frame_indices_single_sample_and_errors():
    assert list(frame_indices(np.array([0.0]))) == [0]
    with pytest.raises(ValueError):
        frame_indices(np.array([]))
    with pytest.raises(ValueError):
        frame_indices(np.arange(10.0), fps=0)
    with pytest.raises(ValueError):
        frame_indices(np.arange(10.0), max_frames=0)


# ------------------------------------------------------------------------- animation
def test_animate_embeds_the_decimated_frames(monkeypatch, params, recorded):
    monkeypatch.delenv(TESTING_ENV_VAR, raising=False)
    result = synthetic_result(params, t_final=2.0)
    n_figs = len(plt.get_fignums())
    html = animate(result, fps=20, max_frames=12, title="test")
    assert isinstance(html, HTML)
    frames = [int(k) for k in FRAME_RE.findall(html.data)]
    idx = frame_indices(result.t, fps=20, max_frames=12)
    assert len(idx) == 12
    assert frames == list(range(len(idx)))
    # each embedded frame draws the vehicle at its decimated sample: pod at (z, h), rotors at
    # p_l, p_r (drawn at true size for this short run), and labels the sample's time
    assert len(recorded) == len(idx)
    for frame, i in zip(recorded, idx, strict=True):
        np.testing.assert_allclose(frame["pod"], result.x[i, :2], atol=1e-12)
        np.testing.assert_allclose(frame["rotors"], rotor_positions(result.x[i], params),
                                   atol=1e-12)
        assert frame["t"] == pytest.approx(result.t[i], abs=5e-3)
    # no stray pyplot figure is left behind
    assert len(plt.get_fignums()) == n_figs


def test_animate_plays_in_real_time(monkeypatch, params):
    monkeypatch.delenv(TESTING_ENV_VAR, raising=False)
    result = synthetic_result(params, t_final=1.0)
    html = animate(result, fps=10, max_frames=50).data
    assert len(FRAME_RE.findall(html)) == 11
    # the player's frame interval is 100 ms: 10 frames per simulated second
    assert re.search(r"new Animation\(frames, img_id, slider_id, 100(\.0)?,", html)


def test_testing_flag_only_shortens_the_animation(monkeypatch, params, recorded):
    result = synthetic_result(params, t_final=2.0)
    monkeypatch.delenv(TESTING_ENV_VAR, raising=False)
    full = frame_images(animate(result, fps=20, max_frames=30).data)
    full_pods = [f["pod"] for f in recorded]
    recorded.clear()
    monkeypatch.setenv(TESTING_ENV_VAR, "1")
    short = frame_images(animate(result, fps=20, max_frames=30).data)
    assert len(short) == TESTING_MAX_FRAMES < len(full) == 30
    # the same run from its first to its last sample, evenly decimated, and the same pictures
    # where the two share a frame (the first and the last)
    idx = frame_indices(result.t, fps=20, max_frames=TESTING_MAX_FRAMES)
    np.testing.assert_allclose([f["pod"] for f in recorded], result.x[idx, :2], atol=1e-12)
    np.testing.assert_allclose([full_pods[0], full_pods[-1]],
                               [recorded[0]["pod"], recorded[-1]["pod"]], atol=1e-12)
    assert short[0] == full[0] and short[-1] == full[-1]


def test_animate_follow_mode_and_reference_marker(monkeypatch, params, recorded):
    monkeypatch.setenv(TESTING_ENV_VAR, "1")
    t = np.arange(201) * 0.01
    r = np.column_stack([1.0 + t, 0.5 * np.ones(201)])          # a target that moves right
    result = synthetic_result(params, t_final=2.0, r=r)
    html = animate(result, follow=True, ground=0.0).data
    assert len(FRAME_RE.findall(html)) == TESTING_MAX_FRAMES
    # follow mode: every frame's window is centred on the pod and 12 arm lengths wide;
    # the target marker sits at the reference of that sample
    idx = frame_indices(result.t, max_frames=TESTING_MAX_FRAMES)
    for frame, i in zip(recorded, idx, strict=True):
        np.testing.assert_allclose(frame["pod"], result.x[i, :2], atol=1e-12)
        assert np.mean(frame["xlim"]) == pytest.approx(result.x[i, 0])
        assert np.mean(frame["ylim"]) == pytest.approx(result.x[i, 1])
        assert np.ptp(frame["xlim"]) == pytest.approx(12 * params.d)
        np.testing.assert_allclose(frame["target"], r[i])
    assert recorded[-1]["target"][0] > recorded[0]["target"][0] + 1.5


def test_animate_a_falling_vehicle(monkeypatch, recorded):
    # the seed vehicle cannot hover: full thrust, and it still falls
    monkeypatch.setenv(TESTING_ENV_VAR, "1")
    p = VTOLParams.seed()
    result = simulate(p, lambda t, x: (p.f_max, p.f_max), 20.0)
    assert result.x[-1, 1] < -100
    html = animate(result).data
    assert len(FRAME_RE.findall(html)) == TESTING_MAX_FRAMES
    # the fixed axes hold the whole fall; each frame draws the vehicle lower, level, where the
    # run is, magnified (the fall is much larger than the vehicle) but with its true pitch
    heights = [f["pod"][1] for f in recorded]
    assert np.all(np.diff(heights) < 0) and heights[-1] == pytest.approx(result.x[-1, 1])
    for frame in recorded:
        assert frame["xlim"] == recorded[0]["xlim"] and frame["ylim"] == recorded[0]["ylim"]
        (z0, z1), (h0, h1) = frame["xlim"], frame["ylim"]
        assert np.all((z0 < frame["rotors"][:, 0]) & (frame["rotors"][:, 0] < z1))
        assert h0 < frame["pod"][1] < h1
        assert drawn_pitch(frame) == pytest.approx(0.0, abs=1e-12)
    arm = np.linalg.norm(np.subtract(*recorded[0]["rotors"]))
    assert arm > 2 * 2 * p.d                                  # drawn larger than 2 d


def test_animate_rejects_an_empty_result(params):
    empty = SimResult(t=np.empty(0), x=np.empty((0, 6)), u=np.empty((0, 2)), r=None,
                      params=params)
    with pytest.raises(ValueError, match="empty"):
        animate(empty)
    with pytest.raises(TypeError, match="SimResult"):
        animate(object())


def test_fit_limits_hold_the_points_with_the_box_aspect():
    zs, hs = np.array([0.0, 1.0]), np.array([-100.0, 0.0])
    (z0, z1), (h0, h1) = animation._fit_limits(zs, hs, 2.0, 0.75)
    assert z0 <= -2.0 and z1 >= 3.0 and h0 <= -102.0 and h1 >= 2.0
    assert (h1 - h0) / (z1 - z0) == pytest.approx(0.75)


# -------------------------------------------------------------------------- snapshot
def test_snapshot_draws_one_vehicle_per_instant(params):
    result = synthetic_result(params, t_final=2.0)
    ax = snapshot(result, [0.0, 1.0, 2.0])
    pods = [p for p in ax.patches if type(p) is Polygon]
    assert len(pods) == 3
    # each vehicle is drawn where the run is at its instant, pitched as the run is
    at = np.searchsorted(result.t, [0.0, 1.0, 2.0])
    np.testing.assert_allclose([pod.get_xy()[:-1].mean(axis=0) for pod in pods], result.x[at, :2],
                               atol=1e-9)
    rotors = np.array([e.center for e in ax.patches if type(e) is Ellipse]).reshape(3, 2, 2)
    pitch = np.arctan2(rotors[:, 1, 1] - rotors[:, 0, 1], rotors[:, 1, 0] - rotors[:, 0, 0])
    np.testing.assert_allclose(pitch, result.x[at, 2], atol=1e-9)
    xl, yl = ax.get_xlim(), ax.get_ylim()
    assert xl[0] < result.x[:, 0].min() and xl[1] > result.x[:, 0].max()
    assert yl[0] < result.x[:, 1].min() and yl[1] > result.x[:, 1].max()
    assert ax.get_xlabel() == "z (m)" and ax.get_ylabel() == "h (m)"
    with pytest.raises(ValueError):
        snapshot(result, [5.0])


def test_animation_repaints_its_frame_when_scrolled_into_view(params):
    """JupyterLab leaves a player rendered off screen blank; the script fixes that."""
    result = synthetic_result(params, t_final=1.0)
    html = animate(result, max_frames=3).data
    image_id = re.search(r'<img id="(_anim_img[0-9a-f]+)"', html).group(1)
    script = html[html.rindex("<script>"):]
    assert f'getElementById("{image_id}")' in script and "IntersectionObserver" in script


# ------------------------------------------------------------- prescribed trajectories (F.2)


def test_trajectory_samples_constants_arrays_and_functions():
    from vtolbook.animation import trajectory

    p = VTOLParams.controlbook()
    t = np.linspace(0.0, 2.0, 201)
    traj = trajectory(p, t, z=lambda s: np.sin(s), h=1.5 + 0 * t, theta=0.2)
    assert traj.x.shape == (201, 6) and traj.u.shape == (201, 2)
    assert np.allclose(traj.x[:, 0], np.sin(t)) and np.allclose(traj.x[:, 1], 1.5)
    assert np.allclose(traj.x[:, 2], 0.2) and np.allclose(traj.x[:, 5], 0.0)
    assert np.allclose(traj.x[1:-1, 3], np.cos(t[1:-1]), atol=1e-4)        # zdot = d/dt sin t
    assert np.allclose(traj.u, p.hover_rotor_forces)
    scalar_only = trajectory(p, t, theta=lambda s: float(np.cos(s)))        # f(t) on floats
    assert np.allclose(scalar_only.x[:, 2], np.cos(t))
    forces = trajectory(p, t, forces=lambda s: np.stack([s, 2 * s]))         # (2, n) accepted
    assert np.allclose(forces.u[:, 1], 2 * t)


@pytest.mark.parametrize("kwargs, message", [
    ({"z": np.ones(3)}, "z must be"), ({"theta": lambda s: np.nan * s}, "theta has non-finite"),
    ({"forces": (1.0, 2.0, 3.0)}, "forces must be")])
def test_trajectory_names_the_bad_signal(kwargs, message):
    from vtolbook.animation import trajectory

    with pytest.raises(ValueError, match=message):
        trajectory(VTOLParams.controlbook(), np.linspace(0, 1, 11), **kwargs)


def test_trajectory_refuses_bad_times_and_params():
    from vtolbook.animation import trajectory

    with pytest.raises(ValueError, match="increasing"):
        trajectory(VTOLParams.controlbook(), [0.0, 1.0, 0.5])
    with pytest.raises(TypeError, match="VTOLParams"):
        trajectory({"d": 0.3}, [0.0, 1.0])


def test_animate_plays_a_prescribed_motion(monkeypatch, recorded):
    from vtolbook.animation import Trajectory

    monkeypatch.delenv(TESTING_ENV_VAR, raising=False)
    p = VTOLParams.controlbook()
    t = np.linspace(0.0, 3.0, 61)
    html = animate(p, t, z=lambda s: np.sin(s), theta=lambda s: 0.3 * np.sin(s), max_frames=8)
    assert "<img" in html.data and len(FRAME_RE.findall(html.data)) == 8
    # the frames follow the prescribed z(t), h = 0 and theta(t) at the decimated times
    idx = frame_indices(t, max_frames=8)
    for frame, i in zip(recorded, idx, strict=True):
        np.testing.assert_allclose(frame["pod"], [np.sin(t[i]), 0.0], atol=1e-12)
        assert drawn_pitch(frame) == pytest.approx(0.3 * np.sin(t[i]), abs=1e-12)
        assert frame["t"] == pytest.approx(t[i], abs=5e-3)
    with pytest.raises(TypeError, match="needs the times"):
        animate(p, z=1.0)
    run = Trajectory(t=t, x=np.zeros((61, 6)), u=np.zeros((61, 2)), params=p)
    with pytest.raises(TypeError, match="takes no t"):
        animate(run, t)
    assert "<img" in animate(run, max_frames=4).data


def test_jshtml_is_matplotlibs_player_without_its_link_to_another_host():
    from matplotlib.animation import FuncAnimation
    from matplotlib.figure import Figure

    from vtolbook.animation import jshtml

    fig = Figure(figsize=(2, 1.5), dpi=40)
    line, = fig.subplots().plot([0, 1], [0, 0])
    anim = FuncAnimation(fig, lambda k: line.set_ydata([k, -k]), frames=3)
    stock = anim.to_jshtml()
    assert re.search(r'href="https?://', stock)      # what matplotlib links, and jshtml removes
    html = jshtml(anim)
    assert "<script" in html and "fa-play" in html
    assert not re.search(r'(href|src)="https?://', html), re.findall(r'https?://[^"]+', html)
    with pytest.raises(TypeError, match="FuncAnimation"):
        jshtml(fig)


def test_the_player_requests_nothing_from_another_host(params):
    """matplotlib's HTML player links Font Awesome from a CDN; animate leaves the link out."""
    run = simulate(params, lambda t, x: params.hover_rotor_forces, 0.2)
    html = animate(run).data
    assert "<script" in html and "fa-play" in html          # the player and its buttons
    assert not re.search(r'(href|src)="https?://', html), re.findall(r'https?://[^"]+', html)
