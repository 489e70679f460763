"""Tooltips say what a setting does to the picture and the time, in an artist's words (issue 16):
no solver internals, and the Tolerance tooltip says what the solver does with it."""
import re

import pytest

bpy = pytest.importorskip("bpy")

from addon import properties  # noqa: E402

# words of the solver, not of the picture
JARGON = re.compile(r"patch|element|hemi-?cube pixel|form factor|flux|unsent|emitted|solver|southwell|"
                    r"\(\w+ (et al\.|&) ", re.IGNORECASE)
# the settings that trade accuracy for time: each tooltip says what it costs or saves
TIME = re.compile(r"time|faster|slower|slowest|fastest|quick", re.IGNORECASE)
TRADES = ("quality", "target", "element_size", "patch_size", "hemicube_resolution", "tolerance", "method",
          "near_elements", "contact_refine", "texel_density", "lightmap_back")


def _groups():
    return (properties.RadiositySceneSettings, properties.RadiosityObjectSettings)


def _user_settings(cls):
    """(name, rna property) of every setting a user sees (not the report, progress or bookkeeping)."""
    for prop in cls.bl_rna.properties:
        if prop.identifier in ("rna_type", "name") or prop.is_hidden or prop.is_skip_save:
            continue
        if prop.identifier in ("last_report", "preview_source_chosen"):
            continue
        yield prop.identifier, prop


def test_every_setting_says_what_it_does_in_an_artists_words(addon):
    seen = 0
    for cls in _groups():
        for name, prop in _user_settings(cls):
            seen += 1
            tips = [prop.description] + [i.description for i in getattr(prop, "enum_items", ())]
            assert prop.description.strip(), f"{cls.__name__}.{name} has no tooltip"
            for tip in tips:
                assert tip.strip() and not JARGON.search(tip), f"{cls.__name__}.{name}: {tip!r}"
            if name in TRADES:
                assert any(TIME.search(t) for t in tips), f"{name}: says nothing of the time: {tips}"
    assert seen >= 25


def test_the_tolerance_tooltip_says_what_the_solver_stops_at(addon):
    """The solver stops when the light still to bounce is below tolerance x (emitted - escaped): the
    light that stays in the scene, not all that was emitted."""
    tip = properties.RadiositySceneSettings.bl_rna.properties["tolerance"].description
    assert "fraction of the emitted" not in tip
    assert "stays in the scene" in tip and "escapes" in tip
    assert "more time" in tip
