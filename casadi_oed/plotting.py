"""Figures: Bode and Nyquist plots with uncertainty, ellipsoid projections,
residual tests, excitation spectra and signal traces.

Every function draws into a given matplotlib ``Axes`` (or makes a new figure)
and returns the axes, so users compose them; nothing is shown, and only
:func:`save_figure` writes a file.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .checks import as_float_array, check_keys
from .errors import DimensionError, InputError, InputTypeError
from .residuals import ResidualAnalysis
from .uncertainty import Ellipsoid, UncertaintyRegion

__all__ = [
    "plot_bode_matrix",
    "plot_bode_uncertainty",
    "plot_ellipsoid",
    "plot_mimo_bracket",
    "plot_nyquist_uncertainty",
    "plot_residual_tests",
    "plot_signals",
    "plot_spectra",
    "save_figure",
]


def _axes(ax: Any, nrows: int = 1, **subplots: Any) -> Any:
    if ax is not None:
        return ax
    import matplotlib.pyplot as plt

    _, axes = plt.subplots(nrows, 1, **subplots)
    return axes


def plot_bode_uncertainty(
    region: UncertaintyRegion,
    omega: Any,
    *,
    true_theta: Any = None,
    samples: int = 0,
    rng: np.random.Generator | int | None = None,
    sampling_time: float | None = None,
    envelope_samples: int = 1000,
    ax: Any = None,
) -> Any:
    """Bode magnitude and phase of G(θ̂) with the band of the region D (6.9).

    The bands are the range of |G| and of its phase over U
    (:meth:`UncertaintyRegion.frequency_envelope`: exact evaluations on the
    boundary of U, no linearisation); ``samples`` > 0 overlays G(θ) of that many
    θ drawn inside U, which the band then contains.

    Parameters
    ----------
    region : UncertaintyRegion
    omega : array_like
        Frequencies in rad/sample (log-spaced reads best on the log axis).
    true_theta : array_like, optional
        θ0, drawn for comparison when known (simulations).
    samples : int
        Number of sampled plants to overlay.
    rng : numpy.random.Generator or int, optional
        For the samples and the envelope.
    sampling_time : float, optional
        Label the axis in Hz instead of rad/sample.
    envelope_samples : int
        Boundary points of U evaluated for the bands.
    ax : sequence of two Axes, optional
        Magnitude and phase axes.

    Returns
    -------
    numpy.ndarray of Axes (magnitude, phase)
    """
    omega = np.asarray(omega, dtype=float)
    axes = _axes(ax, 2, sharex=True, figsize=(8, 6), layout="constrained")
    x = omega / (2 * np.pi * sampling_time) if sampling_time else omega
    unit = "frequency [Hz]" if sampling_time else "ω [rad/sample]"
    generator = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
    envelope = region.frequency_envelope(omega, envelope_samples, generator)
    magnitude, phase = axes
    drawn = [envelope.nominal]
    if samples:
        responses = region.sample_frequency_responses(omega, samples, generator)
        for i, response in enumerate(responses):
            label = f"G(θ), {samples} θ drawn in U" if i == 0 else None
            magnitude.semilogx(x, 20 * np.log10(np.abs(response)), color="0.6", lw=0.5, label=label)
            relative = np.angle(response * np.conj(envelope.nominal))
            phase.semilogx(
                x, np.degrees(np.unwrap(np.angle(envelope.nominal)) + relative), color="0.6",
                lw=0.5,
            )  # fmt: skip
        drawn += list(responses)
    stacked = np.abs(np.vstack(drawn))
    low = np.minimum(envelope.magnitude_low, stacked.min(axis=0))
    high = np.maximum(envelope.magnitude_high, stacked.max(axis=0))
    alpha = region.ellipsoid.alpha
    level = f"{100 * alpha:g} %" if alpha is not None else "U"
    magnitude.fill_between(
        x, 20 * np.log10(low), 20 * np.log10(high), color="C0", alpha=0.25, lw=0,
        label=f"D: range of G(θ) over the {level} ellipsoid U",
    )  # fmt: skip
    phase.fill_between(
        x, np.degrees(envelope.phase_low), np.degrees(envelope.phase_high), color="C0",
        alpha=0.25, lw=0,
    )  # fmt: skip
    nominal_phase = np.degrees(np.unwrap(np.angle(envelope.nominal)))
    magnitude.semilogx(x, 20 * np.log10(np.abs(envelope.nominal)), color="C0", lw=2.2,
                       label=r"G($\hat\theta$)")  # fmt: skip
    phase.semilogx(x, nominal_phase, color="C0", lw=2.2)
    if true_theta is not None:
        g0, _ = region.structure.freqresp(true_theta, omega)
        style = {"color": "k", "lw": 1.0, "dashes": (4, 3)}
        magnitude.semilogx(x, 20 * np.log10(np.abs(g0)), label="G0", **style)
        relative = np.angle(g0 * np.conj(envelope.nominal))
        phase.semilogx(x, nominal_phase + np.degrees(relative), **style)
    magnitude.set_ylabel("|G| [dB]")
    phase.set_ylabel("phase [deg]")
    phase.set_xlabel(unit)
    magnitude.legend(loc="lower left", fontsize="small")
    magnitude.set_title("Identified model with its uncertainty region D")
    for axis in axes:
        axis.grid(True, which="both", alpha=0.3)
    return axes


def _channel_labels(names: Any, count: int, stem: str) -> list[str]:
    if names is None:
        return [f"{stem}{i + 1}" for i in range(count)]
    labels = [str(name) for name in names]
    if len(labels) != count:
        raise DimensionError(f"{stem}_names has {len(labels)} names for {count} channels")
    return labels


def plot_bode_matrix(
    omega: Any,
    response: Any,
    *,
    band: tuple[Any, Any] | None = None,
    reference: Any = None,
    input_names: Any = None,
    output_names: Any = None,
    sampling_time: float | None = None,
    axes: Any = None,
    labels: dict[str, str] | None = None,
) -> Any:
    """Bode magnitude matrix of a multivariable model, one panel per channel G_ij.

    Parameters
    ----------
    omega : array_like, shape (F,)
        Frequencies in rad/sample.
    response : array_like, shape (F, p, m)
        G(e^{jω}) of the model: output i (row), input j (column).
    band : (lower, upper), optional
        |G_ij| bounds of the uncertainty region, each of shape (F, p, m), drawn
        as a shaded band (for example the ± 1.96 s.e. band of an identified
        model's frequency response).
    reference : array_like, shape (F, p, m), optional
        The true system (simulations), drawn dashed.
    input_names, output_names : sequence of str, optional
        Channel names for the panel titles and row labels.
    sampling_time : float, optional
        Label the axis in Hz instead of rad/sample.
    axes : array of Axes, shape (p, m), optional
    labels : dict, optional
        Legend and axis labels replacing the defaults: keys ``"response"``
        ("model"), ``"band"`` ("uncertainty band"), ``"reference"`` ("true
        system") and ``"ylabel"`` ("|G| [dB]").

    Returns
    -------
    numpy.ndarray of Axes, shape (p, m)
    """
    text = {"response": "model", "band": "uncertainty band", "reference": "true system"}
    text["ylabel"] = "|G| [dB]"
    text.update(check_keys(labels or {}, "labels", tuple(text)))
    omega = as_float_array(omega, "omega")
    values = np.asarray(response)
    if values.ndim != 3 or values.shape[0] != omega.size:
        raise DimensionError(
            f"response must have shape (F, p, m) with F = {omega.size} frequencies, "
            f"got {values.shape}"
        )
    _, p, m = values.shape
    arrays = {"reference": reference}
    if band is not None:
        if not (isinstance(band, tuple | list) and len(band) == 2):
            raise InputError("band must be (lower, upper), two arrays of |G| of shape (F, p, m)")
        arrays.update(lower=band[0], upper=band[1])
    for name, array in arrays.items():
        if array is not None and np.shape(array) != values.shape:
            raise DimensionError(
                f"{name} has shape {np.shape(array)}; it must match response {values.shape}"
            )
    inputs = _channel_labels(input_names, m, "input")
    outputs = _channel_labels(output_names, p, "output")
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(
            p, m, sharex=True, squeeze=False, figsize=(3.6 * m + 1, 2.6 * p + 0.8),
            layout="constrained",
        )  # fmt: skip
    axes = np.asarray(axes).reshape(p, m)
    x = omega / (2 * np.pi * sampling_time) if sampling_time else omega

    def decibel(z: Any) -> np.ndarray:
        return 20 * np.log10(np.maximum(np.abs(z), 1e-300))

    for i in range(p):
        for j in range(m):
            ax = axes[i, j]
            if band is not None:
                ax.fill_between(
                    x, decibel(np.asarray(band[0])[:, i, j]), decibel(np.asarray(band[1])[:, i, j]),
                    color="C0", alpha=0.25, lw=0, label=text["band"],
                )  # fmt: skip
            ax.semilogx(x, decibel(values[:, i, j]), color="C0", lw=1.8, label=text["response"])
            if reference is not None:
                ax.semilogx(
                    x, decibel(np.asarray(reference)[:, i, j]), color="k", lw=1.0,
                    dashes=(4, 3), label=text["reference"],
                )  # fmt: skip
            ax.set_title(f"{inputs[j]} → {outputs[i]}", fontsize="medium")
            ax.grid(True, which="both", alpha=0.3)
        axes[i, 0].set_ylabel(text["ylabel"])
    for j in range(m):
        axes[-1, j].set_xlabel("frequency [Hz]" if sampling_time else "ω [rad/sample]")
    axes[0, 0].legend(loc="lower left", fontsize="small")
    return axes


def plot_mimo_bracket(report: Any, *, sampling_time: float | None = None, axes: Any = None) -> Any:
    """The worst-case brackets of a MIMO validation, one column per loop transfer.

    Top row (a Bode matrix of σ_max, through :func:`plot_bode_matrix`): the
    nominal σ_max(T(θ̂)) (line), the bracket [lower, upper] of sup_D σ_max
    (band; the upper bound also drawn thin, since the band is often narrower
    than the line) and the bound (dashed). Bottom row: the bracket's relative
    gap (upper − lower)/upper, which says how much the sufficient LMI bound of
    Bombois (2013), J.09 may overstate the worst case.

    Parameters
    ----------
    report : MIMOValidationReport
        From :func:`casadi_oed.robustness.validate_mimo_controller`.
    sampling_time : float, optional
        Label the axis in Hz instead of rad/sample.
    axes : array of Axes, shape (2, n_transfers), optional

    Returns
    -------
    numpy.ndarray of Axes, shape (2, n_transfers)
    """
    from .robustness import MIMOValidationReport

    if not isinstance(report, MIMOValidationReport):
        raise InputTypeError(f"report must be a MIMOValidationReport, got {type(report).__name__}")
    names = list(report.brackets)
    brackets = [report.brackets[name] for name in names]
    omega = brackets[0].omega
    if axes is None:
        import matplotlib.pyplot as plt

        _, axes = plt.subplots(
            2, len(names), sharex=True, squeeze=False, layout="constrained",
            figsize=(4.2 * len(names), 5.2), height_ratios=(2.2, 1.0),
        )  # fmt: skip
    axes = np.asarray(axes).reshape(2, len(names))

    def stacked(values: list[np.ndarray]) -> np.ndarray:
        return np.stack(values, axis=-1)[:, None, :]

    plot_bode_matrix(
        omega,
        stacked([b.nominal for b in brackets]),
        band=(stacked([b.lower for b in brackets]), stacked([b.upper for b in brackets])),
        reference=stacked([report.bounds[name] for name in names]),
        input_names=names,
        output_names=["σ_max"],
        sampling_time=sampling_time,
        axes=axes[:1],
        labels={
            "response": r"nominal $\sigma_{\max}(T(\hat{\theta}))$",
            "band": "[lower, upper] of sup over D",
            "reference": "bound",
            "ylabel": "σ_max [dB]",
        },
    )
    x = omega / (2 * np.pi * sampling_time) if sampling_time else omega
    for j, bracket in enumerate(brackets):
        axes[0, j].set_xlabel("")
        axes[0, j].semilogx(x, 20 * np.log10(bracket.upper), color="C3", lw=0.8, label="upper")
        gap = np.maximum(bracket.gap, 1e-12)
        axes[1, j].loglog(x, gap, color="C3", lw=1.2)
        # a decade around the range, so a nearly constant gap is not blown up to rounding noise.
        axes[1, j].set_ylim(gap.min() / 3, gap.max() * 3)
        axes[1, j].set_xlabel("frequency [Hz]" if sampling_time else "ω [rad/sample]")
        axes[1, j].grid(True, which="both", alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize="small")
    axes[1, 0].set_ylabel("relative gap")
    return axes


def plot_nyquist_uncertainty(
    region: UncertaintyRegion,
    omega: Any,
    *,
    ellipse_omega: Any = None,
    true_theta: Any = None,
    sampling_time: float | None = None,
    ax: Any = None,
) -> Any:
    """Nyquist curve of G(θ̂) with the uncertainty ellipses at selected ω.

    Parameters
    ----------
    region : UncertaintyRegion
    omega : array_like
        Frequencies of the curve (rad/sample).
    ellipse_omega : array_like, optional
        Frequencies at which to draw ellipses (default: 12 log-spaced in ``omega``).
    true_theta : array_like, optional
        θ0: its G0(e^{jω}) points are marked, which should lie in the ellipses.
    sampling_time : float, optional
        Label the ellipses with their frequency in Hz instead of rad/sample.
    ax : Axes, optional
    """
    omega = np.asarray(omega, dtype=float)
    axis = _axes(ax, figsize=(6, 6), layout="constrained")
    if ellipse_omega is None:
        positive = omega[omega > 0]
        ellipse_omega = np.geomspace(positive.min(), positive.max(), 12)
    nominal, _ = region.structure.freqresp(region.ellipsoid.center, omega)
    axis.plot(nominal.real, nominal.imag, color="C0", label=r"G($\hat\theta$) along ω")
    ellipses = region.frequency_ellipses(ellipse_omega)
    for i, boundary in enumerate(ellipses.boundary()):
        axis.plot(
            boundary.real, boundary.imag, color="C1", lw=1.0,
            label="first-order ellipse of D at ω" if i == 0 else None,
        )  # fmt: skip
        w = float(np.atleast_1d(ellipse_omega)[i])
        text = f"{w / (2 * np.pi * sampling_time):.2g} Hz" if sampling_time else f"ω={w:.2g}"
        edge = boundary[np.argmax(boundary.real)]
        axis.annotate(text, (edge.real, edge.imag), xytext=(3, 0), textcoords="offset points",
                      fontsize="x-small", color="C1", va="center")  # fmt: skip
    if true_theta is not None:
        g0, _ = region.structure.freqresp(true_theta, ellipse_omega)
        axis.plot(g0.real, g0.imag, "k+", label="G0 at the same ω")
    axis.axhline(0, color="0.6", lw=0.5)
    axis.axvline(0, color="0.6", lw=0.5)
    axis.set_xlabel("Re G(e^jω)")
    axis.set_ylabel("Im G(e^jω)")
    axis.set_aspect("equal", adjustable="datalim")
    axis.legend(loc="best", fontsize="small")
    axis.set_title("Nyquist plot with first-order uncertainty ellipses")
    return axis


def plot_ellipsoid(
    ellipsoid: Ellipsoid,
    indices: tuple[int, int] = (0, 1),
    *,
    names: Any = None,
    points: Any = None,
    true_theta: Any = None,
    ax: Any = None,
) -> Any:
    """Projection of U onto two parameters (the exact shadow of the ellipsoid).

    The projection of {δᵀ P⁻¹ δ ≤ χ} onto coordinates (i, j) is the 2-D ellipse
    with the (i, j) block of χ P_θ as its shape matrix.
    """
    axis = _axes(ax, figsize=(5, 5))
    i, j = indices
    block = ellipsoid.chi2 * ellipsoid.covariance[np.ix_([i, j], [i, j])]
    values, vectors = np.linalg.eigh(block)
    angle = np.linspace(0, 2 * np.pi, 200)
    boundary = vectors @ (np.sqrt(values)[:, None] * np.stack([np.cos(angle), np.sin(angle)]))
    center = ellipsoid.center[[i, j]]
    axis.plot(center[0] + boundary[0], center[1] + boundary[1], color="C0", label="U projected")
    axis.plot(*center, "o", color="C0", label=r"$\hat\theta$")
    if points is not None:
        points = np.asarray(points)
        axis.plot(points[:, i], points[:, j], ".", color="0.5", ms=3, label="estimates")
    if true_theta is not None:
        axis.plot(true_theta[i], true_theta[j], "k*", ms=10, label="θ0")
    names = names or [f"θ{k + 1}" for k in range(ellipsoid.dimension)]
    axis.set_xlabel(names[i])
    axis.set_ylabel(names[j])
    # The corners lie outside an ellipse; "best" tends to cover the centre.
    axis.legend(loc="upper right", fontsize="small", framealpha=0.7)
    axis.set_title(f"Confidence ellipsoid (α = {ellipsoid.alpha}) projected")
    return axis


def plot_residual_tests(analysis: ResidualAnalysis, ax: Any = None) -> Any:
    """Residual autocorrelation and input cross-correlation with their bands.

    The shaded band is ±z_α/√N (the per-lag confidence band at level α). In
    closed loop only τ > 0 is tested: u(t) depends on past ε through C_id.
    """
    axes = _axes(ax, 2, figsize=(7, 5.5), layout="constrained")
    top, bottom = axes
    band = f"±z/√N band ({analysis.alpha:.0%})"
    top.stem(analysis.lags, analysis.autocorrelation, basefmt=" ")
    top.axhspan(
        -analysis.autocorrelation_bound, analysis.autocorrelation_bound, color="C1", alpha=0.2,
        label=band,
    )  # fmt: skip
    verdict = "white" if analysis.white else "NOT white"
    top.set_title(f"Residual autocorrelation: {verdict} (portmanteau test at {analysis.alpha:.0%})")
    top.set_xlabel("lag τ [samples]")
    top.set_ylabel("R_ε(τ) / R_ε(0)")
    top.legend(loc="upper right", fontsize="small")
    bottom.stem(analysis.cross_lags, analysis.cross_correlation, basefmt=" ")
    bottom.axhspan(-analysis.cross_bound, analysis.cross_bound, color="C1", alpha=0.2)
    verdict = "independent" if analysis.independent else "NOT independent"
    one_sided = analysis.cross_lags.min() > 0
    tested = "τ > 0 only (closed loop)" if one_sided else "τ of both signs"
    bottom.set_title(f"Cross-correlation of ε(t + τ) with u(t): {verdict}, {tested}")
    bottom.set_xlabel("lag τ [samples]")
    bottom.set_ylabel("R_εu(τ), normalised")
    for axis in axes:
        axis.grid(True, alpha=0.3)
    return axes


def plot_spectra(
    designs: Any, omega: Any = None, *, sampling_time: float | None = None, ax: Any = None
) -> Any:
    """Excitation spectra Φ_r(ω) of several designs (a mapping label → Design).

    MA designs are drawn as densities (log scale, floored at 1e-8 of the
    largest value); multisine designs as stems at their frequencies.
    """
    from .spectra import MultisineSpectrum

    axis = _axes(ax, figsize=(7, 4))
    omega = np.linspace(1e-3, np.pi, 800) if omega is None else np.asarray(omega, dtype=float)
    scale = 1.0 / (2 * np.pi * sampling_time) if sampling_time else 1.0
    peak = max(float(np.max(d.spectrum(omega))) for d in designs.values())
    for label, design in designs.items():
        if isinstance(design.spectrum.parametrization, MultisineSpectrum):
            frequencies = design.spectrum.parametrization.frequencies
            axis.vlines(frequencies * scale, 1e-8 * peak, design.spectrum(None), label=label)
        else:
            values = np.maximum(design.spectrum(omega), 1e-8 * peak)
            axis.semilogy(omega * scale, values, label=label)
    axis.set_yscale("log")
    axis.set_xlabel("frequency [Hz]" if sampling_time else "ω [rad/sample]")
    axis.set_ylabel("Φ_r(ω)")
    axis.set_title("Least costly excitation spectra")
    axis.grid(True, which="both", alpha=0.3)
    axis.legend(fontsize="small")
    return axis


def plot_signals(
    signals: Any, *, sampling_time: float = 1.0, name: str = "y_r", ax: Any = None
) -> Any:
    """One panel per signal (a mapping label → array), sharing the y axis, with powers."""
    axes = _axes(ax, len(signals), sharey=True, figsize=(8, 2.5 * len(signals)))
    axes = np.atleast_1d(axes)
    for axis, (label, signal) in zip(axes, signals.items(), strict=True):
        signal = np.asarray(signal, dtype=float)
        axis.plot(np.arange(signal.size) * sampling_time, signal, lw=0.7)
        axis.set_title(f"{name}(t), {label} (power {np.mean(signal**2):.3g})")
        axis.set_ylabel(name)
        axis.grid(True, alpha=0.3)
    axes[-1].set_xlabel("time [s]" if sampling_time != 1.0 else "t [samples]")
    return axes


def save_figure(figure: Any, path: str | Path, *, dpi: int = 110) -> str:
    """Lay out, write and close ``figure``; return the file name (for reports).

    A figure without a layout engine gets ``tight_layout``; the bounding box is
    fitted to everything drawn, so no label is clipped either way. The file is
    written atomically (:func:`casadi_oed.files.atomic_write`): an interrupted
    save keeps the earlier figure rather than leaving half a PNG. The format
    follows the suffix (``.png`` when there is none).
    """
    import matplotlib.pyplot as plt

    from .files import atomic_write

    if figure.get_layout_engine() is None:
        figure.tight_layout()
    path = Path(path)
    image_format = path.suffix.lstrip(".").lower() or "png"
    atomic_write(
        path,
        lambda handle: figure.savefig(handle, format=image_format, dpi=dpi, bbox_inches="tight"),
    )
    plt.close(figure)
    return path.name
