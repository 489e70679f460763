"""The add-on tests drive the real bpy module headless. The add-on is registered once from the dev
tree; every test starts from Blender's empty factory scene and builds what it needs with bpy."""
import math
import os
import sys

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
if ROOT not in sys.path:
    sys.path.insert(0, ROOT)

bpy = pytest.importorskip("bpy")

@pytest.fixture(scope="session")
def addon():
    import addon as package
    package.register()
    yield package
    package.unregister()

@pytest.fixture
def clean(addon):
    bpy.ops.wm.read_factory_settings(use_empty=True)
    yield bpy.context.scene

class Build:
    """Small scenes made with bpy: meshes from numpy, Principled materials, lights."""

    @staticmethod
    def material(name, base=(0.5, 0.5, 0.5), emission=(0.0, 0.0, 0.0), strength=0.0, **inputs):
        mat = bpy.data.materials.new(name)
        if mat.node_tree is None:
            mat.use_nodes = True  # only bpy < 5.0 creates materials without a node tree
        bsdf = next(n for n in mat.node_tree.nodes if n.type == "BSDF_PRINCIPLED")
        bsdf.inputs["Base Color"].default_value = (*base, 1.0)
        bsdf.inputs["Emission Color"].default_value = (*emission, 1.0)
        bsdf.inputs["Emission Strength"].default_value = strength
        for k, v in inputs.items():
            bsdf.inputs[k].default_value = v
        return mat

    @staticmethod
    def mesh(name, verts, faces, materials=(), material_index=None, location=(0, 0, 0)):
        me = bpy.data.meshes.new(name)
        me.from_pydata([tuple(map(float, v)) for v in verts], [], [tuple(map(int, f)) for f in faces])
        for m in materials:
            me.materials.append(m)
        if material_index is not None:
            me.polygons.foreach_set("material_index", np.asarray(material_index, np.int32))
        me.update()
        ob = bpy.data.objects.new(name, me)
        ob.location = location
        bpy.context.scene.collection.objects.link(ob)
        return ob

    @staticmethod
    def grid(name, size, n, z=0.0, material=None):
        """A square floor of n x n quads facing +Z, centred on the origin (a vertex at the centre for even n)."""
        xs = np.linspace(-size / 2, size / 2, n + 1)
        verts = [(x, y, z) for y in xs for x in xs]
        faces = [(j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i)
                 for j in range(n) for i in range(n)]
        return Build.mesh(name, verts, faces, [material] if material else ())

    @staticmethod
    def box_room(name, size=(4.0, 4.0, 3.0), material=None):
        """A closed box of six quads with their fronts facing inside (a room seen from within)."""
        x, y, z = size
        v = [(0, 0, 0), (x, 0, 0), (x, y, 0), (0, y, 0), (0, 0, z), (x, 0, z), (x, y, z), (0, y, z)]
        f = [(0, 1, 2, 3), (4, 7, 6, 5), (0, 4, 5, 1), (1, 5, 6, 2), (2, 6, 7, 3), (3, 7, 4, 0)]
        return Build.mesh(name, v, f, [material] if material else ())

    @staticmethod
    def cube(name, centre, half, material=None):
        """A closed box with outward fronts (a solid)."""
        c, h = np.asarray(centre, float), half
        v = [c + h * np.array(s) for s in
             [(-1, -1, -1), (1, -1, -1), (1, 1, -1), (-1, 1, -1), (-1, -1, 1), (1, -1, 1), (1, 1, 1), (-1, 1, 1)]]
        f = [(0, 3, 2, 1), (4, 5, 6, 7), (0, 1, 5, 4), (1, 2, 6, 5), (2, 3, 7, 6), (3, 0, 4, 7)]
        return Build.mesh(name, v, f, [material] if material else ())

    @staticmethod
    def instanced(collection_name, ob, instancer_name, location, exclude=True):
        """`ob` moved into a collection of its own, and an empty instancing that collection at
        `location`; exclude: the collection kept out of the view layer, so the object is seen only
        through the instance. Returns the instancer."""
        col = bpy.data.collections.new(collection_name)
        bpy.context.scene.collection.children.link(col)
        bpy.context.scene.collection.objects.unlink(ob)
        col.objects.link(ob)
        bpy.context.view_layer.layer_collection.children[collection_name].exclude = exclude
        place = bpy.data.objects.new(instancer_name, None)
        place.instance_type, place.instance_collection = "COLLECTION", col
        place.location = location
        bpy.context.scene.collection.objects.link(place)
        return place

    @staticmethod
    def world(color=(1.0, 1.0, 1.0), strength=1.0, name="World"):
        """A world of one colour x strength: the sky for the add-on, the background for Cycles."""
        world = bpy.data.worlds.new(name)
        bpy.context.scene.world = world
        if world.node_tree is None:
            world.use_nodes = True  # only bpy < 5.0 creates worlds without a node tree
        bg = next(n for n in world.node_tree.nodes if n.type == "BACKGROUND")
        bg.inputs["Color"].default_value = (*color, 1.0)
        bg.inputs["Strength"].default_value = strength
        return world

    @staticmethod
    def light(name, kind, location=(0, 0, 0), energy=100.0, rotation=(0, 0, 0), **props):
        data = bpy.data.lights.new(name, kind)
        data.energy = energy
        for k, v in props.items():
            setattr(data, k, v)
        ob = bpy.data.objects.new(name, data)
        ob.location = location
        ob.rotation_euler = rotation
        bpy.context.scene.collection.objects.link(ob)
        return ob

    @staticmethod
    def corner_colors(ob, name="Radiosity"):
        """(L,3) float RGB of a colour attribute on the object's mesh."""
        attr = ob.data.color_attributes[name]
        rgba = np.empty(len(ob.data.loops) * 4, np.float32)
        attr.data.foreach_get("color", rgba)
        return rgba.reshape(-1, 4)[:, :3]

    @staticmethod
    def corner_positions(ob):
        me = ob.data
        co = np.empty(len(me.vertices) * 3)
        me.vertices.foreach_get("co", co)
        cv = np.empty(len(me.loops), np.int64)
        me.loops.foreach_get("vertex_index", cv)
        m = np.array(ob.matrix_world)
        return co.reshape(-1, 3)[cv] @ m[:3, :3].T + m[:3, 3]

    @staticmethod
    def core_at_corners(ob, chunk, result, side=+1):
        """The core's radiance at each corner of `ob`, on the first loop triangle holding that corner
        (core faces of a chunk are its loop triangles, in order)."""
        me = ob.data
        me.calc_loop_triangles()
        loops = np.empty(len(me.loop_triangles) * 3, np.int64)
        me.loop_triangles.foreach_get("loops", loops)
        face = np.full(len(me.loops), len(me.loop_triangles), np.int64)
        np.minimum.at(face, loops, np.repeat(np.arange(len(me.loop_triangles)), 3))
        pos = Build.corner_positions(ob)
        return np.asarray(result.radiance_at(pos, face + chunk.faces.start, side=side), np.float32)

    @staticmethod
    def rect_form_factor(a, b, d):
        """Point-to-parallel-rectangle form factor, point under one corner of an a x b rectangle at height d."""
        x, y = a / d, b / d
        return (x / math.sqrt(1 + x * x) * math.atan(y / math.sqrt(1 + x * x))
                + y / math.sqrt(1 + y * y) * math.atan(x / math.sqrt(1 + y * y))) / (2 * math.pi)

@pytest.fixture
def build(clean):
    return Build


@pytest.fixture
def helpers(addon):
    """The same helpers, for tests that open a .blend instead of starting from an empty scene."""
    return Build
