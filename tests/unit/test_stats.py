"""core.stats: the whiteness test the velocity-noise search is gated on."""

import numpy as np

from rocketid_cli.core.stats import chi2_quantile, ljung_box


def test_ljung_box_passes_white_noise_at_its_level_and_fails_a_correlated_series():
    rng = np.random.default_rng(7)
    limit = chi2_quantile(0.99, 10)
    rejected = sum(ljung_box(rng.standard_normal(400), 10) > limit for _ in range(500))
    assert rejected <= 12, rejected  # 1 % of 500 is 5; 12 is past three of its binomial sigmas
    # a first-order process with 0.5 of each sample carried to the next, as an error in a
    # state carries from step to step
    e = rng.standard_normal(400)
    ar = np.empty_like(e)
    ar[0] = e[0]
    for k in range(1, e.size):
        ar[k] = 0.5 * ar[k - 1] + e[k]
    assert ljung_box(ar, 10) > 3 * limit


def test_ljung_box_of_a_constant_is_zero():
    assert ljung_box(np.full(50, 3.0), 5) == 0.0
