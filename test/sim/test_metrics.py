"""svea_sim.metrics on synthetic signals whose answer is known in closed form."""

import math

import numpy as np
import pytest

from svea_sim.metrics import REALTIME_VERDICT, bounce_peaks, collision_verdict, growth_rate, window_envelope
from svea_sim.simulator import SimResult


def t_axis(T=20.0, dt=1e-3):
    return np.arange(int(round(T / dt))) * dt


@pytest.mark.parametrize("alpha", [-3.0, -0.5, -0.05, 0.05, 0.4, 2.0])
def test_growth_rate_of_a_damped_or_growing_oscillation(alpha):
    t = t_axis()
    y = np.exp(alpha * t) * np.sin(2 * math.pi * 16.0 * t + 0.3)  # ~100 rad/s, as with K_e = 10000
    g = growth_rate(t, y)[0]
    assert g == pytest.approx(alpha, abs=0.01 + 0.01 * abs(alpha))


def test_growth_rate_per_column_and_sign():
    t = t_axis(10.0)
    Y = np.stack([np.exp(a * t) * np.cos(60.0 * t) for a in (-1.0, 0.3, -0.2)], axis=1)
    g = growth_rate(t, Y)
    assert g.shape == (3,)
    assert np.sign(g).tolist() == [-1.0, 1.0, -1.0]
    np.testing.assert_allclose(g, [-1.0, 0.3, -0.2], atol=0.02)


def test_growth_rate_is_slope_of_slowest_mode_late_in_the_run():
    """Two modes: early the fast one dominates, late the slow one; the fit uses the
    later half, so it reports the slow (dominant) rate."""
    t = t_axis(20.0)
    y = 10.0 * np.exp(-4.0 * t) * np.sin(80.0 * t) + 0.01 * np.exp(-0.2 * t) * np.sin(50.0 * t)
    assert growth_rate(t, y)[0] == pytest.approx(-0.2, abs=0.02)


def test_growth_rate_of_a_response_that_decays_to_round_off():
    """Fitted where it was still above 1e-12 of its peak, not on the noise floor."""
    t = t_axis(20.0)
    y = np.exp(-10.0 * t) * np.sin(100.0 * t)  # 1e-12 reached after ~2.8 s
    g = growth_rate(t, y)[0]
    assert g == pytest.approx(-10.0, rel=0.1)


def test_growth_rate_special_values():
    t = t_axis(5.0)
    y = np.zeros((t.size, 2))
    y[0] = 1.0  # one spike then exactly zero: decayed at once
    y[:, 1] = np.sin(t)
    y[100, 1] = np.inf  # a blown-up run
    g = growth_rate(t, y)
    assert g[0] == -math.inf
    assert g[1] == math.inf


def test_window_envelope():
    t = np.arange(10) * 0.1
    y = np.array([1, -3, 2, 0, 5, -1, 0, 0, 7, 9.0])
    c, e = window_envelope(t, y, 0.3)
    np.testing.assert_allclose(e, [3, 5, 7])
    np.testing.assert_allclose(c, [0.1, 0.4, 0.7])


def test_bounce_peaks():
    dev = np.array([0.0, 0.01, 0.0, -0.01, 0.005, 0.0, 0.0001, 0.0, 0.002, 0.002, 0.0])
    assert bounce_peaks(dev, 2e-4) == [0.01, 0.005, 0.002]


def test_bounce_peaks_a_repeated_sample_on_a_flank_is_no_peak():
    """A lost state filled with the previous one, on the way up (seen in a realtime run)."""
    dev = np.array([-0.05, -0.01, 0.0035, 0.0035, 0.0108, 0.0121, 0.0115, 0.005, 0.005, 0.0, 0.003, 0.001])
    assert bounce_peaks(dev, 2e-4) == [0.0121, 0.003]


def _result(t, q, saturated=None, qdot=None):
    n = t.size
    q = q.reshape(n, 1)
    qd = np.gradient(q[:, 0], t).reshape(n, 1) if qdot is None else qdot.reshape(n, 1)
    z = np.zeros((n, 1))
    sat = np.zeros((n, 1), dtype=bool) if saturated is None else saturated.reshape(n, 1)
    return SimResult(t, q, qd, z, z, z, z, z, z, z, z, sat)


def bouncing(t, t_c, rate, q_stop=0.002, h0=0.01, omega=40.0):
    dev = np.where(t >= t_c, h0 * np.exp(rate * (t - t_c)) * np.abs(np.sin(omega * (t - t_c))), 0.0)
    return np.where(t >= t_c, q_stop + dev, -0.2)


def test_collision_verdict_decaying_bounces_are_stable():
    t = t_axis(12.0)
    r = _result(t, bouncing(t, 6.0, -2.0))
    v = collision_verdict(r, 6.0)
    assert v.stable and v.bounces_decreasing
    assert v.saturation_fraction == 0.0 and v.final_saturation_fraction == 0.0
    assert len(v.bounce_peaks) >= 3
    assert v.bounce_peaks[0] == pytest.approx(0.01, rel=0.1)


def test_collision_verdict_growing_bounces_are_unstable():
    t = t_axis(12.0)
    v = collision_verdict(_result(t, bouncing(t, 6.0, +0.1)), 6.0)
    assert not v.stable and not v.bounces_decreasing


def test_collision_verdict_sustained_bounce_is_unstable():
    """Bounces that stop shrinking (limit cycle): not died down by the end."""
    t = t_axis(12.0)
    v = collision_verdict(_result(t, bouncing(t, 6.0, 0.0)), 6.0)
    assert not v.stable


def test_collision_verdict_saturation_in_final_window_is_unstable():
    t = t_axis(12.0)
    sat = (t > 10.5) & (np.arange(t.size) % 3 == 0)  # chattering on the limit at the end
    v = collision_verdict(_result(t, bouncing(t, 6.0, -2.0), saturated=sat), 6.0)
    assert not v.stable
    assert v.final_saturation_fraction == pytest.approx(np.mean(sat[t >= t[-1] - 2.0]), rel=1e-9)
    assert v.saturation_fraction == pytest.approx(np.mean(sat[t >= 6.0]), rel=1e-9)


def test_collision_verdict_realtime_floor_ignores_timing_noise_only():
    """A run against the wall clock: bounces decay from 10 mrad, then late commands re-excite
    the link to 0.3-0.4 mrad (as measured on a loaded 250 Hz hardware-graph run).  Below 5 %
    of the first bounce that is timing noise; growth and a limit cycle stay unstable."""
    t = t_axis(12.0)
    q = bouncing(t, 6.0, -2.0)
    # re-excited to 0.4 mrad around t = 9 s, after the bounces had decayed below 0.1 mrad
    noise = 4e-4 * np.clip(1.0 - np.abs(t - 9.0) / 0.5, 0.0, None) * np.abs(np.sin(37.0 * (t - 9.0)))
    r = _result(t, q + noise)
    assert not collision_verdict(r, 6.0).stable  # strict: a later bounce is higher
    v = collision_verdict(r, 6.0, **REALTIME_VERDICT)
    assert v.stable and v.bounces_decreasing
    for rate in (+0.1, 0.0):  # growing, sustained
        assert not collision_verdict(_result(t, bouncing(t, 6.0, rate)), 6.0, **REALTIME_VERDICT).stable
    # re-excitation above the floor (a bounce of 2 mrad after the 10 mrad first one) is judged
    big = 5.0 * noise
    assert not collision_verdict(_result(t, q + big), 6.0, **REALTIME_VERDICT).bounces_decreasing


def test_collision_verdict_realtime_tolerates_a_few_limit_kicks_not_chatter():
    """Late commands kick the motor into its limit for a cycle now and then (4.6 % of the
    final window measured under load); an unstable contact chatters far more."""
    t = t_axis(12.0)
    q = bouncing(t, 6.0, -2.0)
    kicks = (t > 10.0) & (np.arange(t.size) % 25 == 0)  # 4 % of the final window
    assert not collision_verdict(_result(t, q, saturated=kicks), 6.0).stable
    assert collision_verdict(_result(t, q, saturated=kicks), 6.0, **REALTIME_VERDICT).stable
    chatter = (t > 10.0) & (np.arange(t.size) % 3 == 0)
    assert not collision_verdict(_result(t, q, saturated=chatter), 6.0, **REALTIME_VERDICT).stable
