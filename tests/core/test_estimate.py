"""What accuracy costs: presets carry their measured error, a solve reports its time estimate."""
import radiosity_core as rc
from radiosity_core import estimate
from radiosity_core.scenes import unit_cube


def test_presets_are_recognised_and_custom_settings_are_not():
    for name in ("draft", "medium", "high", "reference"):
        assert estimate.preset_of(rc.Settings.preset(name)) == name
    assert estimate.preset_of(rc.Settings()) == "medium"
    assert estimate.preset_of(rc.Settings.preset("draft", seed=7)) == "draft"      # the seed is not quality
    assert estimate.preset_of(rc.Settings.preset("draft", tolerance=0.05)) is None


def test_measured_errors_fall_and_times_grow_with_quality():
    errs = [estimate.MEASURED[p][0] for p in ("draft", "medium", "high")]
    secs = [estimate.MEASURED[p][1] for p in ("draft", "medium", "high")]
    assert errs == sorted(errs, reverse=True) and secs == sorted(secs)


def test_solve_reports_expected_error_and_estimate():
    s, _ = unit_cube(0.5)
    st = rc.solve(s, rc.Settings.preset("draft")).stats
    assert st["estimated_error"] == estimate.MEASURED["draft"][0]
    assert st["estimated_seconds"] > 0 and st["estimate_ratio"] > 0
    custom = rc.Settings.preset("draft", tolerance=0.05)
    st = rc.solve(s, custom).stats
    # custom settings get the fitted model's prediction; a looser tolerance predicts a larger error
    assert st["estimated_error"] == estimate.expected_error(custom) > estimate.MEASURED["draft"][0]
    st = rc.solve(s, rc.Settings.preset("draft", method="montecarlo")).stats
    assert st["estimated_error"] is None                                # not modelled


def test_time_estimate_grows_with_patches_resolution_and_shadow_rays():
    s = rc.Settings.preset("medium")
    t = estimate.seconds(800, s, elements=7200, emitter_patches=4)
    assert estimate.seconds(1600, s, elements=14400, emitter_patches=4) > 1.9 * t
    assert estimate.seconds(800, rc.Settings.preset("medium", hemicube_resolution=96), 7200, 4) > t
    assert estimate.seconds(800, rc.Settings.preset("medium", direct_shadow_samples=256), 7200, 4) > t
    # a convex room casts no rays: its cost is the exact factors between every element and patch
    assert estimate.seconds(800, s, 7200, 4, occluded=False) != t


def test_element_budget_coarsens_the_mesh_and_says_so():
    from radiosity_core.scenes import cornell_box
    s, _ = cornell_box()
    free = rc.solve(s, rc.Settings.preset("draft"))
    capped = rc.solve(s, rc.Settings.preset("draft", max_elements=500))
    assert free.stats["elements"] > 500 >= capped.stats["elements"] > 100
    assert any("max_elements" in w for w in capped.stats["warnings"])
    assert not any("max_elements" in w for w in free.stats["warnings"])


def test_element_budget_takes_elements_per_patch_before_patches():
    """Over max_elements, patches keep their size (max_patches bounds them and the shooting) and
    each holds fewer elements: medium's 3 x 3 become 2 x 2, not 3 x 3 on patches 1.5x larger."""
    from radiosity_core.scenes import cornell_box
    s, _ = cornell_box()
    free = rc.Solver(s, rc.Settings.preset("medium")).model.disc
    n = len(free.e_area)
    capped = rc.Solver(s, rc.Settings.preset("medium", max_elements=int(0.6 * n)))
    d = capped.model.disc
    assert len(d.p_area) == len(free.p_area)
    assert len(d.e_area) <= 0.6 * n
    assert any("at most 2 x 2 elements per patch" in w for w in capped.model.warnings), capped.model.warnings
