"""The README's pictures: a shipped scene baked with the add-on and rendered with Cycles on the CPU,
its lights and sky off, so that every pixel is the baked lightmap (the add-on's preview: emission
from the EXR on RadiosityUV, seen straight by the camera, no bounces).

    .venv/bin/python benchmarks/readme_picture.py                      # docs/images/interior_lightmaps.png
    .venv/bin/python benchmarks/readme_picture.py --scene cornell_box --out docs/images/cornell_box.png
    .venv/bin/python benchmarks/readme_picture.py --gltf docs/images/interior_gltf.png    # both README pictures

With --gltf, the baked scene is also exported with export.export_gltf (RGBM PNG lightmaps), the
.gltf imported into an empty Blender scene with Blender's own glTF importer, and rendered the same
way from what the file holds: each material's lightmap (extras.radiosity_lightmap) on TEXCOORD_1,
decoded as the file says, (rgb * a)^2 * range, into an emission. The two pictures match when the
round trip keeps the lightmap, its UV and its decode; the script prints how far apart they are.

An emission-only scene converges in a few samples (only the pixel filter's edges are noise).
"""
import argparse
import json
import os
import shutil
import sys
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
sys.path.insert(0, os.path.join(ROOT, "tools"))

import bpy  # noqa: E402
import numpy as np  # noqa: E402
import render_setup  # noqa: E402  (tools/: the set-up tools/render_demo.py renders with too)

CAMERA = ("type", "lens", "sensor_width", "sensor_height", "sensor_fit", "shift_x", "shift_y", "clip_start", "clip_end")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scene", default="interior", help="a .blend in blend_scenes/ (default: interior)")
    ap.add_argument("--quality", default="medium")
    ap.add_argument("--texel-density", type=float, default=32.0)
    ap.add_argument("--samples", type=int, default=16)
    ap.add_argument("--width", type=int, default=720)
    ap.add_argument("--out", default=None, help="PNG (default: docs/images/<scene>_lightmaps.png)")
    ap.add_argument("--gltf", default=None, metavar="PNG", help="also render the glTF round trip to PNG")
    ap.add_argument("--gltf-width", type=int, default=480, help="width of the round trip's PNG (default: 480)")
    a = ap.parse_args(argv)
    out = a.out or os.path.join(ROOT, "docs", "images", f"{a.scene}_lightmaps.png")

    import addon
    addon.register()
    bpy.ops.wm.open_mainfile(filepath=os.path.join(ROOT, "blend_scenes", a.scene + ".blend"),
                             load_ui=False, use_scripts=False)
    scene = bpy.context.scene
    work = tempfile.mkdtemp(prefix="readme_picture_")
    try:
        return _make(a, out, work, scene)
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _make(a, out, work, scene):
    from addon import bake, export, lightmap_bake
    t0 = time.perf_counter()
    report = bake.run_bake(scene, quality=a.quality, target="LIGHTMAP", lightmap_dir=os.path.join(work, "lightmaps"),
                           texel_density=a.texel_density)
    print(f"baked {a.scene} at {a.quality} in {time.perf_counter() - t0:.1f} s:",
          *[r for r in report.lines if r.startswith("Wrote")], sep="\n  ")
    for ob in scene.objects:
        image = lightmap_bake.lightmap_image(ob.name) if ob.type == "MESH" else None
        if image is not None:
            lightmap_bake.enable_preview(ob, image)
    render(scene, out, a)

    if a.gltf:
        path = os.path.join(work, a.scene + ".gltf")
        export.export_gltf(scene, path, encoding="rgbm")
        view = scene.camera.matrix_world.copy(), {k: getattr(scene.camera.data, k) for k in CAMERA}
        size = scene.render.resolution_x, scene.render.resolution_y
        bpy.ops.wm.read_factory_settings(use_empty=True)
        scene = bpy.context.scene
        bpy.ops.import_scene.gltf(filepath=path)
        data = bpy.data.cameras.new("camera")        # the same view (the export leaves cameras out)
        for k, v in view[1].items():
            setattr(data, k, v)
        cam = bpy.data.objects.new("camera", data)
        cam.matrix_world = view[0]
        scene.collection.objects.link(cam)
        scene.camera = cam
        scene.render.resolution_x, scene.render.resolution_y = size
        n = show_gltf_lightmaps(path)
        print(f"re-imported {os.path.basename(path)}: {n} materials show their lightmap")
        full = os.path.join(work, "gltf.png")
        render(scene, full, a)
        diff = abs(pixels(full) - pixels(out))
        print(f"glTF round trip against the bake: mean |difference| {diff.mean() * 255:.2f} / 255, "
              f"99th percentile {np.percentile(diff, 99) * 255:.1f} / 255")
        save_scaled(full, a.gltf, a.gltf_width)
    return 0


def pixels(path):
    """(H,W,3) floats in 0..1 of a PNG, as stored."""
    image = bpy.data.images.load(path, check_existing=False)
    w, h = image.size
    px = np.empty(w * h * 4, np.float32)
    image.pixels.foreach_get(px)
    bpy.data.images.remove(image)
    return px.reshape(h, w, 4)[..., :3]


def save_scaled(src, dst, width):
    image = bpy.data.images.load(src, check_existing=False)
    w, h = image.size
    if width and width < w:
        image.scale(width, int(round(h * width / w)))
    image.filepath_raw = os.path.abspath(dst)
    image.file_format = "PNG"
    image.save()
    print(f"wrote {dst} ({os.path.getsize(dst) / 1024:.0f} KB)")


def show_gltf_lightmaps(path):
    """Give every imported material whose glTF material names a lightmap an emission of it, decoded
    as its extras say, on the UV map its texCoord names (the importer calls TEXCOORD_n 'UVMap' for
    n = 0 and 'UVMap.00n' after, in order: the n-th UV map of the mesh)."""
    with open(path) as f:
        gltf = json.load(f)
    folder = os.path.dirname(path)
    done = 0
    for m in gltf.get("materials", []):
        lm = (m.get("extras") or {}).get("radiosity_lightmap")
        mat = bpy.data.materials.get(m.get("name", ""))
        if lm is None or mat is None:
            continue
        image = gltf["images"][gltf["textures"][lm["texture"]]["source"]]
        img = bpy.data.images.load(os.path.join(folder, image["uri"]), check_existing=True)
        img.colorspace_settings.name = "Non-Color"     # the file's texels are data, not sRGB colour
        decode_rgbm(mat, img, lm["texCoord"], float(lm["range"]))
        done += 1
    for ob in bpy.context.scene.objects:      # a UV Map node names the map: the n-th of each mesh
        if ob.type == "MESH":
            for slot in ob.material_slots:
                if slot.material is not None and "radiosity_uv_index" in slot.material:
                    node = slot.material.node_tree.nodes["lightmap uv"]
                    k = int(slot.material["radiosity_uv_index"])
                    if k < len(ob.data.uv_layers):
                        node.uv_map = ob.data.uv_layers[k].name
    return done


def decode_rgbm(mat, image, uv_index, rng):
    """The material's surface becomes emission of linear = (rgb * a)^2 * range from `image`."""
    nt = mat.node_tree
    nt.nodes.clear()
    uv = nt.nodes.new("ShaderNodeUVMap")
    uv.name = "lightmap uv"
    mat["radiosity_uv_index"] = int(uv_index)
    tex = nt.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation, tex.extension = image, "Linear", "EXTEND"
    nt.links.new(uv.outputs["UV"], tex.inputs["Vector"])
    rgb_a = nt.nodes.new("ShaderNodeMix")
    rgb_a.data_type, rgb_a.blend_type = "RGBA", "MULTIPLY"
    rgb_a.inputs["Factor"].default_value = 1.0
    a_in, b_in = [i for i in rgb_a.inputs if i.type == "RGBA"][:2]
    nt.links.new(tex.outputs["Color"], a_in)
    nt.links.new(tex.outputs["Alpha"], b_in)
    out_rgba = next(o for o in rgb_a.outputs if o.type == "RGBA")
    square = nt.nodes.new("ShaderNodeMix")
    square.data_type, square.blend_type = "RGBA", "MULTIPLY"
    square.inputs["Factor"].default_value = 1.0
    a2, b2 = [i for i in square.inputs if i.type == "RGBA"][:2]
    nt.links.new(out_rgba, a2)
    nt.links.new(out_rgba, b2)
    em = nt.nodes.new("ShaderNodeEmission")
    em.inputs["Strength"].default_value = rng
    nt.links.new(next(o for o in square.outputs if o.type == "RGBA"), em.inputs["Color"])
    out = nt.nodes.new("ShaderNodeOutputMaterial")
    nt.links.new(em.outputs["Emission"], out.inputs["Surface"])


def render(scene, path, a):
    """Cycles on the CPU, the scene's lights and sky off, emission straight to the camera."""
    render_setup.emission_only(scene, a.samples)
    r = scene.render
    aspect = r.resolution_y / r.resolution_x
    scene.cycles.use_denoising = False
    r.resolution_x, r.resolution_y = a.width, int(round(a.width * aspect))
    r.image_settings.color_mode = "RGB"
    r.image_settings.color_depth = "8"
    r.image_settings.compression = 100
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    r.filepath = os.path.abspath(path)
    t0 = time.perf_counter()
    bpy.ops.render.render(write_still=True)
    print(f"wrote {path} ({os.path.getsize(path) / 1024:.0f} KB, rendered in {time.perf_counter() - t0:.1f} s)")


if __name__ == "__main__":
    code = main()
    sys.stdout.flush()
    os._exit(code)      # no teardown: bpy 4.2's module crashes there once the add-on is registered
