"""Tests of spherocyl.analysis on synthetic data with known answers.

Every data set is built from the formulas the analysis inverts (flow curves from known
Herschel-Bulkley parameters or a known master curve, axes with a known order, pressures that
vanish linearly at a known phi_c), with multiplicative noise from seeded generators where a
fit is tested. Tolerances are derived from the noise level; where a fit reports errors, the
truth must lie within a few of them, and over many seeds the errors must have the right size.
The observables that the engine also computes (alignment, side/end ratio, jamming density of a
cycle) are the core's functions: they are held equal to ``spherocyl._core`` bit for bit, on
the edge cases of its conventions.
"""

import math

import numpy as np
import pytest
from scipy import stats

from spherocyl import _core, analysis

NOISE = 0.02  # multiplicative noise of the synthetic stresses: sigma * exp(0.02 * N(0, 1))


def noisy(values, rng, level=NOISE):
    values = np.asarray(values, dtype=float)
    return values * np.exp(level * rng.standard_normal(values.shape))


def fraction_within(z, k=1.0):
    return float(np.mean(np.abs(np.asarray(z)) <= k))


# ------------------------------------------------------------------------------------------------
# Bagnold viscosity and eta(sigma)
# ------------------------------------------------------------------------------------------------


def test_bagnold_viscosity_scalar_and_broadcast():
    assert analysis.bagnold_viscosity(2e-4, 1e-2) == pytest.approx(2.0, rel=1e-12)
    assert isinstance(analysis.bagnold_viscosity(2e-4, 1e-2), float)
    sigma = np.array([[1e-6], [4e-6], [9e-6]])  # (3, 1)
    rate = np.array([1e-4, 1e-3])  # (2,)
    eta = analysis.bagnold_viscosity(sigma, rate)
    assert eta.shape == (3, 2)
    np.testing.assert_allclose(eta, sigma / rate[None, :] ** 2, rtol=1e-14)
    np.testing.assert_allclose(eta[:, 0], [100.0, 400.0, 900.0], rtol=1e-12)


def test_eta_vs_sigma_sorted_by_stress():
    rng = np.random.default_rng(3)
    rate = np.geomspace(1e-5, 1e-2, 10)
    sigma = 5.0 * rate**2 * (1 + (rate / 1e-3) ** 2)  # monotonic in rate
    perm = rng.permutation(rate.size)
    s, eta = analysis.eta_vs_sigma(rate[perm], sigma[perm])
    np.testing.assert_array_equal(s, np.sort(sigma))
    np.testing.assert_allclose(eta, 5.0 * (1 + (rate / 1e-3) ** 2), rtol=1e-12)
    assert np.all(np.diff(s) > 0)


# ------------------------------------------------------------------------------------------------
# Herschel-Bulkley
# ------------------------------------------------------------------------------------------------

HB_TRUE = (1e-3, 0.05, 0.5)  # sigma_y, c, exponent: sigma_y dominates below rate ~ 4e-4
HB_RATE = np.geomspace(1e-6, 1e-1, 21)


def hb(rate, sy, c, x):
    return sy + c * rate**x


def test_hb_noiseless_exact():
    fit = analysis.fit_herschel_bulkley(HB_RATE, hb(HB_RATE, *HB_TRUE))
    assert fit.sigma_y == pytest.approx(HB_TRUE[0], rel=1e-6)
    assert fit.c == pytest.approx(HB_TRUE[1], rel=1e-6)
    assert fit.exponent == pytest.approx(HB_TRUE[2], rel=1e-6)
    assert fit(1e-2) == pytest.approx(hb(1e-2, *HB_TRUE), rel=1e-6)


def test_hb_recovers_parameters_from_noisy_curve():
    rng = np.random.default_rng(1)
    sigma = noisy(hb(HB_RATE, *HB_TRUE), rng)
    fit = analysis.fit_herschel_bulkley(HB_RATE, sigma)
    # 2% noise on 21 points: each parameter is fixed to about a percent (sigma_y, c) or 0.01
    # (exponent); the errors must say so, and the truth must lie within 3 of them
    assert fit.sigma_y_err / fit.sigma_y < 0.03
    assert fit.c_err / fit.c < 0.05
    assert fit.exponent_err < 0.015
    for est, err, true in [
        (fit.sigma_y, fit.sigma_y_err, HB_TRUE[0]),
        (fit.c, fit.c_err, HB_TRUE[1]),
        (fit.exponent, fit.exponent_err, HB_TRUE[2]),
    ]:
        assert abs(est - true) < 3 * err, (est, err, true)
    # relative scatter about the fit ~ the 2% noise (variance 4e-4): chi2_18 / 18 lies in
    # [0.32, 2.4] with 99.8% probability
    dof = HB_RATE.size - 3
    lo, hi = stats.chi2.ppf([0.001, 0.999], dof) / dof
    assert lo * NOISE**2 < fit.chi2_per_dof < hi * NOISE**2
    assert fit.cov.shape == (3, 3)
    np.testing.assert_allclose(np.sqrt(np.diag(fit.cov)), [fit.sigma_y_err, fit.c_err, fit.exponent_err])


def test_hb_errors_are_calibrated_over_many_seeds():
    rng = np.random.default_rng(11)
    z = []
    chi2 = []
    for _ in range(150):
        sigma = noisy(hb(HB_RATE, *HB_TRUE), rng)
        fit = analysis.fit_herschel_bulkley(HB_RATE, sigma, sigma_err=NOISE * sigma)
        z.append(
            [
                (fit.sigma_y - HB_TRUE[0]) / fit.sigma_y_err,
                (fit.c - HB_TRUE[1]) / fit.c_err,
                (fit.exponent - HB_TRUE[2]) / fit.exponent_err,
            ]
        )
        chi2.append(fit.chi2_per_dof)
    z = np.array(z)
    # 68.3% expected within 1 sigma; binomial sd for 150 draws is 0.038
    for q in range(3):
        assert 0.55 < fraction_within(z[:, q]) < 0.80, (q, fraction_within(z[:, q]))
        assert fraction_within(z[:, q], 3.0) > 0.97
    # with the true errors given, chi2/dof averages 1 (sd of the mean ~ 0.027)
    assert 0.9 < np.mean(chi2) < 1.1


def test_hb_without_yield_stress_sits_at_the_bound():
    rate = np.geomspace(1e-5, 1e-2, 13)
    rng = np.random.default_rng(5)
    sigma = noisy(3.0 * rate**2, rng)
    fit = analysis.fit_herschel_bulkley(rate, sigma)
    assert fit.sigma_y >= 0.0
    assert fit.sigma_y < 0.02 * sigma.min()  # negligible against every stress of the curve
    assert abs(fit.exponent - 2.0) < 3 * fit.exponent_err + 1e-9
    assert abs(fit.exponent - 2.0) < 0.03


def test_hb_rejects_bad_input():
    with pytest.raises(ValueError):
        analysis.fit_herschel_bulkley([1e-3, 1e-2, 1e-1], [1.0, -1.0, 2.0])
    with pytest.raises(ValueError):
        analysis.fit_herschel_bulkley([1e-3, 1e-2], [1.0, 2.0])


# ------------------------------------------------------------------------------------------------
# local exponent and the onset of shear thickening
# ------------------------------------------------------------------------------------------------


def test_local_exponent_of_a_power_law():
    rate = np.geomspace(1e-5, 1e-1, 9)
    for window in (2, 3, 5):
        le = analysis.local_exponent(rate, 7.0 * rate**1.7, window=window)
        assert le.exponent.size == rate.size - window + 1
        np.testing.assert_allclose(le.exponent, 1.7, rtol=1e-12)
        np.testing.assert_allclose(le.sigma, 7.0 * le.rate**1.7, rtol=1e-12)


PER_DECADE = 16
STEP = math.log(10.0) / PER_DECADE  # grid spacing in ln rate


def kinked_curve(sigma0, rate0, rate):
    """Bagnold (slope 2) up to rate0 (stress sigma0), then thickening with slope 3."""
    amp = sigma0 / rate0**2
    return np.where(rate < rate0, amp * rate**2, sigma0 * (rate / rate0) ** 3)


@pytest.mark.parametrize("rate0", [1.3e-4, 2e-4, 3.7e-3])
def test_onset_of_a_bagnold_then_thickening_curve(rate0):
    rate = np.geomspace(1e-6, 1e-1, 5 * PER_DECADE + 1)
    sigma0 = 2.5e-6
    est = analysis.thickening_onset_stress(rate, kinked_curve(sigma0, rate0, rate))
    # the kink is resolved to about one grid step in rate; sigma varies by at most a factor
    # exp(3 STEP) over one step
    assert abs(math.log(est / sigma0)) < 3 * STEP, (est, sigma0)


def test_onset_follows_the_definition_on_a_smooth_curve():
    # sigma = A r^2 (1 + (r/r0)^k)^(1/k): local exponent 2 + u/(1+u), u = (r/r0)^k, crossing
    # 2 + 0.1 at u = 1/9
    amp, r0, k = 4.0, 1e-3, 2.0
    rate = np.geomspace(1e-6, 1e-1, 32 * 5 + 1)
    sigma = amp * rate**2 * (1 + (rate / r0) ** k) ** (1 / k)
    u = 0.1 / 0.9
    rstar = r0 * u ** (1 / k)
    sstar = amp * rstar**2 * (1 + u) ** (1 / k)
    est = analysis.thickening_onset_stress(rate, sigma, tolerance=0.1)
    assert est == pytest.approx(sstar, rel=5e-3)
    # a higher threshold crosses later: 2 + 0.5 at u = 1
    est2 = analysis.thickening_onset_stress(rate, sigma, tolerance=0.5)
    assert est2 == pytest.approx(amp * r0**2 * 2 ** (1 / k), rel=5e-3)


def test_onset_on_a_full_frictional_curve_with_noise():
    # Bagnold -> thickening (slope 3) -> Herschel-Bulkley plateau, 5 points per decade, 2% noise
    rng = np.random.default_rng(7)
    rate = np.geomspace(1e-6, 1e-1, 26)
    sigma0, rate0 = 1e-7, 1e-4
    curve = kinked_curve(sigma0, rate0, rate)
    sigma_y = 1e-5
    sigma = noisy(1.0 / (1.0 / curve + 1.0 / (sigma_y + 0.01 * rate**0.5)), rng)
    est = analysis.thickening_onset_stress(rate, sigma)
    step = math.log(10.0) / 5
    assert abs(math.log(est / sigma0)) < 3 * step, (est, sigma0)


def test_no_onset_without_thickening():
    rng = np.random.default_rng(2)
    rate = np.geomspace(1e-6, 1e-1, 26)
    bagnold = noisy(10.0 * rate**2, rng)
    assert math.isnan(analysis.thickening_onset_stress(rate, bagnold))
    hbc = noisy(hb(rate, *HB_TRUE), rng)
    assert math.isnan(analysis.thickening_onset_stress(rate, hbc))
    # frictionless crossover: Bagnold below, shear thinning above, never steeper than 2
    thinning = 10.0 * rate**2 / (1 + (rate / 1e-4) ** 1.5)
    assert math.isnan(analysis.thickening_onset_stress(rate, thinning))
    # thickening from the first point on: the onset lies below the data
    assert math.isnan(analysis.thickening_onset_stress(rate, rate**3))


# ------------------------------------------------------------------------------------------------
# scaling collapse
# ------------------------------------------------------------------------------------------------

COLLAPSE_PHIS = np.array([0.60, 0.61, 0.62, 0.625, 0.63, 0.635, 0.645, 0.65, 0.655, 0.66, 0.67, 0.68])


def master(x, branch, q):
    """Master curves: above, yield stress + critical power law; below, Bagnold crossing over
    to the same critical power law x^q (q = a/b)."""
    return np.where(branch > 0, 1.0 + x**q, x**2 / (1.0 + x ** (2.0 - q)))


def collapse_data(phi_c, a, b, rng=None, rates=17):
    p, r = np.meshgrid(COLLAPSE_PHIS, np.geomspace(1e-6, 1e-2, rates), indexing="ij")
    p, r = p.ravel(), r.ravel()
    d = p - phi_c
    sigma = np.abs(d) ** a * master(r * np.abs(d) ** -b, np.sign(d), a / b)
    if rng is not None:
        sigma = noisy(sigma, rng)
    return p, r, sigma


def test_collapse_coordinates_put_exact_data_on_the_master_curve():
    phi_c, a, b = 0.641, 1.1, 2.3
    p, r, s = collapse_data(phi_c, a, b)
    x, y, branch = analysis.collapse_coordinates(p, r, s, phi_c, a, b)
    np.testing.assert_array_equal(branch, np.where(p > phi_c, 1, -1))
    np.testing.assert_allclose(x, r * np.abs(p - phi_c) ** -b, rtol=1e-12)
    np.testing.assert_allclose(y, master(x, branch, a / b), rtol=1e-10)
    c = analysis.collapse_coordinates(0.641, 1e-3, 1e-2, 0.641, a, b)
    assert c.branch == 0 and math.isnan(c.x) and math.isnan(c.y)


def test_collapse_quality_is_lowest_at_the_truth():
    phi_c, a, b = 0.641, 1.1, 2.3
    p, r, s = collapse_data(phi_c, a, b, np.random.default_rng(4))
    q0 = analysis.collapse_quality(p, r, s, phi_c, a, b)
    # at the truth the spread is the noise (minus what the two splines absorb)
    assert 0.5 * NOISE**2 < q0 < 1.2 * NOISE**2
    for wrong in [(0.643, a, b), (0.639, a, b), (phi_c, a + 0.1, b), (phi_c, a, b + 0.2)]:
        assert analysis.collapse_quality(p, r, s, *wrong) > 3 * q0, wrong
    # outside the data, or a branch with a single curve: no collapse
    assert analysis.collapse_quality(p, r, s, 0.59, a, b) == math.inf
    assert analysis.collapse_quality(p, r, s, 0.675, a, b) == math.inf


def _check_collapse(fit, truth, k=3.5):
    for est, err, true, cap in zip(
        (fit.phi_c, fit.a, fit.b),
        (fit.phi_c_err, fit.a_err, fit.b_err),
        truth,
        (2e-4, 0.02, 0.03),  # 2% noise on 204 points pins them to about these
    ):
        assert 0 < err < cap, (err, cap)
        assert abs(est - true) < k * err, (est, err, true)


def test_collapse_recovers_phi_c_a_b_from_a_guess():
    truth = (0.641, 1.1, 2.3)
    p, r, s = collapse_data(*truth, np.random.default_rng(8))
    fit = analysis.fit_scaling_collapse(p, r, s, phi_c0=0.64)
    _check_collapse(fit, truth)
    assert fit.hb_exponent == pytest.approx(fit.a / fit.b)
    assert fit.viscosity_exponent == pytest.approx(2 * fit.b - fit.a)
    assert 0.7 * NOISE < fit.spread < 1.1 * NOISE
    assert fit.n_points == p.size


def test_collapse_searches_every_gap_without_a_guess():
    # phi_c in another gap (between 0.625 and 0.63), exponents away from the defaults
    truth = (0.6275, 0.8, 2.0)
    p, r, s = collapse_data(*truth, np.random.default_rng(9))
    fit = analysis.fit_scaling_collapse(p, r, s)
    _check_collapse(fit, truth)


def test_collapse_errors_are_calibrated_and_weights_work():
    truth = np.array([0.641, 1.1, 2.3])
    rng = np.random.default_rng(12)
    z = []
    for _ in range(5):
        p, r, s = collapse_data(*truth, rng, rates=11)
        fit = analysis.fit_scaling_collapse(p, r, s, phi_c0=0.641, sigma_err=NOISE * s)
        z.append((np.array([fit.phi_c, fit.a, fit.b]) - truth) / [fit.phi_c_err, fit.a_err, fit.b_err])
        # chi^2 per point with the true errors: (n - n_basis - 3) / n on average
        expect = (fit.n_points - fit.n_basis - 3) / fit.n_points
        assert 0.6 * expect < fit.quality < 1.4 * expect
    z = np.array(z)
    # rms z ~ 1 for calibrated errors (over 40 seeds of 2% noise the rms z of phi_c, a, b are
    # 1.09, 1.06, 1.08); 5 draws: chi2_5 / 5 < 4.1 with 99.9% probability, so rms z < 2.03
    limit = math.sqrt(stats.chi2.ppf(0.999, len(z)) / len(z))
    assert np.all(np.sqrt(np.mean(z**2, axis=0)) < limit), z


def test_collapse_needs_two_curves_each_side():
    p, r, s = collapse_data(0.641, 1.1, 2.3)
    keep = p <= 0.62  # three curves: no gap with two on each side
    with pytest.raises(ValueError):
        analysis.fit_scaling_collapse(p[keep], r[keep], s[keep])


# ------------------------------------------------------------------------------------------------
# nematic order
# ------------------------------------------------------------------------------------------------


def test_perfect_alignment_gives_s2_one_and_the_director():
    rng = np.random.default_rng(0)
    d = np.array([-1.0, 2.0, -2.0]) / 3.0
    signs = rng.choice([-1.0, 1.0], size=500)
    u = signs[:, None] * d[None, :]
    t = analysis.nematic_tensor(u)
    np.testing.assert_allclose(t, 1.5 * (np.outer(d, d) - np.eye(3) / 3), atol=1e-14)
    s2, director = analysis.s2_and_director(t)
    assert s2 == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(director, -d, atol=1e-12)  # sign fixed: x >= 0
    assert director[0] >= 0


def test_isotropic_axes_have_s2_of_order_one_over_sqrt_n():
    rng = np.random.default_rng(1)
    for n in (400, 6400):
        u = rng.standard_normal((n, 3))  # isotropic directions, any length (normalised)
        t = analysis.nematic_tensor(u)
        assert abs(np.trace(t)) < 1e-12
        np.testing.assert_allclose(t, t.T)
        s2 = analysis.s2_and_director(t).s2
        assert 0.1 / math.sqrt(n) < s2 < 2.5 / math.sqrt(n), (n, s2)
    # the mean over samples shrinks like 1/sqrt(N): 16x more particles, 4x smaller
    def mean_s2(n):
        return np.mean([analysis.s2_and_director(analysis.nematic_tensor(rng.standard_normal((n, 3)))).s2 for _ in range(30)])

    small, big = mean_s2(400), mean_s2(6400)
    assert 3.0 < small / big < 5.3


def test_cone_of_axes_has_known_s2_and_director():
    theta = math.radians(30.0)
    d = np.array([0.6, 0.8, 0.0])
    e1 = np.array([0.0, 0.0, 1.0])
    e2 = np.cross(d, e1)
    az = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    u = math.cos(theta) * d + math.sin(theta) * (np.cos(az)[:, None] * e1 + np.sin(az)[:, None] * e2)
    u[::2] *= -1  # the sign of an axis does not matter
    s2, director = analysis.s2_and_director(analysis.nematic_tensor(u))
    assert s2 == pytest.approx((3 * math.cos(theta) ** 2 - 1) / 2, abs=1e-12)  # P2(cos 30) = 0.625
    np.testing.assert_allclose(director, d, atol=1e-12)


def test_time_series_is_averaged_before_diagonalising():
    ux = np.tile([1.0, 0.0, 0.0], (10, 1))
    uy = np.tile([0.0, 1.0, 0.0], (10, 1))
    stack = analysis.nematic_tensor(np.stack([ux, uy]))  # (2, N, 3) -> (2, 3, 3)
    assert stack.shape == (2, 3, 3)
    s2, director = analysis.s2_and_director(stack)
    # <T> = diag(1/4, 1/4, -1/2): S2 = 1/4 (not the mean of the per-frame S2 = 1)
    assert s2 == pytest.approx(0.25, abs=1e-12)
    assert abs(director[2]) < 1e-12
    # a series whose frames agree gives the frame's answer
    z = analysis.s2_and_director(np.stack([stack[0]] * 3))
    assert z.s2 == pytest.approx(1.0) and z.director[0] == pytest.approx(1.0)
    with pytest.raises(ValueError):
        analysis.s2_and_director(np.zeros((3, 4)))


def test_local_alignment():
    u = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 3], [1, 1, 0], [1, 1, 1], [-2, 0, 0]], dtype=float)
    np.testing.assert_allclose(analysis.local_alignment(u), [1.0, -0.5, -0.5, 0.25, 0.0, 1.0], atol=1e-14)
    assert analysis.local_alignment([0.0, 1.0, 0.0]) == pytest.approx(-0.5)


# ------------------------------------------------------------------------------------------------
# beta_xy
# ------------------------------------------------------------------------------------------------


def test_beta_xy_folding():
    eps = 1e-3
    u = np.array(
        [
            [1, 0, 0],
            [1, 1, 0],
            [-1, -1, 0],  # the same axis as (1, 1, 0)
            [1, -1, 0],
            [-1, 1, 0],
            [0, 1, 0],
            [0, -1, 0],  # -90 is +90
            [eps, 1, 0],  # just below +90
            [-eps, 1, 0],  # just above -90
            [eps, -1, 0],  # the same axis as (-eps, 1, 0)
            [1, 1, 5],  # z does not enter
            [-1, 0, 0],
        ],
        dtype=float,
    )
    near = math.degrees(math.atan(1 / eps))
    want = [0, 45, 45, -45, -45, 90, 90, near, -near, -near, 45, 0]
    np.testing.assert_allclose(analysis.beta_xy(u), want, atol=1e-10)
    assert analysis.beta_xy([0.0, 0.0, 1.0]) == 90.0  # no xy projection: the engine's 90
    rng = np.random.default_rng(0)
    v = rng.standard_normal((1000, 3))
    b = analysis.beta_xy(v)
    assert np.all((b > -90) & (b <= 90))
    np.testing.assert_allclose(b, analysis.beta_xy(-v), atol=1e-10)


def test_beta_xy_histogram_density():
    rng = np.random.default_rng(1)
    u = rng.standard_normal((20000, 3))
    u[:, 2] = 0.0  # axes in the xy plane, isotropic: uniform angle
    centres, density, edges = analysis.beta_xy_histogram(u, bins=36)
    assert centres.size == 36 and edges[0] == -90 and edges[-1] == 90
    assert np.sum(density) * 5.0 == pytest.approx(1.0)
    # uniform: 1/180 per degree, each bin ~556 counts (Poisson ~4%)
    np.testing.assert_allclose(density, 1 / 180, rtol=0.2)
    # angles given directly, including both ends (-90 is folded to +90, the last bin)
    h = analysis.beta_xy_histogram(np.array([-90.0, 90.0, 0.1, -0.1, 44.0]), bins=4)
    np.testing.assert_allclose(h.density * 45.0 * 5, [0, 1, 2, 2])
    # axes and their angles give the same histogram
    h2 = analysis.beta_xy_histogram(analysis.beta_xy(u), bins=36)
    np.testing.assert_allclose(h2.density, density)


def test_beta_xy_peak_parabolic_interpolation():
    centres = np.linspace(-87.5, 87.5, 36)
    density = 1.0 - (centres - 7.3) ** 2 / 1000.0
    assert analysis.beta_xy_peak(centres, density) == pytest.approx(7.3, abs=1e-9)
    # sampled angles: Gaussian peak at 12 degrees, sd 15
    rng = np.random.default_rng(5)
    ang = 12.0 + 15.0 * rng.standard_normal(200000)
    c, d, _ = analysis.beta_xy_histogram(ang, bins=36)
    assert abs(analysis.beta_xy_peak(c, d) - 12.0) < 1.0
    # a peak at the wrap-around: -88 and +92 are the same angle, the neighbour of the first bin
    # is the last one
    for peak in (-88.0, 89.0):
        dens = np.exp(3.0 * np.cos(np.radians(2 * (centres - peak))))
        got = analysis.beta_xy_peak(centres, dens)
        assert abs(got - peak) < 0.5, (peak, got)


# ------------------------------------------------------------------------------------------------
# the engine's definitions: the alignment, contact and jamming functions are the core's, held
# against it on the same inputs (bit for bit: they must be the same function, not a close one)
# ------------------------------------------------------------------------------------------------

#: Axes with every edge case of the angle conventions: along z (no xy projection, beta = 90),
#: exactly on the interior bin edges of 4 bins (-45, 0, 45) and at +-90, a zero x component.
SPECIAL_AXES = np.array(
    [
        [0.0, 0.0, 1.0],
        [0.0, 0.0, -2.5],
        [1.0, -1.0, 0.0],
        [1.0, 0.0, 0.0],
        [-3.0, 0.0, 0.7],
        [1.0, 1.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, -1.0, 0.3],
        [-1.0, -1.0, 2.0],
    ]
)


def engine_axes(seed=0, n=200):
    """Random axes of random lengths (the engine normalises them), then the special ones."""
    rng = np.random.default_rng(seed)
    u = rng.standard_normal((n, 3)) * rng.uniform(0.2, 5.0, (n, 1))
    return np.concatenate([u, SPECIAL_AXES])


def test_nematic_tensor_is_the_engines():
    u = engine_axes()
    np.testing.assert_array_equal(analysis.nematic_tensor(u), _core.nematic_tensor(u))
    stack = np.stack([engine_axes(1), engine_axes(2), engine_axes(3)])  # (3, N, 3) -> (3, 3, 3)
    got = analysis.nematic_tensor(stack)
    assert got.shape == (3, 3, 3)
    for frame, t in zip(stack, got):
        np.testing.assert_array_equal(t, _core.nematic_tensor(frame))
    one = np.array([[0.0, 0.0, 4.0]])  # a single axis, along z
    np.testing.assert_array_equal(analysis.nematic_tensor(one), _core.nematic_tensor(one))
    np.testing.assert_allclose(analysis.nematic_tensor(one), np.diag([-0.5, -0.5, 1.0]), atol=1e-15)
    with pytest.raises(ValueError):
        analysis.nematic_tensor(np.zeros((0, 3)))
    with pytest.raises(ValueError):  # a zero axis, refused by the engine
        analysis.nematic_tensor([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def test_s2_and_director_is_the_engines():
    tensors = [analysis.nematic_tensor(engine_axes(s)) for s in range(4)]
    # directors with a zero x component (then y decides the sign), and with an x component
    # below the engine's 1e-12 tolerance that must not decide it
    for d in ([0.0, -0.6, 0.8], [0.0, 0.0, -1.0], [-1e-13, -0.6, 0.8], [-0.6, 0.0, 0.8]):
        d = np.asarray(d) / np.linalg.norm(d)
        tensors.append(1.5 * (np.outer(d, d) - np.eye(3) / 3))
    for t in tensors:
        s2, director = analysis.s2_and_director(t)
        s2_core, director_core = _core.s2_and_director(t)
        assert s2 == s2_core
        np.testing.assert_array_equal(director, director_core)
    zero_x = analysis.s2_and_director(tensors[4])
    np.testing.assert_allclose(zero_x.director, [0.0, 0.6, -0.8], atol=1e-12)
    np.testing.assert_allclose(analysis.s2_and_director(tensors[5]).director, [0.0, 0.0, 1.0], atol=1e-12)
    assert analysis.s2_and_director(tensors[6]).director[1] > 0  # x = -1e-13 counts as zero
    np.testing.assert_allclose(analysis.s2_and_director(tensors[7]).director, [0.6, 0.0, -0.8], atol=1e-12)
    # from axes: the engine's s2(u) is s2_and_director(nematic_tensor(u))
    u = engine_axes(5)
    s2, director = analysis.s2_and_director(analysis.nematic_tensor(u))
    s2_core, director_core = _core.s2(u)
    assert s2 == s2_core
    np.testing.assert_array_equal(director, director_core)
    # a series: the engine's function of the mean tensor
    series = np.stack(tensors[:4])
    s2_core, director_core = _core.s2_and_director(series.mean(axis=0))
    assert analysis.s2_and_director(series).s2 == s2_core


def test_local_alignment_and_beta_xy_are_the_engines():
    u = engine_axes()
    for ours, core in ((analysis.local_alignment, _core.local_alignment), (analysis.beta_xy, _core.beta_xy)):
        np.testing.assert_array_equal(ours(u), core(u))
        stack = np.stack([u, engine_axes(7)])  # (2, N, 3) -> (2, N)
        got = ours(stack)
        assert got.shape == stack.shape[:2]
        np.testing.assert_array_equal(got[1], core(stack[1]))
        for axis in SPECIAL_AXES:  # one axis gives a float
            value = ours(axis)
            assert isinstance(value, float) and value == core(axis[None, :])[0]
    np.testing.assert_array_equal(analysis.beta_xy(SPECIAL_AXES), [90, 90, -45, 0, 0, 45, 90, 90, 45])
    with pytest.raises(ValueError):
        analysis.beta_xy([0.0, 0.0, 0.0])


def test_beta_xy_histogram_is_the_engines():
    u = engine_axes(11, n=500)
    for bins in (1, 4, 7, 36):
        want = _core.beta_xy_histogram(u, bins)
        h = analysis.beta_xy_histogram(u, bins=bins)
        np.testing.assert_array_equal(h.density, want)
        # the angles given directly (the engine's own angles) fall in the same bins
        np.testing.assert_array_equal(analysis.beta_xy_histogram(_core.beta_xy(u), bins=bins).density, want)
        np.testing.assert_array_equal(analysis.beta_xy_histogram(u.reshape(1, -1, 3), bins=bins).density, want)
        assert h.edges[0] == -90 and h.edges[-1] == 90 and h.centres.size == bins
    # bins are closed on their upper edge: -45 is in (-90, -45], 0 in (-45, 0], 45 in (0, 45],
    # and the four axes at 90 (two along z) in (45, 90]
    counts = analysis.beta_xy_histogram(SPECIAL_AXES, bins=4).density * 45.0 * len(SPECIAL_AXES)
    np.testing.assert_allclose(counts, [1, 2, 2, 4])
    np.testing.assert_array_equal(analysis.beta_xy_histogram(SPECIAL_AXES, bins=4).density,
                                  _core.beta_xy_histogram(SPECIAL_AXES, 4))
    # angles exactly on every interior edge of 36 bins, and at -90 (= 90) and 90
    edges = np.arange(-90.0, 90.5, 5.0)
    counts = analysis.beta_xy_histogram(edges, bins=36).density * 5.0 * edges.size
    np.testing.assert_allclose(counts, [1.0] * 35 + [2.0])
    # a single axis along z
    np.testing.assert_array_equal(analysis.beta_xy_histogram([[0.0, 0.0, 1.0]], bins=36).density,
                                  _core.beta_xy_histogram([[0.0, 0.0, 1.0]], 36))


def test_side_end_ratio_is_the_engines():
    side = np.array([0.0, 0.0, 3.0, 1.6, 0.5, 7.0, 1e-300])
    end = np.array([0.0, 4.0, 0.0, 5.0, 0.25, 7.0, 0.0])
    want = [_core.side_end_ratio(s, e) for s, e in zip(side, end)]
    np.testing.assert_array_equal(analysis.side_end_ratio(side, end), want)
    for s, e, w in zip(side, end, want):
        assert analysis.side_end_ratio(s, e) == w
    grid = analysis.side_end_ratio(side[:, None], end[None, :])  # broadcasting
    assert grid.shape == (side.size, end.size)
    assert grid[2, 0] == _core.side_end_ratio(3.0, 0.0) == math.inf


def test_jamming_density_from_compression_is_the_engines():
    phi, comp = cycle()
    branches = {
        "hysteresis": np.where(comp, linear_pressure(phi, 0.705), linear_pressure(phi, 0.6832)),
        "never unjams": linear_pressure(phi, 0.63),
        "unjammed at its top": linear_pressure(phi, 0.75),
        "one jammed stage": linear_pressure(phi, 0.737),
        "clamped": np.sqrt(np.maximum(phi - 0.6801, 0.0)),
        "offset": linear_pressure(phi, 0.6832) + 1e-4,
    }
    for name, p in branches.items():
        for thr in (1e-6, 1e-4):
            got = analysis.jamming_density_from_compression(phi, p, comp, thr)
            want = _core.jamming_density(phi, p, comp, thr)
            np.testing.assert_equal(got, want, err_msg=f"{name}, threshold {thr}")
    assert math.isnan(analysis.jamming_density_from_compression(phi, branches["never unjams"], comp))
    assert math.isnan(analysis.jamming_density_from_compression(phi, branches["unjammed at its top"], comp))
    assert analysis.jamming_density_from_compression(phi, branches["one jammed stage"], comp) == pytest.approx(0.735)
    # compressing given as 0/1 numbers, and a cycle of one stage each way
    assert analysis.jamming_density_from_compression(phi, branches["hysteresis"], comp.astype(int)) == \
        _core.jamming_density(phi, branches["hysteresis"], comp)
    assert analysis.jamming_density_from_compression([0.6, 0.7], [1.0, 0.0], [True, False]) == \
        _core.jamming_density([0.6, 0.7], [1.0, 0.0], [True, False])
    with pytest.raises(ValueError):
        analysis.jamming_density_from_compression(phi, branches["hysteresis"][:-1], comp)


# ------------------------------------------------------------------------------------------------
# contacts
# ------------------------------------------------------------------------------------------------


def test_side_end_ratio_edge_cases():
    assert analysis.side_end_ratio(1.6, 5.0) == pytest.approx(0.32)
    assert analysis.side_end_ratio(3, 0) == math.inf
    assert analysis.side_end_ratio(0, 0) == 0.0
    assert analysis.side_end_ratio(0, 4) == 0.0
    r = analysis.side_end_ratio(np.array([1.0, 2.0, 0.0, 5.0]), np.array([4.0, 0.0, 0.0, 2.0]))
    np.testing.assert_array_equal(r, [0.25, np.inf, 0.0, 2.5])
    with pytest.raises(ValueError):
        analysis.side_end_ratio(-1, 2)


# ------------------------------------------------------------------------------------------------
# jamming density from a compression-decompression cycle
# ------------------------------------------------------------------------------------------------


def cycle(phi_min=0.64, phi_max=0.74, step=0.01):
    """Stage layout of the engine's cycle: phi up to phi_max (compressing), then back down."""
    n = int(round((phi_max - phi_min) / step))
    up = phi_min + step * np.arange(n + 1)
    down = up[-2::-1]
    phi = np.concatenate([up, down])
    compressing = np.concatenate([np.ones(up.size, bool), np.zeros(down.size, bool)])
    return phi, compressing


def linear_pressure(phi, phi_c, k=0.3):
    return np.maximum(k * (phi - phi_c), 0.0)


def test_jamming_density_extrapolates_the_decompression_branch():
    phi, comp = cycle()
    # hysteresis: the compression branch jams later than the decompression branch
    p = np.where(comp, linear_pressure(phi, 0.705), linear_pressure(phi, 0.6832))
    got = analysis.jamming_density_from_compression(phi, p, comp)
    assert got == pytest.approx(0.6832, abs=1e-12)
    # the engine's own test case
    phi2 = [0.64, 0.65, 0.66, 0.67, 0.66, 0.65, 0.64]
    comp2 = [True, True, True, True, False, False, False]
    p2 = [max(0.5 * (x - 0.655), 0.0) for x in phi2]
    assert analysis.jamming_density_from_compression(phi2, p2, comp2) == pytest.approx(0.655, abs=1e-12)


def test_jamming_density_single_jammed_stage_gives_the_midpoint():
    phi, comp = cycle()
    p = linear_pressure(phi, 0.737)  # only the top stage (0.74) is jammed
    assert analysis.jamming_density_from_compression(phi, p, comp) == pytest.approx(0.735, abs=1e-12)


def test_jamming_density_is_clamped_to_the_bracketing_stages():
    phi, comp = cycle()
    # p ~ sqrt(phi - 0.6801): the secant through 0.69 and 0.70 hits zero near 0.666, below the
    # highest unjammed stage 0.68, so the result is clamped there
    p = np.sqrt(np.maximum(phi - 0.6801, 0.0))
    assert analysis.jamming_density_from_compression(phi, p, comp) == pytest.approx(0.68, abs=1e-12)


def test_jamming_density_nan_when_it_never_unjams_or_never_jams():
    phi, comp = cycle()
    assert math.isnan(analysis.jamming_density_from_compression(phi, linear_pressure(phi, 0.63), comp))
    assert math.isnan(analysis.jamming_density_from_compression(phi, linear_pressure(phi, 0.75), comp))


def test_jamming_density_threshold():
    phi, comp = cycle()
    # a residual pressure 1e-4 everywhere: unjammed only for the threshold above it
    p = linear_pressure(phi, 0.6832) + 1e-4
    assert math.isnan(analysis.jamming_density_from_compression(phi, p, comp))
    got = analysis.jamming_density_from_compression(phi, p, comp, jammed_pressure=1e-4)
    # p exactly at the threshold counts as unjammed; the extrapolation of the offset line
    # crosses zero at 0.6832 - 1e-4/0.3
    assert got == pytest.approx(0.6832 - 1e-4 / 0.3, abs=1e-12)


# ------------------------------------------------------------------------------------------------
# jamming density from the yield stress of the flow curves
# ------------------------------------------------------------------------------------------------

JAM_TRUE = (0.6413, 2.0, 1.1)  # phi_c, amplitude, exponent
JAM_PHI = np.array([0.62, 0.63, 0.64, 0.645, 0.65, 0.655, 0.66, 0.67, 0.68, 0.69, 0.70])


def yield_stress(phi, phi_c, amp, alpha):
    return np.where(phi > phi_c, amp * np.maximum(phi - phi_c, 0.0) ** alpha, 0.0)


def test_flow_curve_jamming_noiseless_exact():
    fit = analysis.jamming_density_from_flow_curves(JAM_PHI, yield_stress(JAM_PHI, *JAM_TRUE))
    assert fit.phi_c == pytest.approx(JAM_TRUE[0], abs=1e-8)
    assert fit.amplitude == pytest.approx(JAM_TRUE[1], rel=1e-5)
    assert fit.exponent == pytest.approx(JAM_TRUE[2], rel=1e-6)
    assert fit.n_points == 8  # the three phi below phi_c (sigma_y = 0) are left out


def test_flow_curve_jamming_from_noisy_yield_stress():
    rng = np.random.default_rng(21)
    sy = noisy(yield_stress(JAM_PHI, *JAM_TRUE), rng)
    # with the true errors: the truth within 3 of them
    fit = analysis.jamming_density_from_flow_curves(JAM_PHI, sy, sigma_y_err=NOISE * sy)
    assert 0 < fit.phi_c_err < 1e-3
    assert abs(fit.phi_c - JAM_TRUE[0]) < 3 * fit.phi_c_err
    assert abs(fit.exponent - JAM_TRUE[2]) < 3 * fit.exponent_err
    assert 0.64 <= fit.phi_c < 0.645  # bounded by the bracketing flow curves
    # errors from the scatter (8 points, 5 dof): Student t instead of 3 sigma
    scaled = analysis.jamming_density_from_flow_curves(JAM_PHI, sy)
    t999 = stats.t.ppf(0.9995, scaled.n_points - 3)
    assert abs(scaled.phi_c - fit.phi_c) < 1e-7  # same relative weights, same estimate
    assert abs(scaled.phi_c - JAM_TRUE[0]) < t999 * scaled.phi_c_err
    fixed = analysis.jamming_density_from_flow_curves(JAM_PHI, sy, exponent=JAM_TRUE[2])
    assert fixed.exponent == JAM_TRUE[2] and fixed.exponent_err == 0.0
    assert fixed.phi_c_err < fit.phi_c_err  # one parameter less to share the information
    assert abs(fixed.phi_c - JAM_TRUE[0]) < 3 * fixed.phi_c_err


def test_flow_curve_jamming_errors_are_calibrated():
    rng = np.random.default_rng(22)
    z = []
    for _ in range(150):
        sy = noisy(yield_stress(JAM_PHI, *JAM_TRUE), rng)
        fit = analysis.jamming_density_from_flow_curves(JAM_PHI, sy, sigma_y_err=NOISE * sy)
        z.append((fit.phi_c - JAM_TRUE[0]) / fit.phi_c_err)
    assert 0.55 < fraction_within(z) < 0.80, fraction_within(z)
    assert fraction_within(z, 3.0) > 0.97
