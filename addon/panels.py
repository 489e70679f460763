"""The Radiosity panel (Properties editor, Render tab) and the per-object settings (Object tab)."""
import bpy

from . import baked_copies, lightmap_bake, rc, report, scene_estimate


class _PropertiesPanel:
    """Where our panels live: the Properties editor, Render tab unless a panel says otherwise."""
    bl_space_type = "PROPERTIES"
    bl_region_type = "WINDOW"
    bl_context = "render"


class RENDER_PT_radiosity(_PropertiesPanel, bpy.types.Panel):
    bl_label = "Radiosity"

    def draw(self, context):
        layout = self.layout
        props = context.scene.radiosity
        layout.use_property_split = True
        layout.prop(props, "quality")
        if not props.is_baking:
            # this scene's estimate (scene_estimate), for the settings as they are now
            est = scene_estimate.cached(context.scene)
            job = scene_estimate.running(context.scene)
            row = layout.row()
            if job is not None:   # the Estimate button's steps under way
                row.progress(factor=job.fraction, text=f"{job.message} (Esc cancels)")
            elif est is not None:
                row.label(text=est.text, icon="TIME")
            else:
                row.label(text="Time and error for this scene:", icon="TIME")
            if job is None:
                row.operator("radiosity.estimate", text="" if est is not None else "Estimate", icon="FILE_REFRESH")
        layout.prop(props, "target")
        layout.prop(props, "selection")
        row = layout.row(align=True)
        row.scale_y = 1.4
        if props.is_baking:
            row.progress(factor=props.progress, text=props.progress_text or "Baking")
        else:
            row.operator("radiosity.bake", icon="RENDER_STILL")
            row.operator("radiosity.clear", icon="TRASH", text="Clear")
            row = layout.row(align=True)
            if any(ob.get(lightmap_bake.PREVIEW_STATE) is not None for ob in context.scene.objects):
                row.operator("radiosity.preview_disable", icon="HIDE_ON")
            else:
                row.operator("radiosity.preview_enable", icon="HIDE_OFF")
            row.prop(props, "preview_source", text="")   # switching it while previewing swaps the preview
            line = stale_line(context.scene)
            if line:
                layout.label(text=line, icon="ERROR")
        if props.is_baking:
            layout.label(text="Esc cancels and keeps the result so far")
            layout.label(text="Viewport: Solid, Color 'Attribute' shows it live where Radiosity is active", icon="INFO")


def stale_line(scene):
    """The line the panel shows when baked copies no longer match their originals, else ''."""
    originals = baked_copies.stale(scene)
    return report.stale_copies_line(originals) if originals else ""


class RENDER_PT_radiosity_advanced(_PropertiesPanel, bpy.types.Panel):
    bl_label = "Advanced"
    bl_parent_id = "RENDER_PT_radiosity"
    bl_options = {"DEFAULT_CLOSED"}

    def draw_header(self, context):
        self.layout.prop(context.scene.radiosity, "use_advanced", text="")

    def draw(self, context):
        layout = self.layout
        props = context.scene.radiosity
        layout.use_property_split = True
        if not props.use_advanced:
            # What the preset will use; tick the header to override it.
            s = rc.Settings.preset(props.quality)
            col = layout.column(align=True)
            col.label(text=f"Preset '{props.quality}': hemi-cube {s.hemicube_resolution}, "
                           f"tolerance {s.tolerance:g}, method {s.method}")
            col.label(text="Element and patch size: " + ("automatic" if s.element_size is None and s.patch_size is None
                                                          else f"{s.element_size or 'auto'} / {s.patch_size or 'auto'}"))
            return
        layout.operator("radiosity.advanced_from_preset", icon="PRESET")
        col = layout.column()
        for name in ("element_size", "patch_size", "hemicube_resolution", "tolerance", "method", "near_elements",
                     "contact_refine", "time_budget"):
            col.prop(props, name)


class RENDER_PT_radiosity_lightmap(_PropertiesPanel, bpy.types.Panel):
    bl_label = "Lightmap"
    bl_parent_id = "RENDER_PT_radiosity"

    def draw(self, context):
        layout = self.layout
        props = context.scene.radiosity
        layout.use_property_split = True
        layout.active = props.target != "VERTEX"
        layout.prop(props, "lightmap_dir")
        if props.lightmap_dir.startswith("//") and not bpy.data.filepath:
            layout.label(text="Save the .blend first, or choose an absolute folder", icon="ERROR")
        col = layout.column()
        for name in ("lightmap_atlas", "texel_density", "lightmap_padding", "lightmap_max_size", "lightmap_content"):
            col.prop(props, name)
        col = layout.column(heading="Files")
        col.prop(props, "lightmap_float")
        col.prop(props, "lightmap_rgbm")
        layout.prop(props, "lightmap_unwrap_again")
        # out to engines: the baked pages as glTF (addon/export.py); the operator says what is missing
        row = layout.row()
        row.active = any(lightmap_bake.page_of(ob) for ob in context.scene.objects if ob.type == "MESH")
        row.operator("radiosity.export_gltf", text="Export glTF", icon="EXPORT")


class RENDER_PT_radiosity_report(_PropertiesPanel, bpy.types.Panel):
    bl_label = "Last Bake"
    bl_parent_id = "RENDER_PT_radiosity"

    @classmethod
    def poll(cls, context):
        return bool(context.scene.radiosity.last_report)

    def draw(self, context):
        col = self.layout.column(align=True)
        for line in context.scene.radiosity.last_report.splitlines():
            col.label(text=line)


class OBJECT_PT_radiosity(_PropertiesPanel, bpy.types.Panel):
    bl_context = "object"
    bl_label = "Radiosity"

    @classmethod
    def poll(cls, context):
        return context.object is not None and context.object.type in {"MESH", "CURVE", "SURFACE", "FONT", "META"}

    def draw_header(self, context):
        self.layout.prop(context.object.radiosity, "include", text="")

    def draw(self, context):
        layout = self.layout
        layout.use_property_split = True
        layout.active = context.object.radiosity.include
        layout.prop(context.object.radiosity, "role")
        if context.object.radiosity.role == "":   # 'Receive Only' from an older file
            layout.label(text="Role 'Receive Only' is gone: baked as Normal", icon="INFO")
        # (other types bake through a copy of their evaluated mesh, which takes these settings)
        layout.prop(context.object.radiosity, "texel_density", text="Lightmap Density")
        layout.prop(context.object.radiosity, "lightmap_back")
        if context.object.type == "MESH":
            layout.prop(context.object.radiosity, "bake_see_through")


_classes = (RENDER_PT_radiosity, RENDER_PT_radiosity_advanced, RENDER_PT_radiosity_lightmap, RENDER_PT_radiosity_report,
            OBJECT_PT_radiosity)

register, unregister = bpy.utils.register_classes_factory(_classes)
