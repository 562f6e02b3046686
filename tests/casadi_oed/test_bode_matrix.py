"""The Bode magnitude matrix of a multivariable model with its uncertainty band."""

import matplotlib.pyplot as plt
import numpy as np
import pytest

from casadi_oed import plot_bode_matrix
from casadi_oed.errors import DimensionError, InputError
from tests.bad_input_tables import raises_named, table


@pytest.fixture(scope="module")
def world():
    omega = np.logspace(-2, np.log10(np.pi), 30)
    z = np.exp(1j * omega)
    # G_ij = (i + 1)(j + 2) / (z − 0.5 + 0.1 j): every channel different.
    response = np.array(
        [[(i + 1) * (j + 2) / (z - 0.5 + 0.1 * j) for j in range(3)] for i in range(2)]
    ).transpose(2, 0, 1)
    lower, upper = 0.8 * np.abs(response), 1.25 * np.abs(response)
    return omega, response, (lower, upper)


def test_one_panel_per_channel_with_its_band(world):
    omega, response, band = world
    axes = plot_bode_matrix(
        omega, response, band=band, reference=1.1 * response,
        input_names=["a", "b", "c"], output_names=["x", "y"],
    )  # fmt: skip
    assert axes.shape == (2, 3)
    for i in range(2):
        for j in range(3):
            ax = axes[i, j]
            assert ax.get_title() == f"{'abc'[j]} → {'xy'[i]}"
            model, truth = ax.get_lines()
            np.testing.assert_allclose(model.get_ydata(), 20 * np.log10(np.abs(response[:, i, j])))
            np.testing.assert_allclose(
                truth.get_ydata(), 20 * np.log10(1.1 * np.abs(response[:, i, j]))
            )
            vertices = ax.collections[0].get_paths()[0].vertices[:, 1]
            bounds = 20 * np.log10(np.r_[band[0][:, i, j], band[1][:, i, j]])
            assert vertices.min() == pytest.approx(bounds.min())
            assert vertices.max() == pytest.approx(bounds.max())
    assert axes[1, 0].get_xlabel() == "ω [rad/sample]"
    plt.close("all")


def test_hertz_axis_with_a_sampling_time(world):
    omega, response, _ = world
    axes = plot_bode_matrix(omega, response, sampling_time=0.01)
    np.testing.assert_allclose(axes[0, 0].get_lines()[0].get_xdata(), omega / (2 * np.pi * 0.01))
    assert axes[-1, -1].get_xlabel() == "frequency [Hz]"
    plt.close("all")


CASES = [
    (
        "response 2-D",
        lambda w: plot_bode_matrix(w[0], w[1][:, 0]),
        DimensionError,
        ("response", "(F, p, m)"),
    ),
    (
        "frequency count",
        lambda w: plot_bode_matrix(w[0][:-1], w[1]),
        DimensionError,
        ("response", "29"),
    ),
    (
        "band shape",
        lambda w: plot_bode_matrix(w[0], w[1], band=(w[2][0][:, :1], w[2][1])),
        DimensionError,
        ("lower", "match"),
    ),
    ("band form", lambda w: plot_bode_matrix(w[0], w[1], band=w[2][0]), InputError, ("band",)),
    (
        "names count",
        lambda w: plot_bode_matrix(w[0], w[1], input_names=["a"]),
        DimensionError,
        ("input_names", "3 channels"),
    ),
]


@table(CASES)
def test_bad_input(world, call, error, words):
    raises_named(world, call, error, words)
    plt.close("all")


def test_mimo_bracket_figure_draws_the_bracket_and_its_gap():
    """Top row: nominal, bound and upper in dB with the [lower, upper] band; bottom: the gap."""
    from casadi_oed import MIMOValidationReport, MIMOWorstCase, plot_mimo_bracket
    from casadi_oed.errors import InputTypeError
    from casadi_oed.robustness import MIMORobustStability

    omega = np.geomspace(0.01, 3.0, 12)
    nominal = 1.0 + omega
    lower, upper = 1.1 * nominal, 1.3 * nominal
    bracket = MIMOWorstCase(omega, lower, upper, nominal, np.zeros((12, 2)), "sensitivity")
    stability = MIMORobustStability(omega, np.full(12, 0.2))
    report = MIMOValidationReport(
        {"sensitivity": bracket}, {"sensitivity": np.full(12, 5.0)}, stability, []
    )
    axes = plot_mimo_bracket(report)
    assert axes.shape == (2, 1)
    top, bottom = axes[:, 0]
    nominal_line, bound_line, upper_line = top.get_lines()
    np.testing.assert_allclose(nominal_line.get_ydata(), 20 * np.log10(nominal))
    np.testing.assert_allclose(bound_line.get_ydata(), 20 * np.log10(5.0))
    np.testing.assert_allclose(upper_line.get_ydata(), 20 * np.log10(upper))
    band = top.collections[0].get_paths()[0].vertices[:, 1]
    assert band.min() == pytest.approx(20 * np.log10(lower.min()))
    assert band.max() == pytest.approx(20 * np.log10(upper.max()))
    np.testing.assert_allclose(bottom.get_lines()[0].get_ydata(), (upper - lower) / upper)
    plt.close("all")
    with pytest.raises(InputTypeError, match="report must be a MIMOValidationReport"):
        plot_mimo_bracket({"sensitivity": bracket})


def test_bode_matrix_labels_replace_the_defaults_and_typos_are_named(world):
    omega, response, band = world
    axes = plot_bode_matrix(omega, response, band=band, labels={"response": "nominal"})
    assert axes[0, 0].get_lines()[0].get_label() == "nominal"
    plt.close("all")
    with pytest.raises(InputError, match="respons"):
        plot_bode_matrix(omega, response, labels={"respons": "x"})
