"""Dataset.merge (several experiments as one data set) and identification on it.

The merged criterion is the sum over the records, each predictor started at rest
at its record's first sample; checked against the ARX least-squares closed form
on the stacked regressors, against scipy's least_squares for an OE model, and
against the sum of the records' informations (6.7).
"""

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.signal import lfilter

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError, InputTypeError
from casadi_oed.information import information_from_data


def experiments(structure, theta, lengths, seed=0, offsets=None):
    plant = oed.Plant(structure, theta, 0.05)
    rng = np.random.default_rng(seed)
    out = []
    for index, n in enumerate(lengths):
        data = oed.simulate(plant, rng.standard_normal(n), rng=rng, sampling_time=0.1)
        if offsets is not None:
            data = oed.Dataset(data.u + offsets[index], data.y + offsets[index], sampling_time=0.1)
        out.append(oed.Dataset(data.u, data.y, data.r, data.noise, metadata={"run": index},
                               sampling_time=0.1))  # fmt: skip
    return out


def test_merge_keeps_each_experiment_and_round_trips_through_files(tmp_path):
    parts = experiments(oed.ARX(2, 2, 1), [-1.2, 0.5, 1.0, 0.4], [300, 200, 250])
    merged = oed.Dataset.merge(*parts)
    assert merged.n_experiments == 3 and merged.boundaries == (300, 500)
    assert merged.n_samples == 750
    for original, back in zip(parts, merged.experiments(), strict=True):
        for name in ("u", "y", "r", "noise"):
            np.testing.assert_array_equal(getattr(back, name), getattr(original, name))
        assert back.metadata == original.metadata and back.boundaries == ()
    from_list = oed.Dataset.merge(parts)  # a list works too
    assert from_list.boundaries == merged.boundaries
    np.testing.assert_array_equal(from_list.y, merged.y)
    again = oed.Dataset.merge(merged, parts[0])  # merging a merged set flattens it
    assert again.boundaries == (300, 500, 750)
    for suffix in ("npz", "json"):
        path = merged.save(tmp_path / f"merged.{suffix}")
        loaded = oed.Dataset.load(path)
        assert loaded.boundaries == merged.boundaries
        np.testing.assert_array_equal(loaded.u, merged.u)
        assert loaded.metadata == merged.metadata


def test_identify_on_merged_arx_data_is_the_stacked_least_squares():
    structure, theta0 = oed.ARX(2, 2, 1), np.array([-1.2, 0.5, 1.0, 0.4])
    parts = experiments(structure, theta0, [300, 200, 250], seed=1)
    merged = oed.Dataset.merge(*parts)
    estimate = oed.identify(structure, merged)
    rows, targets = [], []
    for part in parts:  # regressors of each record, started at rest (zeros before t = 0)
        u, y = part.u, part.y
        shifted = lambda x, lag: np.concatenate([np.zeros(lag), x[:-lag]])  # noqa: E731
        rows.append(np.column_stack([-shifted(y, 1), -shifted(y, 2), shifted(u, 1), shifted(u, 2)]))
        targets.append(y)
    reference = np.linalg.lstsq(np.vstack(rows), np.concatenate(targets), rcond=None)[0]
    np.testing.assert_allclose(estimate.theta, reference, rtol=1e-9, atol=1e-12)
    # The naive concatenation runs the predictor across the seams: another estimate.
    naive = oed.identify(structure, oed.Dataset(merged.u, merged.y))
    assert np.max(np.abs(naive.theta - reference)) > 1e-6
    # Information (6.7): the sum of the records' informations at θ̂.
    summed = sum(
        information_from_data(structure, estimate.theta, part, estimate.noise_variance)
        for part in parts
    )
    np.testing.assert_allclose(estimate.information, summed, rtol=1e-9)


def test_identify_on_merged_oe_data_minimises_the_summed_criterion():
    structure, theta0 = oed.OE(1, 1, 1), np.array([0.6, -0.9])
    parts = experiments(structure, theta0, [250, 250], seed=2, offsets=[0.0, 0.0])
    merged = oed.Dataset.merge(*parts)
    estimate = oed.identify(structure, merged)

    def residuals(theta):
        b, f = theta
        return np.concatenate([p.y - lfilter([0.0, b], [1.0, f], p.u) for p in parts])

    reference = least_squares(residuals, theta0, xtol=1e-14, ftol=1e-14, gtol=1e-14).x
    np.testing.assert_allclose(estimate.theta, reference, rtol=1e-7)
    assert estimate.noise_variance == pytest.approx(np.mean(residuals(reference) ** 2), rel=1e-9)


def test_detrend_works_per_experiment():
    parts = experiments(oed.ARX(1, 1, 1), [-0.5, 1.0], [100, 120], offsets=[2.0, -3.0])
    merged = oed.Dataset.merge(*parts).detrend()
    for part in merged.experiments():
        assert abs(part.u.mean()) < 1e-12 and abs(part.y.mean()) < 1e-12


def test_merge_and_merged_data_errors():
    parts = experiments(oed.ARX(1, 1, 1), [-0.5, 1.0], [100, 120])
    other = oed.Dataset(parts[1].u, parts[1].y, sampling_time=0.2)
    with pytest.raises(InputError, match="sampling_time"):
        oed.Dataset.merge(parts[0], other)
    with pytest.raises(InputTypeError, match="merge needs"):
        oed.Dataset.merge(parts[0], "data")
    merged = oed.Dataset.merge(*parts)
    with pytest.raises(InputError, match="merges 2 experiments"):
        merged.split(0.5)
    with pytest.raises(InputError, match="boundaries"):
        oed.Dataset(parts[0].u, parts[0].y, boundaries=(50, 20))
    with pytest.raises(InputError, match="boundaries"):
        oed.Dataset(parts[0].u, parts[0].y, boundaries=(100,))
    short = oed.Dataset.merge(
        parts[0], oed.Dataset(parts[1].u[:2], parts[1].y[:2], sampling_time=0.1)
    )
    with pytest.raises(DimensionError, match="longest lag"):
        oed.identify(oed.ARX(3, 3, 1), short)
