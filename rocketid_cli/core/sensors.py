"""The sensor model: sampling, delay, constant bias, Gaussian noise, dropouts and spikes.

A channel's reading at sample time t_k is

    y_k = x(t_k - delay) + b + n_k,   n_k ~ N(0, sigma²),   b = bias + N(0, bias_std²)

with x linearly interpolated from the simulator's fine steps. A dropout replaces y_k by NaN
with probability ``dropout``; a spike adds ±``spike_size`` with probability ``spike``.
Every draw comes from the ``np.random.Generator`` passed in, in a fixed order, so a seed
gives the same readings every time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Channel:
    """Error model of one sensor channel (units of the channel, SI)."""

    noise: float = 0.0
    bias: float = 0.0
    bias_std: float = 0.0
    delay: float = 0.0  # s
    dropout: float = 0.0  # probability per sample
    spike: float = 0.0  # probability per sample
    spike_size: float = 0.0


def sample_times(t_start, t_end, rate_hz):
    """Return the sample times k / rate_hz in [t_start, t_end] (s)."""
    k0 = int(np.ceil(t_start * rate_hz - 1e-9))
    k1 = int(np.floor(t_end * rate_hz + 1e-9))
    return np.arange(k0, k1 + 1) / rate_hz


def read(channel: Channel, t_fine, x_fine, t_samples, rng: np.random.Generator):
    """Return (readings (n,), realised bias) for one channel."""
    n = t_samples.shape[0]
    truth = np.interp(t_samples - channel.delay, t_fine, x_fine)
    bias = channel.bias + (rng.normal(0.0, channel.bias_std) if channel.bias_std > 0 else 0.0)
    noise = rng.normal(0.0, channel.noise, n) if channel.noise > 0 else np.zeros(n)
    y = truth + bias + noise
    if channel.spike > 0:
        hit = rng.random(n) < channel.spike
        sign = np.where(rng.random(n) < 0.5, -1.0, 1.0)
        y = np.where(hit, y + sign * channel.spike_size, y)
    if channel.dropout > 0:
        y = np.where(rng.random(n) < channel.dropout, np.nan, y)
    return y, float(bias)
