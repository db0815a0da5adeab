"""The measurement noise diagnose compares its residuals with (tdem.app.comparison.noise_floor): local
quadratic fits of the data alone give the per-sample scatter back, at the rates field data come at.
At 25 Hz its 0.12 s windows held three samples, which a quadratic fits exactly: the floor came out
as 4e-15 m for 5 cm of noise, and every verdict then called what was left 1e13 noise floors."""

import numpy as np
import pytest

from tdem.app.comparison import noise_floor
from tdem.app.measurement import Measurement, Track


def _flights(rate: float, noise: float, seed: int = 1) -> Measurement:
    """Two tracks of parabolic flights (g = 9.81 m/s^2) that bounce every 0.9 s, sampled at rate
    [Hz] with Gaussian noise [m] per coordinate."""
    rng = np.random.default_rng(seed)
    tracks = {}
    for k, v0 in enumerate(([4.0, 0.5, 4.4], [6.0, -1.0, 3.0])):
        t = np.arange(0.0, 8.0, 1.0 / rate)
        tau = np.mod(t, 0.9)  # time since the last bounce
        v0 = np.asarray(v0)
        p = np.outer(t, v0 * [1, 1, 0]) + np.outer(v0[2] * tau - 4.905 * tau * tau, [0, 0, 1])
        tracks[f"b{k}"] = Track(t, p + rng.normal(0.0, noise, p.shape))
    return Measurement("made in the test", tracks)


@pytest.mark.parametrize("rate, noise", [(50.0, 0.01), (25.0, 0.05), (10.0, 0.1), (100.0, 0.005)])
def test_the_noise_floor_is_the_scatter_the_data_were_given(rate, noise):
    floor = noise_floor(_flights(rate, noise))
    assert floor == pytest.approx(np.sqrt(3.0) * noise, rel=0.2), floor
