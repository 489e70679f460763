"""The error model for custom settings (radiosity_core/estimate.py, fitted by benchmarks/fit_estimate.py
to the accuracy/time study) against the error measured now, on the Cornell box, for two settings that
are not in the study and so not in the fit: the prediction must be within FACTOR of the measurement."""
import numpy as np
import pytest

import cornell_reference
import radiosity_core as rc
from radiosity_core import estimate
from radiosity_core.scenes import cornell_box

FACTOR = 1.5        # the fit's own worst row is 1.41x (benchmarks/results/estimate_fit.md)

CUSTOM = {
    "coarse": dict(patch_fraction=1 / 6, elements_per_patch=2, hemicube_resolution=32, tolerance=3e-3,
                   direct_shadow_samples=32),
    "fine-elements": dict(patch_fraction=1 / 7, elements_per_patch=3, hemicube_resolution=24, tolerance=5e-3,
                          direct_shadow_samples=32),
}


@pytest.mark.parametrize("name", list(CUSTOM))
def test_estimated_error_of_custom_settings_is_within_factor_of_measured(name):
    settings = rc.Settings(**CUSTOM[name])
    assert estimate.preset_of(settings) is None
    scene, _ = cornell_box()
    predicted = estimate.expected_error(settings, scene)
    result = rc.solve(scene, settings)
    ref = cornell_reference.load()
    measured = cornell_reference.point_nrms(result.radiance_at(ref["points"], ref["faces"]), ref["point"])
    print(f"{name}: predicted {predicted:.2%}, measured {measured:.2%}, ratio {predicted / measured:.2f}")
    assert result.stats["estimated_error"] == pytest.approx(predicted)
    assert 1 / FACTOR < predicted / measured < FACTOR


def test_absolute_sizes_are_estimated_as_the_fractions_they_make():
    """An absolute patch and element size gets the estimate of the fractions of the typical mesh they
    are; without the scene there is nothing to measure them against."""
    scene, _ = cornell_box()
    from radiosity_core.mesh import extent
    typical = np.median([extent(m.vertices[np.unique(np.concatenate(m.polygons))]) for m in scene.meshes])
    frac = rc.Settings(patch_fraction=1 / 8, elements_per_patch=3, hemicube_resolution=40)   # not a preset
    absolute = rc.Settings(patch_size=typical / 8, element_size=typical / 24, hemicube_resolution=40)
    assert estimate.expected_error(absolute, scene) == pytest.approx(estimate.expected_error(frac, scene))
    assert estimate.expected_error(absolute) is None


def test_error_model_falls_with_each_setting_it_models():
    base = dict(patch_fraction=1 / 8, elements_per_patch=3, hemicube_resolution=48, tolerance=1e-3,
                direct_shadow_samples=64, coarse_below=0.05)
    e0 = estimate.expected_error(rc.Settings(**base))
    for k, v in (("patch_fraction", 1 / 12), ("elements_per_patch", 4), ("hemicube_resolution", 96),
                 ("tolerance", 1e-4), ("direct_shadow_samples", 256)):
        assert estimate.expected_error(rc.Settings(**dict(base, **{k: v}))) < e0, k
    assert estimate.expected_error(rc.Settings(**dict(base, method="montecarlo"))) is None
