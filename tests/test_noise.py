"""Smooth, reproducible band-limited measurement noise."""

import numpy as np
import pytest

import balsi
from balsi.core import InvalidArgumentError
from balsi.models import BandLimitedNoise, TwoLinkArm, noisy_plant
from balsi.scenario import load_scenario


def test_noise_power_band_and_reproducibility():
    n = BandLimitedNoise([0.01, 0.003], 2, bandwidth=2.0, components=24, seed=5)
    t = np.arange(0.0, 400.0, 0.02)
    y = n.sample(t)
    np.testing.assert_allclose(np.sqrt(np.mean(y**2, axis=1)), [0.01, 0.003], rtol=0.05)
    spec = np.abs(np.fft.rfft(y[0])) ** 2
    freq = np.fft.rfftfreq(t.size, 0.02)
    assert spec[freq > 2.05].sum() < 1e-3 * spec.sum()  # band-limited to 2 Hz
    same = BandLimitedNoise([0.01, 0.003], 2, bandwidth=2.0, components=24, seed=5)
    np.testing.assert_array_equal(n(12.345), same(12.345))
    assert not np.allclose(n.sample(t[:50]), BandLimitedNoise([0.01, 0.003], 2, 2.0, 24, seed=6).sample(t[:50]))
    np.testing.assert_allclose(n.sample([1.5])[:, 0], n(1.5))


def test_noisy_plant_measures_truth_plus_noise():
    noisy = load_scenario("paper").replace({"noise.angle": 2e-3, "noise.rate": 1e-3, "noise.seed": 4,
                                            "simulation.horizon": 2.0})
    case = noisy.build()
    res = balsi.simulate(case)
    nq, nqd = case.plant_block.noise
    truth = np.array([res.state(f"{case.plant_block.name}_{s}") for s in ("q1", "q2", "qd1", "qd2")])
    meas = np.array([res.output(s) for s in ("q1", "q2", "qd1", "qd2")])
    expected = np.vstack([nq.sample(res.t), nqd.sample(res.t)])
    np.testing.assert_allclose(meas - truth, expected, atol=1e-12)
    rerun = balsi.simulate(noisy.build())
    np.testing.assert_array_equal(rerun.x, res.x)


def test_noise_errors():
    with pytest.raises(InvalidArgumentError, match="std must be finite and >= 0"):
        BandLimitedNoise(-1.0, 2)
    with pytest.raises(InvalidArgumentError, match="std must have length 2"):
        BandLimitedNoise([0.1, 0.2, 0.3], 2)
    with pytest.raises(InvalidArgumentError, match="bandwidth must be a positive number"):
        BandLimitedNoise(0.1, 2, bandwidth=0.0)
    with pytest.raises(InvalidArgumentError, match="components must be a positive int"):
        BandLimitedNoise(0.1, 2, components=0)
    with pytest.raises(InvalidArgumentError, match="n_channels must be a positive int"):
        BandLimitedNoise(0.1, 0)
    with pytest.raises(TypeError, match="model must be an EulerLagrangeModel"):
        noisy_plant("arm", 0.1)
    assert noisy_plant(TwoLinkArm(), 0.0).name == "arm"
