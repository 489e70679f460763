"""Settings the user edits: `scene.radiosity` (the bake) and `object.radiosity` (per object)."""
import bpy
from bpy.props import BoolProperty, EnumProperty, FloatProperty, IntProperty, PointerProperty, StringProperty

from . import defaults, rc

QUALITY_ITEMS = [
    ("draft", "Draft", "Fast preview: coarse elements, few shadow rays"),
    ("medium", "Medium", "Balanced quality and time"),
    ("high", "High", "Fine elements, tight tolerance"),
    ("reference", "Reference", "Converged solution for comparisons; slow"),
]

TARGET_ITEMS = [
    ("VERTEX", "Colour Attribute", "Write outgoing radiance to the 'Radiosity' colour attribute"),
    ("LIGHTMAP", "Lightmap", "Write linear EXR lightmap images on each mesh's 'RadiosityUV' map (its second UV map)"),
    ("BOTH", "Both", "Write the colour attributes and the lightmaps"),
]

CONTENT_ITEMS = [
    ("radiance", "Radiance", "Outgoing radiance: the lit look, as the colour attribute"),
    ("irradiance", "Irradiance", "The light arriving, free of albedo (for engines that multiply by their own textures)"),
    ("indirect", "Indirect", "Indirect light only (for engines that keep direct light dynamic)"),
]

ATLAS_ITEMS = [
    ("SHARED", "Shared", "Objects share a few power-of-two images at one texel density: fewer files and fewer "
                         "wasted texels, the same detail on every object"),
    ("OBJECT", "Per Object", "One image per object (<object>_radiosity.exr): more files, more wasted space"),
]

METHOD_ITEMS = [
    ("hemicube", "Hemi-cube", "Hemi-cube form factors (Cohen & Greenberg 1985)"),
    ("raytrace", "Ray traced", "Ray-traced form factors from the receivers (Wallace et al. 1989)"),
    ("montecarlo", "Monte Carlo", "Monte-Carlo shooting (Shirley 1991)"),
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
                          description="Quality preset")
    target: EnumProperty(name="Target", items=TARGET_ITEMS, default=defaults.TARGET,
                         description="What the bake writes")
    selection: EnumProperty(
        name="Objects",
        items=[("ALL", "All", "Write results to every included mesh"),
               ("SELECTED", "Selected", "Write results only to the selected meshes; the whole scene still lights them")],
        default="ALL")

    use_advanced: BoolProperty(name="Override Preset", default=False,
                               description="Use the advanced values below instead of the preset's")
    element_size: FloatProperty(name="Element Size", default=0.0, min=0.0, unit="LENGTH",
                                description="Receiver element size in scene units (0 = automatic)")
    patch_size: FloatProperty(name="Patch Size", default=0.0, min=0.0, unit="LENGTH",
                              description="Shooting patch size in scene units (0 = automatic)")
    hemicube_resolution: IntProperty(name="Hemi-cube Resolution", default=getattr(_M, "hemicube_resolution", 48),
                                     min=8, max=1024, step=2,
                                     description="Pixels along the hemi-cube's top face (even)")
    tolerance: FloatProperty(name="Tolerance", default=getattr(_M, "tolerance", 1e-3), min=1e-6, max=0.5, precision=5,
                             description="Stop when the unsent energy falls below this fraction of the emitted")
    method: EnumProperty(name="Method", items=METHOD_ITEMS, default="hemicube")
    near_elements: BoolProperty(name="Element Near Field", default=getattr(_M, "near_elements", True),
                                description="Surfaces near a shooting patch see each of its elements, not "
                                            "the patch's mean (off: faster, coarser near contacts)")
    contact_refine: IntProperty(name="Contact Refinement", default=getattr(_M, "contact_refine", 0), min=0, max=4,
                                description="Times the patches along contact lines (objects resting on or "
                                            "passing through surfaces) are refined after the solve (0: off)")
    time_budget: FloatProperty(name="Time Budget", default=0.0, min=0.0, unit="TIME_ABSOLUTE",
                               description="Stop after this many seconds (0 = no limit)")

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
        name="Padding", default=4, min=0, max=64,
        description="Texels between charts, filled from their chart: more keeps filtering and mip-maps from "
                    "bleeding one chart into another, at the cost of image space")
    lightmap_max_size: IntProperty(
        name="Max Size", default=4096, min=16, max=16384,
        description="Largest lightmap width or height: an object that would not fit gets a lower density "
                    "(blurrier light), and more objects start a new image")
    lightmap_content: EnumProperty(name="Content", items=CONTENT_ITEMS, default=defaults.LIGHTMAP_CONTENT,
                                   description="What a texel stores")
    lightmap_float: BoolProperty(name="Full Float", default=False,
                                 description="32-bit float EXR instead of half float: twice the file size, "
                                             "no difference a display shows")
    lightmap_rgbm: BoolProperty(name="RGBM PNG", default=False,
                                description="Also write an 8-bit RGBM PNG beside each EXR (range 8) for game engines")
    lightmap_unwrap_again: BoolProperty(name="Unwrap Again", default=False,
                                        description="Unwrap anew instead of reusing 'RadiosityUV' from an earlier bake")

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
    role: EnumProperty(name="Role", items=ROLE_ITEMS, default="NORMAL")
    texel_density: FloatProperty(name="Texel Density", default=0.0, min=0.0, soft_max=512.0,
                                 description="This object's lightmap texels per scene unit (0 = the scene's)")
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
