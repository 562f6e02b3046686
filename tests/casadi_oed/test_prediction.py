"""predict / compare / fit, Dataset with a sampling time, Estimate.summary.

Independent references: the k-step prediction error of the true model is
exactly H̄_k e (the first k impulse-response terms of H applied to the noise,
Ljung (3.31)), the 1-step predictor is y − ε of the estimator, the simulation is
scipy's ``lfilter`` of G, the fit is computed by hand, and transfer functions
with Ts are checked with python-control's ``frequency_response``.
"""

import control
import numpy as np
import pytest
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.prediction import compare, fit_percent, predict

ARMAX = oed.ARMAX(na=2, nb=2, nc=1, nk=1)
THETA = np.array([-1.5, 0.7, 1.0, 0.5, 0.6])  # A = 1 − 1.5 z⁻¹ + 0.7 z⁻², C = 1 + 0.6 z⁻¹


def _open_loop(n=3000, seed=0, sampling_time=None):
    rng = np.random.default_rng(seed)
    plant = oed.Plant(ARMAX, THETA, 0.2)
    return oed.simulate(plant, rng.standard_normal(n), rng=rng, sampling_time=sampling_time)


@pytest.mark.parametrize("horizon", [1, 2, 5])
def test_k_step_prediction_error_of_the_true_model_is_the_truncated_noise(horizon):
    data = _open_loop()
    predicted = predict((ARMAX, THETA), data, horizon)
    p = ARMAX.polynomials(THETA)
    impulse = np.zeros(horizon)
    impulse[0] = 1.0
    truncated = lfilter(p["c"], p["a"], impulse)  # h_0..h_{k−1} of H = C/A
    np.testing.assert_allclose(data.y - predicted, lfilter(truncated, 1.0, data.noise), atol=1e-9)


def test_one_step_prediction_is_what_the_estimator_minimises():
    data = _open_loop()
    eps = ARMAX.prediction_error(THETA, data.u, data.y)
    np.testing.assert_allclose(predict((ARMAX, THETA), data, 1), data.y - eps, atol=1e-10)


def test_simulation_and_the_fit_in_percent():
    data = _open_loop()
    p = ARMAX.polynomials(THETA)
    simulated = lfilter(p["b"], p["a"], data.u)
    np.testing.assert_allclose(predict((ARMAX, THETA), data, np.inf), simulated, atol=1e-12)
    result = compare((ARMAX, THETA), data)
    by_hand = 100 * (
        1 - np.sqrt(np.sum((data.y - simulated) ** 2) / np.sum((data.y - data.y.mean()) ** 2))
    )
    assert result.fit == pytest.approx(by_hand, rel=1e-12)
    assert result.to_dict() == {"fit_percent": result.fit, "horizon": None, "simulation": True}
    # Longer horizons predict worse than one step, never better (noise variance grows with k).
    fits = [compare((ARMAX, THETA), data, k).fit for k in (1, 3, 10)]
    assert fits[0] > fits[1] > fits[2] > result.fit - 5


def test_identified_model_reproduces_fresh_validation_data():
    data = _open_loop(n=4000, seed=1)
    estimation, validation = data.split(0.5)
    estimate = oed.identify(ARMAX, estimation)
    truth, model = compare((ARMAX, THETA), validation), compare(estimate, validation)
    # The estimate's fit is within a percent of the true model's on data it never saw.
    assert abs(model.fit - truth.fit) < 1.0
    assert estimate.metadata["fit_percent"] == pytest.approx(
        fit_percent(estimation.y, predict(estimate, estimation, 1)), rel=1e-9
    )


def test_comparison_plot_labels_the_fit(tmp_path):
    import matplotlib.pyplot as plt

    data = _open_loop(n=500, sampling_time=0.05)
    axis = compare((ARMAX, THETA), data).plot()
    assert axis.get_xlabel() == "time [s]" and axis.get_ylabel() == "output y"
    assert "fit" in axis.get_legend().get_texts()[1].get_text()
    assert axis.lines[0].get_xdata()[-1] == pytest.approx(499 * 0.05)
    plt.close("all")


def test_prediction_errors():
    data = _open_loop(n=200)
    with pytest.raises(InputError, match="horizon must be a positive integer"):
        predict((ARMAX, THETA), data, 0)
    with pytest.raises(InputTypeError, match="model must be an Estimate"):
        predict("model", data)
    with pytest.raises(InputTypeError, match="data must be a Dataset"):
        predict((ARMAX, THETA), data.y)
    with pytest.raises(InputError, match="measured is constant"):
        fit_percent(np.ones(5), np.zeros(5))
    with pytest.raises(DimensionError, match="measured has shape"):
        fit_percent(np.ones(5), np.zeros(4))


def test_sampling_time_reaches_the_transfer_functions():
    data = _open_loop(n=2000, sampling_time=0.05)
    assert data.time[-1] == pytest.approx(1999 * 0.05)
    estimate = oed.identify(ARMAX, data)
    assert estimate.sampling_time == 0.05
    g, h = estimate.transfer_functions()
    assert g.dt == 0.05 and h.dt == 0.05
    # python-control with Ts: frequency in rad/s, ω_s = ω T_s rad/sample.
    omega = np.array([0.1, 1.0, 2.5])
    response = control.frequency_response(g, omega / 0.05).complex.ravel()
    np.testing.assert_allclose(response, estimate.freqresp(omega)[0], rtol=1e-10)
    # Without Ts, dt=True as before.
    assert oed.identify(ARMAX, _open_loop(n=2000)).transfer_functions()[0].dt is True


def test_dataset_split_detrend_and_save_keep_the_description(tmp_path):
    data = oed.Dataset(
        np.arange(10.0),
        2 * np.arange(10.0) + 3,
        sampling_time=0.1,
        names=("V", "p"),
        units=("V", "bar"),
    )
    first, second = data.split(0.3)
    assert (first.n_samples, second.n_samples) == (3, 7)
    assert second.u[0] == 3.0 and second.sampling_time == 0.1 and second.names == ("V", "p")
    assert data.split(4)[0].n_samples == 4
    np.testing.assert_allclose(data.detrend("linear").y, 0.0, atol=1e-12)
    np.testing.assert_allclose(data.detrend().u, np.arange(10.0) - 4.5)
    loaded = oed.Dataset.load(data.save(tmp_path / "data.json"))
    assert (loaded.sampling_time, loaded.names, loaded.units) == (0.1, ("V", "p"), ("V", "bar"))
    with pytest.raises(InputError, match="at must leave samples on both sides"):
        data.split(10)
    with pytest.raises(InputError, match="sampling_time must be finite and > 0"):
        oed.Dataset(np.ones(3), np.ones(3), sampling_time=-1.0)
    with pytest.raises(InputError, match="kind must be 'constant' or 'linear'"):
        data.detrend("quadratic")


def test_estimate_summary_and_repr():
    data = _open_loop(n=2000, sampling_time=0.05)
    estimate = oed.identify(ARMAX, data)
    text = estimate.summary()
    sd = np.sqrt(np.diag(estimate.covariance))
    assert f"a1 = {estimate.theta[0]: .6g} ± {sd[0]:.3g}" in text
    assert "Ts = 0.05 s" in text and "FPE" in text and "AIC" in text
    k, n, v = 5, 2000, estimate.noise_variance
    assert estimate.fpe == pytest.approx(v * (1 + k / n) / (1 - k / n))
    assert estimate.aic == pytest.approx(n * np.log(v) + 2 * k + n * (np.log(2 * np.pi) + 1))
    assert repr(estimate).startswith("Estimate(ARMAX(na=2, nb=2, nc=1, nk=1), theta=[")
