"""The discrete signal chain of Fig. 11."""

import math

import numpy as np
import pytest

from svea_control.core import ARCSEC, SignalChain, SignalChainParams
from svea_control.core.signals import Differentiator, FilteredDerivative, LowPass, quantize, saturate


# -- LowPass -----------------------------------------------------------------------------------

@pytest.mark.parametrize("fc,dt", [(100.0, 1 / 3000.0), (5.0, 1e-3), (450.0, 1 / 1000.0)])
def test_lowpass_step_is_exact_zoh_sampled_exponential(fc, dt):
    lp = LowPass(fc, dt, 2)
    lp.reset(0.0)
    k = np.arange(1, 400)
    y = np.array([lp(np.ones(2))[0] for _ in k])
    np.testing.assert_allclose(y, 1.0 - np.exp(-2 * math.pi * fc * k * dt), rtol=1e-12, atol=1e-15)


def test_lowpass_scales_and_starts_at_first_sample():
    lp = LowPass(50.0, 1e-3, 1)
    assert lp(np.array([3.0]))[0] == 3.0       # primed on the first sample: no start-up transient
    y = [lp(np.array([-1.0]))[0] for _ in range(5)]
    a = math.exp(-2 * math.pi * 50.0 * 1e-3)
    np.testing.assert_allclose(y, -1.0 + 4.0 * a ** np.arange(1, 6), rtol=1e-12)


def test_lowpass_none_is_pass_through():
    lp = LowPass(None, 1e-3, 3)
    for x in (np.array([1.0, -2.0, 3.0]), np.array([7.0, 0.0, -1.0])):
        np.testing.assert_array_equal(lp(x), x)


# -- quantize / saturate -----------------------------------------------------------------------

def test_arcsec_value():
    assert ARCSEC == pytest.approx(math.pi / 648000.0, rel=1e-15)


def test_quantize_to_one_arcsec():
    x = np.array([1.4, 1.6, -1.6, -0.4, 0.0, 1000.49]) * ARCSEC
    np.testing.assert_allclose(quantize(x, ARCSEC) / ARCSEC, [1, 2, -2, 0, 0, 1000], atol=1e-9)
    rng = np.random.default_rng(0)
    r = rng.uniform(-3.2, 3.2, 10000)
    qr = quantize(r, ARCSEC)
    assert np.max(np.abs(qr - r)) <= ARCSEC / 2 * (1 + 1e-9)
    n = qr / ARCSEC
    np.testing.assert_allclose(n, np.round(n), atol=1e-6)      # integer multiples
    assert len(np.unique(quantize(np.linspace(0, 10 * ARCSEC, 1001), ARCSEC))) == 11


def test_quantize_zero_resolution_is_identity():
    x = np.array([0.123456789, -2.0])
    np.testing.assert_array_equal(quantize(x, 0.0), x)


def test_saturate():
    np.testing.assert_array_equal(saturate(np.array([150.0, -150.0, 50.0]), np.array([100.0, 100.0, 100.0])),
                                  [100.0, -100.0, 50.0])


# -- Differentiator ----------------------------------------------------------------------------

def test_differentiator_of_a_ramp():
    dt, c, x0 = 1e-3, np.array([2.5, -0.7]), np.array([0.3, 1.0])
    d = Differentiator(dt, 2)
    out = np.array([d(x0 + c * k * dt) for k in range(50)])
    np.testing.assert_array_equal(out[0], [0.0, 0.0])           # zero on the first sample
    np.testing.assert_allclose(out[1:], np.tile(c, (49, 1)), rtol=1e-9)


def test_differentiator_after_reset_uses_reset_value():
    d = Differentiator(0.01, 1)
    d.reset(1.0)
    assert d(np.array([1.5]))[0] == pytest.approx(50.0)


def test_filtered_derivative_of_a_ramp_converges_to_slope():
    dt, fc = 1e-3, 20.0
    f = FilteredDerivative(fc, dt, 1)
    f.reset(0.0, 0.0)
    k = np.arange(1, 300)
    out = np.array([f(np.array([3.0 * kk * dt]))[0] for kk in k])
    # the differentiator gives 3 from sample 1: the output is the low-pass step response
    np.testing.assert_allclose(out, 3.0 * (1 - np.exp(-2 * math.pi * fc * k * dt)), rtol=1e-9)


# -- SignalChain on a sinusoid -----------------------------------------------------------------

def _chain_response(params, A, f, n, theta_scale=1.0):
    ch = SignalChain(params, 1)
    dt = params.dt
    t = np.arange(n) * dt
    q = A * np.sin(2 * math.pi * f * t)
    ch.reset(q[:1], theta_scale * q[:1], np.zeros(1))
    est = []
    for qk in q:
        qm, thm, tm = ch.measure(np.array([qk]), np.array([theta_scale * qk]), np.array([0.0]))
        est.append(ch.update(qm, thm, tm))
    return t, q, est


def _fit_phase(t, y, w):
    """Least-squares y = a cos(wt) + b sin(wt) -> (amplitude, phase) of a cos(wt - phi)."""
    M = np.column_stack([np.cos(w * t), np.sin(w * t)])
    (a, b), *_ = np.linalg.lstsq(M, y, rcond=None)
    return math.hypot(a, b), math.atan2(b, a)


def test_signal_chain_qdot_of_sinusoid_has_first_order_lag():
    fc, rate, f, A = 100.0, 3000.0, 10.0, 0.5
    params = SignalChainParams(rate_hz=rate, fc_qdot=fc)
    w, T = 2 * math.pi * f, 1 / rate
    t, q, est = _chain_response(params, A, f, 3000)
    qdot = np.array([e.qdot[0] for e in est])
    sel = t > 0.1  # after the filter transient (tau = 1.6 ms)
    # exact discrete response of backward difference + ZOH low-pass, a = 1 - exp(-2 pi fc T)
    z = np.exp(1j * w * T)
    a = 1 - math.exp(-2 * math.pi * fc * T)
    H = (1 - 1 / z) / T * a / (1 - (1 - a) / z)
    want = (H * (-1j * A) * np.exp(1j * w * t)).real
    np.testing.assert_allclose(qdot[sel], want[sel], atol=1e-9 * A * w)
    # the analytic derivative A w cos(wt), lagged like a continuous first-order filter at fc:
    # |H| = 1/sqrt(1 + (f/fc)^2), lag atan(f/fc).  (The backward difference lags by T/2; the
    # low-pass, which uses the current sample, leads a continuous one by T/2: they cancel to
    # O(T^2).)
    amp, phase = _fit_phase(t[sel], qdot[sel], w)
    assert amp == pytest.approx(A * w / math.sqrt(1 + (f / fc) ** 2), rel=1e-4)
    assert phase == pytest.approx(math.atan(f / fc), abs=1e-3)
    # and it is close to the analytic derivative
    assert np.max(np.abs(qdot[sel] - A * w * np.cos(w * t[sel]))) < 0.12 * A * w


def test_signal_chain_with_one_arcsec_encoder():
    fc, rate, f, A = 100.0, 3000.0, 5.0, 0.3
    params = SignalChainParams(rate_hz=rate, fc_qdot=fc, fc_thetadot=fc, encoder_resolution=ARCSEC)
    w = 2 * math.pi * f
    t, q, est = _chain_response(params, A, f, 6000, theta_scale=2.0)
    qm = np.array([e.q[0] for e in est])
    n = qm / ARCSEC
    np.testing.assert_allclose(n, np.round(n), atol=1e-6)
    assert np.max(np.abs(qm - q)) <= ARCSEC / 2 * (1 + 1e-9)
    sel = t > 0.1
    for attr, scale in (("qdot", 1.0), ("thetadot", 2.0)):
        y = np.array([getattr(e, attr)[0] for e in est])
        amp, phase = _fit_phase(t[sel], y[sel], w)
        assert amp == pytest.approx(scale * A * w / math.sqrt(1 + (f / fc) ** 2), rel=5e-3)
        assert phase == pytest.approx(math.atan(f / fc), abs=2e-3)


def test_signal_chain_unfiltered_thetadot_is_backward_difference():
    params = SignalChainParams(rate_hz=1000.0)
    t, q, est = _chain_response(params, 0.2, 3.0, 200)
    thd = np.array([e.thetadot[0] for e in est])
    np.testing.assert_allclose(thd[1:], np.diff(q) * 1000.0, rtol=1e-9, atol=1e-12)
    assert thd[0] == 0.0   # reset at rest: no derivative kick


def test_signal_chain_qddot_is_double_difference():
    params = SignalChainParams(rate_hz=1000.0)
    t, q, est = _chain_response(params, 0.2, 3.0, 200)
    qdd = np.array([e.qddot[0] for e in est])
    np.testing.assert_allclose(qdd[2:], np.diff(q, 2) * 1e6, rtol=1e-7, atol=1e-9)


def test_signal_chain_tau_j_quantisation_and_derivative():
    params = SignalChainParams(rate_hz=1000.0, tau_j_resolution=0.01)
    ch = SignalChain(params, 1)
    ch.reset(np.zeros(1), np.zeros(1), np.zeros(1))
    z = np.zeros(1)
    _, _, tm = ch.measure(z, z, np.array([0.123]))
    assert tm[0] == pytest.approx(0.12)
    e = ch.update(z, z, tm)
    assert e.tau_j[0] == pytest.approx(0.12) and e.tau_j_dot[0] == pytest.approx(120.0)
