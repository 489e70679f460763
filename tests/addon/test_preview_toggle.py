"""The preview toggle with the real bpy: the bake leaves the user's active colour attribute active;
Preview Baked Lighting shows either result (Preview Source: the `Radiosity` colour attribute through
a Color Attribute node that names it, or the lightmap) on copies of the materials; switching the
source while previewing swaps; End Lighting Preview gives the user's materials back untouched."""
import numpy as np
import pytest

bpy = pytest.importorskip("bpy")

from addon import bake, lightmap_bake as lmb  # noqa: E402


def tree_signature(mat):
    nt = mat.node_tree
    nodes = sorted((n.name, n.bl_idname) for n in nt.nodes)
    links = sorted((l.from_node.name, l.from_socket.identifier, l.to_node.name, l.to_socket.identifier) for l in nt.links)
    return nodes, links


def emission_input(mat):
    """What feeds the Color of the Emission behind the material's active output."""
    nt = mat.node_tree
    out = next(n for n in nt.nodes if n.type == "OUTPUT_MATERIAL" and n.is_active_output)
    em = out.inputs["Surface"].links[0].from_node
    assert em.type == "EMISSION"
    return em.inputs["Color"].links[0].from_node


def upstream(node):
    """Every node that feeds `node`, directly or not."""
    seen, todo = [], [node]
    while todo:
        n = todo.pop()
        for s in n.inputs:
            for link in s.links:
                if link.from_node not in seen:
                    seen.append(link.from_node)
                    todo.append(link.from_node)
    return seen


@pytest.fixture
def room(build):
    white = build.material("White", base=(0.7, 0.7, 0.7))
    red = build.material("Red", base=(0.7, 0.1, 0.1))
    room = build.box_room("Room", size=(2.0, 2.0, 2.0), material=white)
    box = build.cube("Box", centre=(1.0, 1.0, 0.3), half=0.3, material=red)
    build.light("Lamp", "POINT", location=(0.6, 0.7, 1.6), energy=300.0)
    me = box.data
    col = me.color_attributes.new("Col", "BYTE_COLOR", "CORNER")
    col.data.foreach_set("color", np.tile([0.2, 0.4, 0.6, 1.0], len(me.loops)))
    me.color_attributes.active_color_name = "Col"
    me.color_attributes.default_color_name = "Col"
    props = bpy.context.scene.radiosity
    props.quality, props.texel_density = "draft", 6.0
    return room, box


def test_bake_keeps_the_users_active_colour_attribute(room):
    room_ob, box = room
    report = bake.run_bake(bpy.context.scene, target="VERTEX")
    assert report.ok, report.lines
    ca = box.data.color_attributes
    assert ca.get("Radiosity") is not None
    assert ca.active_color_name == "Col" and ca.default_color_name == "Col"
    # a mesh without colour attributes of its own gets Radiosity (Blender's first is active)
    assert room_ob.data.color_attributes.active_color_name == "Radiosity"
    assert bpy.ops.radiosity.clear() == {"FINISHED"}
    assert ca.get("Radiosity") is None and ca.active_color_name == "Col"


def test_clear_restores_what_an_older_bake_replaced(room):
    _room_ob, box = room
    bake.run_bake(bpy.context.scene, target="VERTEX")
    box.data.color_attributes.active_color_name = "Radiosity"   # what bakes before did
    assert bpy.ops.radiosity.clear() == {"FINISHED"}
    assert box.data.color_attributes.active_color_name == "Col"


def test_attribute_preview_swap_to_lightmap_and_end(room, tmp_path):
    room_ob, box = room
    red = bpy.data.materials["Red"]
    sig = tree_signature(red)
    n_mat = len(bpy.data.materials)
    report = bake.run_bake(bpy.context.scene, target="BOTH", lightmap_dir=str(tmp_path))
    assert report.ok, report.lines
    props = bpy.context.scene.radiosity

    props.preview_source = "ATTRIBUTE"
    assert bpy.ops.radiosity.preview_enable() == {"FINISHED"}
    assert lmb.preview_source(box) == "ATTRIBUTE"
    slot = box.material_slots[0]
    assert slot.link == "OBJECT" and slot.material is not red and slot.material.get(lmb.PREVIEW_TAG)
    assert box.data.materials[0] is red and tree_signature(red) == sig
    src = emission_input(slot.material)
    assert src.type == "VERTEX_COLOR" and src.layer_name == "Radiosity"
    assert box.data.color_attributes.active_color_name == "Col"       # the preview does not need it active
    # the two-sided room shows RadiosityBack on its back faces
    names = sorted(n.layer_name for n in upstream(emission_input(room_ob.material_slots[0].material))
                   if n.type == "VERTEX_COLOR")
    assert names == ["Radiosity", "RadiosityBack"]

    # switching the source while previewing swaps: lightmap nodes, no colour attribute node, no stacked copies
    props.preview_source = "LIGHTMAP"
    assert lmb.preview_source(box) == "LIGHTMAP"
    tex = emission_input(box.material_slots[0].material)
    assert tex.type == "TEX_IMAGE" and tex.image == lmb.lightmap_image("Box")
    assert not [n for n in box.material_slots[0].material.node_tree.nodes if n.type == "VERTEX_COLOR"]
    assert len([m for m in bpy.data.materials if m.get(lmb.PREVIEW_TAG)]) == 2
    props.preview_source = "ATTRIBUTE"
    assert emission_input(box.material_slots[0].material).type == "VERTEX_COLOR"
    assert len([m for m in bpy.data.materials if m.get(lmb.PREVIEW_TAG)]) == 2

    assert bpy.ops.radiosity.preview_disable() == {"FINISHED"}
    assert box.get(lmb.PREVIEW_STATE) is None and box.material_slots[0].link == "DATA"
    assert box.material_slots[0].material is red and room_ob.material_slots[0].material.name == "White"
    assert tree_signature(red) == sig and len(bpy.data.materials) == n_mat
    # not previewing: changing the source previews nothing
    props.preview_source = "LIGHTMAP"
    assert box.get(lmb.PREVIEW_STATE) is None


def test_lightmap_only_bake_skips_the_attribute_preview(room, tmp_path):
    _room_ob, box = room
    red = bpy.data.materials["Red"]
    props = bpy.context.scene.radiosity
    bake.run_bake(bpy.context.scene, target="LIGHTMAP", lightmap_dir=str(tmp_path))
    assert box.data.color_attributes.get("Radiosity") is None
    props.preview_source = "ATTRIBUTE"
    done, lines = lmb.preview_scene(bpy.context.scene, "ATTRIBUTE")
    assert done == [] and len(lines) == 1 and "'Box'" in lines[0] and "'Room'" in lines[0]
    assert bpy.ops.radiosity.preview_enable() == {"CANCELLED"} and box.material_slots[0].material is red
    props.preview_source = "LIGHTMAP"
    assert bpy.ops.radiosity.preview_enable() == {"FINISHED"}
    assert emission_input(box.material_slots[0].material).type == "TEX_IMAGE"
    # swapping to a source the objects lack ends their preview (no stale lightmap preview left)
    props.preview_source = "ATTRIBUTE"
    assert box.get(lmb.PREVIEW_STATE) is None and box.material_slots[0].material is red
    assert not [m for m in bpy.data.materials if m.get(lmb.PREVIEW_TAG)]


def test_rebake_under_attribute_preview_keeps_that_preview(room, tmp_path):
    _room_ob, box = room
    red = bpy.data.materials["Red"]
    props = bpy.context.scene.radiosity
    props.preview_source = "ATTRIBUTE"
    bake.run_bake(bpy.context.scene, target="BOTH", lightmap_dir=str(tmp_path))
    assert bpy.ops.radiosity.preview_enable() == {"FINISHED"}
    # the solver sees the user's materials, and the same preview is back afterwards
    report = bake.run_bake(bpy.context.scene, target="BOTH", lightmap_dir=str(tmp_path))
    assert report.ok, report.lines
    assert lmb.preview_source(box) == "ATTRIBUTE"
    assert emission_input(box.material_slots[0].material).type == "VERTEX_COLOR"
    assert len([m for m in bpy.data.materials if m.get(lmb.PREVIEW_TAG)]) == 2
    assert bpy.ops.radiosity.clear() == {"FINISHED"}     # Clear ends the preview too
    assert box.get(lmb.PREVIEW_STATE) is None and box.material_slots[0].material is red



def test_the_preview_source_follows_what_was_baked(room, tmp_path):
    _room_ob, box = room
    scene, props = bpy.context.scene, bpy.context.scene.radiosity

    def bake_(target):
        report = bake.run_bake(scene, target=target, lightmap_dir=str(tmp_path))
        assert report.ok, report.lines
        return props.preview_source

    # under the attribute preview, a lightmap-only bake shows the lightmap
    props.preview_source = "ATTRIBUTE"
    assert bake_("BOTH") == "ATTRIBUTE"
    assert bpy.ops.radiosity.preview_enable() == {"FINISHED"}
    assert bake_("LIGHTMAP") == "LIGHTMAP"
    tex = emission_input(box.material_slots[0].material)
    assert tex.type == "TEX_IMAGE" and tex.image == lmb.lightmap_image("Box")
    assert len([m for m in bpy.data.materials if m.get(lmb.PREVIEW_TAG)]) == 2
    # both baked: the source the user chose, though a bake of one result switched it since
    assert bake_("BOTH") == "ATTRIBUTE"
    assert emission_input(box.material_slots[0].material).type == "VERTEX_COLOR"
    props.preview_source = "LIGHTMAP"
    assert bake_("VERTEX") == "ATTRIBUTE"      # only the attribute baked
    assert emission_input(box.material_slots[0].material).type == "VERTEX_COLOR"


def test_what_a_bake_wrote_sets_the_source(room):
    from addon.properties import follow_bake
    props = bpy.context.scene.radiosity
    assert props.preview_source_chosen == ""
    follow_bake(props, lightmaps=True, attributes=False)
    assert props.preview_source == "LIGHTMAP"
    follow_bake(props, lightmaps=True, attributes=True)        # never chosen: as it is
    assert props.preview_source == "LIGHTMAP" and props.preview_source_chosen == ""
    follow_bake(props, lightmaps=False, attributes=True)       # Both cancelled before its lightmaps
    assert props.preview_source == "ATTRIBUTE"
    follow_bake(props, lightmaps=False, attributes=False)      # nothing written: as it is
    assert props.preview_source == "ATTRIBUTE"
    props.preview_source = "LIGHTMAP"                          # the user's choice
    follow_bake(props, lightmaps=False, attributes=True)
    follow_bake(props, lightmaps=True, attributes=True)
    assert props.preview_source == "LIGHTMAP" and props.preview_source_chosen == "LIGHTMAP"
