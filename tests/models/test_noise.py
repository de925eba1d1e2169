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


def test_a_scenario_tells_the_identifier_its_solver_tolerances_and_noise():
    sc = load_scenario("paper").replace({"noise.angle": 2e-3, "noise.rate": 1e-3, "noise.bandwidth": 4.0,
                                         "simulation.rtol": 1e-10, "simulation.atol": 1e-12})
    res = sc.build().estimator_block.resolution
    assert (res.rtol, res.atol, res.noise_time) == (1e-10, 1e-12, 1.0 / 8.0)
    assert res.noise == {"q1": 2e-3, "q2": 2e-3, "e_q1": 2e-3, "e_q2": 2e-3,
                         "qd1": 1e-3, "qd2": 1e-3, "e_qd1": 1e-3, "e_qd2": 1e-3}
    quiet = load_scenario("paper").build().estimator_block.resolution
    assert quiet.noise == {} and quiet.rtol == load_scenario("paper").simulation.rtol


def test_the_noisy_paper_default_runs_with_a_floor_and_a_record(tmp_path):
    # The default exact update on noisy data: no round-off triggers at the set-point (the
    # floor is the noise's), and every event records what the identifier did.
    sc = load_scenario("paper").replace({"noise.angle": 1e-4, "noise.rate": 1e-3, "simulation.horizon": 40.0})
    case = sc.build()
    events = balsi.simulate(case).events.filter(block="identifier")
    floor = 0.5 * 4.0**2 * (2 * 1e-4**2 + 2.5 * 2 * 1e-3**2)  # V at noise_peak·RMS, the states at ~0 error
    late = [ev for ev in events if ev.t > 20.0]
    assert late and all(ev.info["kind"] == "period" for ev in late)
    assert all(ev.info["floor"] >= floor for ev in events)
    err = np.linalg.norm(events[-1].info["theta_after"][:4] - case.theta_true[:4])
    assert err < 0.05 * np.linalg.norm(case.theta_true[:4])
    for key in ("cond", "sensitivity", "deferred", "misfit", "fallback"):
        assert key in events[-1].info


@pytest.mark.parametrize("settings, match", [
    ({"identifier.fallback": "maybe"}, 'identifier.fallback: expected one of "relaxed", "error"'),
    ({"identifier.update": "relaxed", "identifier.fallback": "error"},
     'identifier.fallback: applies to identifier.update = "exact" only'),
])
def test_bad_fallback_keys_are_refused(settings, match):
    with pytest.raises(balsi.ScenarioError, match=match):
        load_scenario("paper").replace(settings)


def test_the_fallback_key_reaches_the_update_and_survives_a_round_trip():
    sc = load_scenario("paper").replace({"identifier.fallback": "error"})
    assert sc.build().estimator_block.update_law.fallback == "error"
    again = type(sc).from_toml_text(sc.to_toml())
    assert again.identifier.fallback == "error" and 'fallback = "error"' in sc.to_toml()
    assert "fallback" not in load_scenario("paper").to_toml()  # the default is left out
