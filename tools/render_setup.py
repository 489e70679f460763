"""Cycles set up to show what was baked, for tools/render_demo.py and benchmarks/readme_picture.py:
the scene's lights and sky off, emission straight to the camera (no bounces), on the CPU (EEVEE
needs a GPU context that headless machines lack), Standard view, PNG output."""


def emission_only(scene, samples):
    """Set `scene` up so that a render shows only emission (the baked light), with `samples`."""
    for ob in scene.objects:
        if ob.type == "LIGHT":
            ob.hide_render = True
    if scene.world is not None:
        scene.world.color = (0.0, 0.0, 0.0)
        if scene.world.node_tree is not None:
            for node in scene.world.node_tree.nodes:
                if node.type == "BACKGROUND":
                    node.inputs["Strength"].default_value = 0.0
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = samples
    scene.cycles.max_bounces = 0          # emission straight to the camera: what was baked
    scene.render.resolution_percentage = 100
    scene.view_settings.view_transform = "Standard"
    scene.render.image_settings.file_format = "PNG"
