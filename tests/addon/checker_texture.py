"""A checker image and a material that shows it as base colour, for the textured-output tests."""
import bpy
import numpy as np


def checker(n, dark, light):
    """An n x n float image of alternating `dark` and `light` texels, and its RGB array (n,n,3)."""
    img = bpy.data.images.new("Checker", n, n, float_buffer=True)
    y, x = np.mgrid[0:n, 0:n]
    rgb = np.where(((x + y) % 2 == 0)[..., None], dark, light)
    img.pixels.foreach_set(np.concatenate([rgb, np.ones((n, n, 1))], axis=2).astype(np.float32).ravel())
    return img, rgb


def image_material(build, name, image):
    """build's material `name` with `image` (closest texel) on its Principled base colour: (material, bsdf)."""
    mat = build.material(name)
    tree = mat.node_tree
    tex = tree.nodes.new("ShaderNodeTexImage")
    tex.image, tex.interpolation = image, "Closest"
    bsdf = next(n for n in tree.nodes if n.type == "BSDF_PRINCIPLED")
    tree.links.new(tex.outputs["Color"], bsdf.inputs["Base Color"])
    return mat, bsdf
