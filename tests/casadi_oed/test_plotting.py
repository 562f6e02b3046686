"""Figures: each plotting function draws what its title says."""

import matplotlib.pyplot as plt
import numpy as np

import casadi_oed as oed
from casadi_oed.plotting import (
    plot_bode_uncertainty,
    plot_ellipsoid,
    plot_nyquist_uncertainty,
    plot_residual_tests,
)
from casadi_oed.residuals import residual_tests


def make_region():
    structure = oed.OE(1, 1)
    information = 500 * np.array([[19.60784, -9.68858], [-9.68858, 14.55730]])  # case C2
    return oed.UncertaintyRegion(
        oed.Ellipsoid([0.36, -0.7], information, 5.991465, 0.95), structure
    )


def test_bode_band_brackets_the_nominal_and_the_samples_stay_near_it():
    region = make_region()
    omega = np.geomspace(1e-2, np.pi, 50)
    axes = plot_bode_uncertainty(region, omega, true_theta=[0.36, -0.7], samples=5, rng=0)
    magnitude = axes[0]
    band = magnitude.collections[0].get_paths()[0].vertices[:, 1]
    nominal = 20 * np.log10(np.abs(region.structure.freqresp([0.36, -0.7], omega)[0]))
    assert band.min() < nominal.min() and band.max() > nominal.max()
    labels = [line.get_label() for line in magnitude.get_lines()]
    assert r"G($\hat\theta$)" in labels and "G0" in labels
    assert len(magnitude.get_lines()) == 5 + 2  # samples, nominal, true system
    plt.close("all")


def test_nyquist_draws_one_ellipse_per_frequency():
    axis = plot_nyquist_uncertainty(
        make_region(), np.linspace(0, np.pi, 100), ellipse_omega=[0.1, 1.0]
    )
    assert len(axis.get_lines()) == 1 + 2 + 2  # curve, two ellipses, two axis lines
    plt.close("all")


def test_ellipsoid_projection_boundary_is_at_the_chi2_level():
    region = make_region()
    axis = plot_ellipsoid(region.ellipsoid, true_theta=[0.36, -0.7])
    boundary = axis.get_lines()[0].get_xydata()
    np.testing.assert_allclose(region.ellipsoid.distance(boundary), 1.0, rtol=1e-9)
    plt.close("all")


def test_residual_plot_reports_the_verdict():
    plant = oed.Plant(oed.OE(1, 1), [0.36, -0.7], 0.1)
    rng = np.random.default_rng(0)
    data = oed.simulate(plant, rng.standard_normal(1000), rng=rng)
    analysis = residual_tests(oed.identify(plant.structure, data), data)
    top, bottom = plot_residual_tests(analysis)
    assert ("NOT" in top.get_title()) != analysis.white
    assert ("NOT" in bottom.get_title()) != analysis.independent
    plt.close("all")


def test_spectra_and_signal_plots():
    from casadi_oed.design import least_costly_design
    from casadi_oed.design.constraints import ApplicationConstraint
    from casadi_oed.plotting import plot_signals, plot_spectra
    from casadi_oed.spectra import MASpectrum, MultisineSpectrum

    def design(spectrum):
        return least_costly_design(
            oed.Experiment(oed.FIR(2), [10.0, -9.0], 1.0, 500, setting="open"),
            [ApplicationConstraint(np.array([[1.0, 0.5], [0.5, 1.0]]), 0.01)],
            spectrum=spectrum,
        )

    shaped, lines = design(MASpectrum(4)), design(MultisineSpectrum([0.5, 2.0]))
    omega = np.linspace(1e-3, np.pi, 300)
    axis = plot_spectra({"MA": shaped, "lines": lines}, omega)
    np.testing.assert_allclose(
        axis.get_lines()[0].get_ydata(),
        np.maximum(shaped.spectrum(omega), 1e-8 * shaped.spectrum(omega).max()),
        rtol=1e-12,
    )
    assert len(axis.collections) == 1  # the multisine stems
    axes = plot_signals({"a": np.ones(10), "b": 2 * np.ones(10)})
    assert "power 4" in axes[1].get_title()
    plt.close("all")
