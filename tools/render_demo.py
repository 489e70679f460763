"""Render a baked .blend so a person can look at the bake, through the scene's camera, with Cycles
on the CPU (EEVEE needs a GPU context that headless machines lack), the scene's own lights off:
OUT.png shows the lightmaps (the add-on's preview: emission from the EXR on RadiosityUV), and
OUT_vertex.png the `Radiosity` colour attribute as emission.

Usage: python tools/render_demo.py BAKED.blend OUT.png [--samples 16] [--size 512]"""
import argparse
import sys

import bpy

import render_setup   # tools/, beside this script


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("blend")
    ap.add_argument("png")
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--size", type=int, default=512)
    a = ap.parse_args(argv)
    bpy.ops.wm.open_mainfile(filepath=a.blend, load_ui=False, use_scripts=False)
    scene = bpy.context.scene
    if scene.camera is None:
        print(f"render_demo: error: {a.blend} has no camera", file=sys.stderr)
        return 1
    _lights_off(scene, a)
    lightmapped = _preview_lightmaps(scene)
    if lightmapped:
        _render(scene, a.png)
    # then one material for everything: emission of the baked colour attribute
    mat = bpy.data.materials.new("RadiosityDemoView")
    if bpy.app.version < (5, 0, 0):
        mat.use_nodes = True
    nt = mat.node_tree
    nt.nodes.clear()
    attr = nt.nodes.new("ShaderNodeAttribute")
    attr.attribute_name = "Radiosity"
    emit = nt.nodes.new("ShaderNodeEmission")
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(attr.outputs["Color"], emit.inputs["Color"])
    nt.links.new(emit.outputs["Emission"], out.inputs["Surface"])
    bpy.context.view_layer.material_override = mat
    _render(scene, a.png if not lightmapped else a.png[:-4] + "_vertex.png")
    return 0


def _preview_lightmaps(scene):
    """Use the add-on's reversible preview on every object that has a loaded lightmap."""
    try:
        from radiosity_baker import lightmap_bake
    except ImportError:
        return 0
    n = 0
    for ob in scene.objects:
        if ob.type != "MESH" or ob.data.uv_layers.get("RadiosityUV") is None:
            continue
        image = lightmap_bake.lightmap_image(ob.name)
        if image is not None:
            lightmap_bake.enable_preview(ob, image)
            n += 1
    return n


def _lights_off(scene, a):
    render_setup.emission_only(scene, a.samples)
    scene.render.resolution_x = scene.render.resolution_y = a.size


def _render(scene, path):
    scene.render.filepath = path
    bpy.ops.render.render(write_still=True)
    print(f"wrote {path}")


if __name__ == "__main__":
    sys.exit(main())
