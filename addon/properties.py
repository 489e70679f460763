"""Settings the user edits: `scene.radiosity` (the bake) and `object.radiosity` (per object)."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from . import defaults, rc

QUALITY_ITEMS = [
    ("draft", "Draft", "Fastest: a quick look at the light, with coarse soft shadows and light in corners"),
    ("medium", "Medium", "Good for most scenes: finer light in corners and under objects, a few times Draft's time"),
    ("high", "High", "Fine detail in contact shadows and narrow gaps, several times Medium's time"),
    ("reference", "Reference", "Fully converged light, to compare against; many times High's time"),
]

TARGET_ITEMS = [
    ("VERTEX", "Colour Attribute", "Store the lit look in each mesh's 'Radiosity' colour attribute: nothing "
                                   "written to disk, the light only as detailed as the mesh's vertices"),
    ("LIGHTMAP", "Lightmap", "Bake linear EXR images on each mesh's 'RadiosityUV' map (its second UV map): "
                             "detail set by Texel Density whatever the mesh, more time (unwrapping, every texel)"),
    ("BOTH", "Both", "Write the colour attributes and the lightmaps (the time of both)"),
]

CONTENT_ITEMS = [
    ("radiance", "Radiance", "The lit look: the light leaving each surface, its colour included (as the "
                             "colour attribute)"),
    ("irradiance", "Irradiance", "The light arriving, free of albedo (for engines that multiply by their own textures)"),
    ("indirect", "Indirect", "Only the light bounced off other surfaces (for engines that add their own "
                             "direct light)"),
]

ATLAS_ITEMS = [
    ("SHARED", "Shared", "Objects share a few power-of-two images at one texel density: fewer files and fewer "
                         "wasted texels, the same detail on every object"),
    ("OBJECT", "Per Object", "One image per object (<object>_radiosity.exr): more files, more wasted space"),
]

METHOD_ITEMS = [
    ("hemicube", "Hemi-cube", "Fast: each surface renders its view of the scene; bounced light from small or "
                              "distant objects can look blotchy at a low Hemi-cube Resolution"),
    ("raytrace", "Ray traced", "Exact light between surfaces, traced with rays: no blotches, slower on large "
                               "scenes"),
    ("montecarlo", "Monte Carlo", "Random rays: grainy bounced light unless given much time; for comparisons"),
]


# The numbers are what a .blend stores: 1 was 'Receive Only' (it did nothing, baked as Normal), and is
# left unused so that older files keep their Shadow Only objects; BakeJob maps a stored 1 to Normal.
ROLE_ITEMS = [
    ("NORMAL", "Normal", "Receives, reflects and casts light", 0),
    ("SHADOW_ONLY", "Shadow Only", "Casts shadows, reflects nothing and gets no result", 2),
]
ROLES = tuple(r[0] for r in ROLE_ITEMS)


def retire_unknown_roles(objects):
    """Set Normal on objects whose stored role no longer exists ('Receive Only' from older files);
    returns their names."""
    fixed = []
    for ob in objects:
        settings = getattr(ob, "radiosity", None)
        if settings is not None and ob.library is None and settings.role not in ROLES:
            settings.role = "NORMAL"
            fixed.append(ob.name)
    return fixed


def fill_advanced_from_preset(props):
    """Copy the preset's values into the Advanced settings (the operator 'Copy from Preset' calls it):
    an explicit step, so that changing the preset never overwrites values the user typed."""
    s = rc.Settings.preset(props.quality)
    props.element_size = float(s.element_size or 0.0)
    props.patch_size = float(s.patch_size or 0.0)
    props.hemicube_resolution = int(s.hemicube_resolution)
    props.tolerance = float(s.tolerance)
    if s.method in {m[0] for m in METHOD_ITEMS}:
        props.method = s.method
    props.near_elements = bool(s.near_elements)
    props.contact_refine = int(s.contact_refine)
    props.time_budget = float(s.time_budget or 0.0)


def _medium():
    try:
        return rc.Settings.preset(defaults.QUALITY)
    except Exception:  # noqa: BLE001  (defaults below are only a starting point)
        return None


_M = _medium()  # the default preset: the Advanced panel starts from its values


PREVIEW_SOURCE_ITEMS = [
    ("LIGHTMAP", "Lightmap", "The baked lightmaps on 'RadiosityUV'"),
    ("ATTRIBUTE", "Colour Attribute", "The 'Radiosity' colour attribute (whichever colour attribute is active)"),
]


def _preview_default():
    # what the default bake target writes; with Both, the lightmap (the finer of the two)
    return "ATTRIBUTE" if defaults.TARGET == "VERTEX" else "LIGHTMAP"


_following = False   # True while a bake sets the source (follow_bake): then it is not the user's choice


def _swap_preview(props, context):
    # Changing the source while previewing shows the new one at once (the old copies go).
    from . import lightmap_bake
    if not _following:
        props.preview_source_chosen = props.preview_source
    scene = props.id_data
    if any(ob.get(lightmap_bake.PREVIEW_STATE) is not None for ob in scene.objects):
        lightmap_bake.preview_scene(scene, props.preview_source)


def follow_bake(props, lightmaps, attributes):
    """After a bake, the preview's source follows what it wrote: lightmaps only, the lightmap;
    colour attributes only, the attribute; both, the source the user last chose (else as it is).
    A preview on shows the new source at once."""
    global _following
    if lightmaps and not attributes:
        want = "LIGHTMAP"
    elif attributes and not lightmaps:
        want = "ATTRIBUTE"
    else:
        want = props.preview_source_chosen if lightmaps else ""
    if want and want != props.preview_source:
        _following = True
        try:
            props.preview_source = want
        finally:
            _following = False


class RadiositySceneSettings(bpy.types.PropertyGroup):
    quality: EnumProperty(name="Quality", items=QUALITY_ITEMS, default=defaults.QUALITY,
                          description="How accurate the light is, against how long the bake takes (Draft "
                                      "fastest, Reference slowest)")
    target: EnumProperty(name="Target", items=TARGET_ITEMS, default=defaults.TARGET,
                         description="Where the light goes: colour attributes on the meshes (quick, as detailed "
                                     "as the mesh), lightmap images (as detailed as Texel Density, more time), "
                                     "or both")
    selection: EnumProperty(
        name="Objects",
        items=[("ALL", "All", "Write results to every included mesh"),
               ("SELECTED", "Selected", "Write results only to the selected meshes; the whole scene still lights them")],
        default="ALL",
        description="Which meshes get a result (every included object lights the others either way; fewer "
                    "meshes, less time writing)")

    use_advanced: BoolProperty(name="Override Preset", default=False,
                               description="Use the values below instead of the Quality preset's")
    element_size: FloatProperty(name="Element Size", default=0.0, min=0.0, unit="LENGTH",
                                description="How finely surfaces are divided to hold the bounced light, in scene "
                                            "units (0: the preset's). Smaller: finer soft shadows and light in "
                                            "corners, more time and memory")
    patch_size: FloatProperty(name="Patch Size", default=0.0, min=0.0, unit="LENGTH",
                              description="Size of the pieces of surface that pass bounced light on, in scene "
                                          "units (0: the preset's). Smaller: more even, more exact bounced "
                                          "light near objects; the time grows with the number of pieces")
    hemicube_resolution: IntProperty(name="Hemi-cube Resolution", default=getattr(_M, "hemicube_resolution", 48),
                                     min=8, max=1024, step=2,
                                     description="How finely each surface looks around itself to find what "
                                                 "it lights (even). Higher: smoother bounced light from small "
                                                 "or distant objects; the time grows with its square")
    tolerance: FloatProperty(name="Tolerance", default=getattr(_M, "tolerance", 1e-3), min=1e-6, max=0.5, precision=5,
                             description="When the bake stops: once the light still to be bounced is below "
                                         "this fraction of the light that stays in the scene (what the lights, "
                                         "sun and sky put in, less what escapes to the sky). Lower: the last "
                                         "faint bounces too (dim areas a little brighter and more even), "
                                         "more time")
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="hemicube",
                         description="How the light bounced between surfaces is found: speed against "
                                     "smoothness")
    near_elements: BoolProperty(name="Element Near Field", default=getattr(_M, "near_elements", True),
                                description="Light bounced between surfaces close to each other (a shelf "
                                            "over a desk, an object by a wall) in full detail. Off: a little "
                                            "faster, blurrier light where objects are close")
    contact_refine: IntProperty(name="Contact Refinement", default=getattr(_M, "contact_refine", 0), min=0, max=4,
                                description="Extra passes along the lines where objects rest on or pass "
                                            "through surfaces (a box on the floor, a wall through a ceiling): "
                                            "each sharpens the light and shadow there and adds time (0: off)")
    time_budget: FloatProperty(name="Time Budget", default=0.0, min=0.0, unit="TIME_ABSOLUTE",
                               description="Stop the light's bouncing after this many seconds and keep what it "
                                           "found (0: no limit): a short budget leaves areas lit only by "
                                           "bounced light darker and blotchier")

    # Lightmaps (targets LIGHTMAP and BOTH)
    lightmap_dir: StringProperty(name="Lightmap Folder", default=defaults.LIGHTMAP_DIR, subtype="DIR_PATH",
                                 description="Where the lightmap images go: <scene>_lightmap_<n>.exr with a shared "
                                             "atlas, <object>_radiosity.exr per object ('//': beside the saved .blend)")
    lightmap_atlas: EnumProperty(name="Atlas", items=ATLAS_ITEMS, default=defaults.LIGHTMAP_ATLAS.upper(),
                                 description="Shared: objects share a few power-of-two images at one texel density. "
                                             "Per Object: one image per object (more files, more wasted space)")
    texel_density: FloatProperty(
        name="Texel Density", default=defaults.TEXEL_DENSITY, min=0.01, soft_min=1.0, soft_max=512.0,
        description="Lightmap texels per scene unit (objects can set their own): higher gives sharper shadows "
                    "and contacts; texels, time and memory grow with its square")
    lightmap_padding: IntProperty(
        name="Padding", default=defaults.LIGHTMAP_PADDING, min=0, max=64,
        description="Texels between charts, filled from their chart: more keeps filtering and mip-maps from "
                    "bleeding one chart into another, at the cost of image space")
    lightmap_max_size: IntProperty(
        name="Max Size", default=defaults.LIGHTMAP_MAX_SIZE, min=16, max=16384,
        description="Largest lightmap width or height: an object that would not fit gets a lower density "
                    "(blurrier light), and more objects start a new image")
    lightmap_content: EnumProperty(name="Content", items=CONTENT_ITEMS, default=defaults.LIGHTMAP_CONTENT,
                                   description="What the lightmap holds: the lit look, the light arriving, or "
                                               "the bounced light only")
    lightmap_float: BoolProperty(name="Full Float", default=False,
                                 description="32-bit float EXR instead of half float: twice the file size, "
                                             "no difference a display shows")
    lightmap_rgbm: BoolProperty(name="RGBM PNG", default=False,
                                description="Also write an 8-bit PNG beside each EXR (RGBM, brightness up to 8) "
                                            "for game engines that read no EXR: smaller files, slight banding "
                                            "in dark areas")
    lightmap_unwrap_again: BoolProperty(name="Unwrap Again", default=False,
                                        description="Unwrap anew instead of reusing 'RadiosityUV' from an earlier "
                                                    "bake (after editing a mesh; the unwrap takes time)")

    # The last bake's report, one line per entry, shown in the panel; and live progress while baking.
    preview_source: EnumProperty(name="Preview Source", items=PREVIEW_SOURCE_ITEMS, default=_preview_default(),
                                 update=_swap_preview,
                                 description="What Preview Baked Lighting shows as emission on copies of the "
                                             "materials (a bake of one result switches it to that result)")
    # the source the user last picked ('' if never): a bake of both results goes back to it
    preview_source_chosen: StringProperty(default="", options={"HIDDEN"})
    last_report: StringProperty(name="Last Report", default="")
    is_baking: BoolProperty(default=False, options={"SKIP_SAVE"})
    progress: FloatProperty(default=0.0, min=0.0, max=1.0, subtype="FACTOR", options={"SKIP_SAVE"})
    progress_text: StringProperty(default="", options={"SKIP_SAVE"})


class RadiosityObjectSettings(bpy.types.PropertyGroup):
    include: BoolProperty(name="Include", default=True,
                          description="Take part in the bake (cast, reflect, emit and receive light)")
    role: EnumProperty(name="Role", items=ROLE_ITEMS, default="NORMAL",
                       description="How this object takes part in the light")
    texel_density: FloatProperty(name="Texel Density", default=0.0, min=0.0, soft_max=512.0,
                                 description="This object's lightmap texels per scene unit (0: the scene's): "
                                             "higher gives it sharper light and shadow, at the time and memory "
                                             "of more texels")
    lightmap_back: BoolProperty(
        name="Back Texels", default=False,
        description="Bake the back of this two-sided mesh into texels of its own (costs as many texels again, "
                    "and the time to bake them). Off: engines show the front's light on both sides")
    bake_see_through: BoolProperty(
        name="Bake Glass", default=False,
        description="Give this object a result (colour attribute, lightmap) although all its materials let light "
                    "through (glass, alpha cut-outs); off, it only filters the light that passes it")


_classes = (RadiositySceneSettings, RadiosityObjectSettings)


def register():
    for cls in _classes:
        bpy.utils.register_class(cls)
    bpy.types.Scene.radiosity = PointerProperty(type=RadiositySceneSettings)
    bpy.types.Object.radiosity = PointerProperty(type=RadiosityObjectSettings)


def unregister():
    del bpy.types.Object.radiosity
    del bpy.types.Scene.radiosity
    for cls in reversed(_classes):
        bpy.utils.unregister_class(cls)
