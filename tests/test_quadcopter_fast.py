"""vtolbook.quadcopter.fly's fast path: the flight piece by piece equals the loop sample by sample.

For a constant reference ``fly`` does not step the clipped loop one sample at a time: it
evaluates each stretch of samples over which the same rotors are clipped as one affine
recursion, by doubling (see ``_clipped_pieces``). These tests fly the loop the way its
docstring describes it, one sample at a time with the plant and the observer written out
separately, and check that the two agree to rounding wherever the clipping changes: many
designs, steps, estimation errors and rotor bands, with and without the observer.
"""

import numpy as np
import pytest
import scipy.linalg

from vtolbook import quadcopter as q
from vtolbook.design import observer_gain

POLES = np.array([-3.0] * 3 + [-5.0] * 3)
OBSERVER_POLES = np.array([-50.0] * 3 + [-30.0] * 3)


def by_hand(p, K, N, reference, t_final, dt, L=None, x0=None, xhat0=None, saturate=True):
    """Command, clip, plant step, observer step, each sample in turn (exact ZOH steps)."""
    sys = q.model(p)
    A, B, C = (np.asarray(m, float) for m in (sys.A, sys.B, sys.C))
    aug = np.zeros((10, 10))
    aug[:6, :6], aug[:6, 6:] = A, B
    step = scipy.linalg.expm(aug * dt)
    Phi, Gam = step[:6, :6], step[:6, 6:]
    if L is not None:
        # xhat' = A xhat + B T + L (C x - C xhat): y = C x moves over the step too, so the
        # plant and the observer are stepped together
        joint = np.zeros((16, 16))
        joint[:6, :6], joint[6:12, :6], joint[6:12, 6:12] = A, L @ C, A - L @ C
        joint[:6, 12:], joint[6:12, 12:] = B, B
        jstep = scipy.linalg.expm(joint * dt)
    lo, hi = p.thrust_band if saturate else (-np.inf, np.inf)
    n = int(round(t_final / dt)) + 1
    x = np.zeros(6) if x0 is None else np.asarray(x0, float)
    xhat = x.copy() if xhat0 is None else np.asarray(xhat0, float)
    X, XH, CMD = [], [], []
    for _ in range(n):
        X.append(x), XH.append(xhat)
        cmd = N @ np.asarray(reference, float) - K @ (xhat if L is not None else x)
        CMD.append(cmd)
        T = np.clip(cmd, lo, hi)
        if L is None:
            x = xhat = Phi @ x + Gam @ T
        else:
            w = jstep[:12, :12] @ np.r_[x, xhat] + jstep[:12, 12:] @ T
            x, xhat = w[:6], w[6:]
    return np.array(X), np.array(XH), np.array(CMD)


def flights():
    p = q.QuadParams.report()
    plant = q.model(p)
    L = observer_gain(plant.A, plant.C, OBSERVER_POLES)
    for sigma in (0.1, 1.0, 3.0):
        K = q.state_feedback(plant, sigma * POLES)
        N = q.prefilter(plant, K)
        for step, error in ((0.01, 0.0), (0.03, 0.05), (1.0, 0.5), (2.0, 1.0)):
            xhat0 = np.zeros(6)
            xhat0[0] = -error
            yield f"sigma {sigma}, step {step}, e_x {error}", p, K, N, [step, 0.0, step], L, xhat0
    # an asymmetric band, a tilted reference and a state far off: every rotor at both ends
    p3 = q.QuadParams(thrust_to_weight=3.0)
    K = q.state_feedback(q.model(p3), POLES)
    yield "asymmetric band", p3, K, q.prefilter(q.model(p3), K), [1.0, 0.5, -1.0], None, None


@pytest.mark.parametrize("saturate", [True, False])
@pytest.mark.parametrize("case", list(flights()), ids=lambda c: c[0])
def test_fly_equals_the_loop_sample_by_sample(case, saturate):
    _, p, K, N, ref, L, xhat0 = case
    flight = q.fly(p, K, N, ref, 6.0, L=L, xhat0=xhat0, dt=5e-3, saturate=saturate)
    X, XH, CMD = by_hand(p, K, N, ref, 6.0, 5e-3, L=L, xhat0=xhat0, saturate=saturate)
    scale = max(1.0, np.abs(X).max())
    np.testing.assert_allclose(flight.x, X, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(flight.xhat, XH, rtol=0, atol=1e-10 * scale)
    np.testing.assert_allclose(flight.thrust_cmd, CMD, rtol=0,
                               atol=1e-9 * max(1.0, np.abs(CMD).max()))
    if saturate:                        # clipped where the loop clipped (but at the band's ends)
        lo, hi = p.thrust_band
        tie = 1e-9 * np.abs(CMD).max()
        clear = (np.abs(CMD - lo) > tie) & (np.abs(CMD - hi) > tie)
        assert flight.saturated.any() or np.abs(CMD).max() < hi
        np.testing.assert_array_equal(flight.saturated[clear], ((CMD < lo) | (CMD > hi))[clear])


@pytest.fixture
def pieces(monkeypatch):
    """The pieces ``_clipped_pieces`` evaluates: ``(k, H, V)`` of each ``_affine_fill`` call."""
    calls, fill = [], q._affine_fill

    def recording(A, e, V, k, H):
        calls.append((k, H, V))
        return fill(A, e, V, k, H)

    monkeypatch.setattr(q, "_affine_fill", recording)
    return calls


def doubling(steps):
    """The look-ahead of pieces that hold: ``_PIECE`` samples, doubled after each."""
    out, horizon = [], q._PIECE
    while sum(out) < steps:
        out.append(min(horizon, steps - sum(out)))
        horizon *= 2
    return out


def test_the_chapters_flight_has_a_few_pieces_and_saturates_in_several(pieces):
    """The panel's flight (section 15.9) is what the fast path is for: the clipping changes
    a handful of times over 1201 samples, and more than one set of rotors is clipped. Each
    piece ends at the first sample whose clipping differs (or where its look-ahead ends)."""
    p = q.QuadParams.report()
    plant = q.model(p)
    K = q.state_feedback(plant, POLES)
    flight = q.fly(p, K, q.prefilter(plant, K), [1.0, 0.0, 1.0], 6.0, dt=5e-3,
                   L=observer_gain(plant.A, plant.C, OBSERVER_POLES),
                   xhat0=[-0.5, 0, 0, 0, 0, 0])
    lo, hi = p.thrust_band
    pattern = (flight.thrust_cmd > hi).astype(int) - (flight.thrust_cmd < lo)
    changes = np.any(pattern[1:] != pattern[:-1], axis=1).sum()
    assert 2 <= changes <= 30
    assert len({tuple(row) for row in pattern}) >= 3
    starts = [k for k, _, _ in pieces] + [flight.t.size - 1]
    assert len(pieces) <= changes + 2 * len(doubling(flight.t.size - 1))
    for (k, H, _), end in zip(pieces, starts[1:], strict=True):
        assert np.all(pattern[k:end] == pattern[k])
        assert end == k + H or np.any(pattern[end] != pattern[k])


def test_the_linear_flight_is_one_stretch(pieces):
    """Without the limit (and with a constant reference) the loop is one affine recursion:
    one doubling fills every sample."""
    p = q.QuadParams.report()
    K = q.state_feedback(q.model(p), POLES)
    flight = q.fly(p, K, q.prefilter(q.model(p), K), [1.0, 0.0, 1.0], 1.0, dt=0.01,
                   saturate=False)
    assert [(k, H) for k, H, _ in pieces] == [(0, flight.t.size - 1)]


def test_a_command_at_the_end_of_the_band_is_not_clipped(pieces):
    """Commands held exactly at ``T_min`` and ``T_max`` need no clipping: the flight is one
    stretch, evaluated in pieces of doubling length, and equals the loop."""
    lo, hi = -1.0, 1.0
    big = np.zeros((5, 5))
    big[0, 0], big[0, 1:] = 0.5, 0.1                      # one state, driven by the commands
    u = np.array([0.1, lo, hi, 0.2, -0.2])                # the commands stay at u[1:]
    v0 = np.r_[0.0, u[1:]]
    V = q._clipped_pieces(big, v0, u, lo, hi, 300)
    W = q._clipped_loop(big, v0, np.tile(u, (301, 1)), lo, hi, 0, np.empty((301, 5)))
    np.testing.assert_allclose(V, W, rtol=1e-14, atol=1e-15)
    assert [H for _, H, _ in pieces] == doubling(300)


def test_a_diverging_flight_names_the_time_the_loop_would():
    """A gain 100 times the design's, unclipped, diverges: the doubling's powers overflow
    first, the rest is stepped sample by sample, and the error names the loop's time."""
    p = q.QuadParams.report()
    K = q.state_feedback(q.model(p), POLES)
    N = q.prefilter(q.model(p), K)
    with np.errstate(all="ignore"):
        X, _, _ = by_hand(p, 100 * K, N, [1, 0, 0], 20.0, 0.1, saturate=False)
        with pytest.raises(FloatingPointError, match="non-finite at t = ") as error:
            q.fly(p, 100 * K, N, [1, 0, 0], 20.0, dt=0.1, saturate=False)
    assert not np.all(np.isfinite(X))
    first = 0.1 * np.argmax(~np.all(np.isfinite(X), axis=1))
    said = float(str(error.value).split("t = ")[1].split(" s")[0])
    assert abs(said - first) <= 0.1 + 1e-9


def test_clipped_pieces_fall_back_to_the_loop_when_a_power_overflows():
    """A mode of |eigenvalue| 10 that the flight never excites: its powers overflow within
    a long piece (10^512), which would turn 0 * inf into NaN; the loop takes over there, and
    the trajectory is the loop's, finite."""
    rng = np.random.default_rng(5)
    big = np.diag([10.0] + [0.5] * 7)
    big[1:, 1:] += 0.05 * rng.standard_normal((7, 7))
    # and a slowly decaying rotation: the state still moves where the loop takes over
    big[1:3, 1:3] = 0.999 * np.array([[np.cos(0.3), -np.sin(0.3)], [np.sin(0.3), np.cos(0.3)]])
    big[1:3, 3:] = big[3:, 1:3] = 0.0
    v0, u = rng.standard_normal(8), rng.standard_normal(8)
    v0[0] = u[0] = 0.0
    V = q._clipped_pieces(big, v0, u, -np.inf, np.inf, 2000)
    W = q._clipped_loop(big, v0, np.tile(u, (2001, 1)), -np.inf, np.inf, 0, np.empty((2001, 8)))
    assert np.all(np.isfinite(V))
    np.testing.assert_allclose(V, W, rtol=1e-12, atol=1e-12)


def test_affine_fill_is_the_recursion():
    rng = np.random.default_rng(3)
    A, e = 0.3 * rng.standard_normal((5, 5)), rng.standard_normal(5)
    for H in (1, 2, 3, 7, 64, 100):
        V = np.zeros((H + 3, 5))
        V[1] = rng.standard_normal(5)
        assert q._affine_fill(A, e, V, 1, H) == H
        expected = [V[1]]
        for _ in range(H):
            expected.append(A @ expected[-1] + e)
        np.testing.assert_allclose(V[1:H + 2], expected, rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(V[H + 2], 0.0)           # nothing written beyond
    assert q._affine_fill(A, e, np.zeros((2, 5)), 0, 0) == 0


def test_the_step_matrix_is_kept_per_matrix():
    """fly's matrix exponential is computed once per (plant, observer, dt): the same matrix
    gives the same read-only array, another matrix its own exponential."""
    rng = np.random.default_rng(7)
    M = 0.1 * rng.standard_normal((6, 6))
    first = q._expm(M)
    assert q._expm(M.copy()) is first and not first.flags.writeable
    np.testing.assert_array_equal(first, scipy.linalg.expm(M))
    other = q._expm(2 * M)
    assert other is not first
    np.testing.assert_array_equal(other, scipy.linalg.expm(2 * M))
    for k in range(70):                                           # the cache stays bounded
        q._expm(M + k)
    assert len(q._EXPM_CACHE) <= 64
