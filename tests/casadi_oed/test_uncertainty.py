"""Ellipsoid U (6.8), region D (6.9) and the Nyquist-plane ellipses."""

import numpy as np
import pytest

import casadi_oed as oed
from casadi_oed.errors import DimensionError, InputError
from casadi_oed.uncertainty import chi2_quantile


def make_region():
    structure = oed.OE(1, 1)
    information = 500 * np.array([[19.60784, -9.68858], [-9.68858, 14.55730]])  # case C2
    return oed.UncertaintyRegion(oed.Ellipsoid([0.36, -0.7], information, 5.991465), structure)


def test_chi2_quantile():
    assert chi2_quantile(0.95, 2) == pytest.approx(5.991465, abs=1e-6)  # case C2


def test_samples_lie_inside_and_surface_samples_on_the_boundary():
    region = make_region()
    inside = region.sample(2000, rng=0)
    assert np.all(region.ellipsoid.contains(inside))
    surface = region.sample(500, rng=1, surface=True)
    np.testing.assert_allclose(region.ellipsoid.distance(surface), 1.0, rtol=1e-12)
    # Uniform in a 2-D ellipse: Pr(distance ≤ 1/2) = area ratio = 1/4 (binomial tolerance).
    fraction = np.mean(region.ellipsoid.distance(inside) <= 0.25)
    assert abs(fraction - 0.25) < 3 * np.sqrt(0.25 * 0.75 / 2000)


def test_membership_of_transfer_functions():
    region = make_region()
    structure = region.structure
    assert region.contains(structure.transfer_functions([0.36, -0.7])[0])
    assert not region.contains(structure.transfer_functions([0.5, -0.7])[0])


def test_frequency_ellipse_contains_linearised_images_and_matches_small_perturbations():
    region = make_region()
    omega = np.array([0.05, 0.3, 1.0, 2.0, 3.0])
    ellipses = region.frequency_ellipses(omega)
    # First order is exact in the limit: shrink U by 1e-3, the images of its boundary
    # points lie on the ellipse shrunk by the same factor up to O(1e-3) relative.
    small = oed.UncertaintyRegion(region.ellipsoid.scaled(1e-3), region.structure)
    tiny = small.frequency_ellipses(omega)
    thetas = small.sample(50, rng=2, surface=True)
    for theta in thetas:
        g, _ = region.structure.freqresp(theta, omega)
        offset = g - tiny.center
        vector = np.stack([offset.real, offset.imag], -1)[..., None]
        level = (vector[..., 0] * np.linalg.solve(tiny.shape, vector)[..., 0]).sum(-1)
        np.testing.assert_allclose(level, 1.0, atol=5e-3)
    lower, upper = ellipses.magnitude_bounds()
    assert np.all(lower < np.abs(ellipses.center)) and np.all(np.abs(ellipses.center) < upper)


def test_save_and_load_ellipsoid(tmp_path):
    ellipsoid = make_region().ellipsoid
    loaded = oed.Ellipsoid.load(ellipsoid.save(tmp_path / "u.json"))
    np.testing.assert_array_equal(loaded.information, ellipsoid.information)
    assert loaded.chi2 == ellipsoid.chi2


def test_bad_ellipsoids():
    with pytest.raises(DimensionError, match="information must be 2x2"):
        oed.Ellipsoid([0.0, 0.0], np.eye(3), 1.0)
    with pytest.raises(InputError, match="positive definite"):
        oed.Ellipsoid([0.0, 0.0], -np.eye(2), 1.0)
    with pytest.raises(DimensionError, match="3 parameters"):
        oed.UncertaintyRegion(oed.Ellipsoid([0.0, 0.0], np.eye(2), 1.0), oed.OE(2, 1))
    with pytest.raises(InputError, match="alpha"):
        chi2_quantile(1.5, 2)
