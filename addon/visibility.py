"""What a Cycles render of the view layer shows, and a viewport depsgraph that holds all of it.

Blender's viewport depsgraph leaves out objects hidden in the viewport (the eye, the monitor, on the
object or its collections), but a render shows them when they are enabled for renders, so the bake
must see them too. `render_view` shows them for the time of the extraction and then restores every
flag it changed exactly. Objects that a bake hid because a baked copy stands in for them
(HIDDEN_BY_BAKE, see baked_copies) count with the visibility they had before that bake.
"""
from contextlib import contextmanager

HIDDEN_BY_BAKE = "radiosity_hidden_by_bake"  # on an original: {"hide_render", "hide_viewport"} before the bake


def own_hide_render(ob):
    """The object's 'Disable in Renders', as the user set it (not as a bake's stand-in set it)."""
    state = ob.get(HIDDEN_BY_BAKE)
    return bool(state["hide_render"]) if state is not None else bool(ob.hide_render)


def _instanced_collections(objects):
    """Collections instanced by `objects` (and by what those instance, and so on)."""
    seen, stack = {}, [ob.instance_collection for ob in objects
                       if ob.instance_type == "COLLECTION" and ob.instance_collection is not None]
    while stack:
        c = stack.pop()
        if c.name_full in seen:
            continue
        seen[c.name_full] = c
        stack.extend(c.children)
        stack.extend(o.instance_collection for o in c.objects
                     if o.instance_type == "COLLECTION" and o.instance_collection is not None)
    return list(seen.values())


def render_collections(view_layer):
    """The view layer's collections a render sees: not excluded, not disabled in renders, nor under
    one that is. Returns {collection name: LayerCollection}."""
    out, stack = {}, [view_layer.layer_collection]
    while stack:
        lc = stack.pop()
        if lc.exclude or lc.collection.hide_render:
            continue
        out[lc.collection.name_full] = lc
        stack.extend(lc.children)
    return out


def left_out(scene, view_layer):
    """Objects of the scene that a render does not show, by reason: {reason: [names]}. Only objects
    that are not in any rendered collection are named under a collection reason."""
    rendered = render_collections(view_layer)
    excluded, off = set(), set()
    stack = [(view_layer.layer_collection, None)]
    while stack:                      # the first reason met on the way down names the collection
        lc, why = stack.pop()
        if why is None and lc.exclude:
            why = "excluded"
        elif why is None and lc.collection.hide_render:
            why = "off"
        if why is not None:
            (excluded if why == "excluded" else off).update(o.name for o in lc.collection.objects)
        stack.extend((ch, why) for ch in lc.children)
    out = {"disabled in renders": [], "in collections disabled in renders": [],
           "in collections excluded from the view layer": []}
    for ob in scene.objects:
        if ob.type not in {"MESH", "CURVE", "SURFACE", "FONT", "META", "CURVES", "LIGHT"}:
            continue
        in_render = any(c.name_full in rendered for c in ob.users_collection)
        if in_render and own_hide_render(ob):
            out["disabled in renders"].append(ob.name)
        elif not in_render and ob.name in excluded:
            out["in collections excluded from the view layer"].append(ob.name)
        elif not in_render and ob.name in off:
            out["in collections disabled in renders"].append(ob.name)
    for names in out.values():
        names.sort()
    return out


class _Changes:
    """Flags changed for the time of the extraction, to be set back in reverse order."""

    def __init__(self):
        self.undo = []

    def set(self, target, attr, value):
        old = getattr(target, attr)
        if old != value:
            setattr(target, attr, value)
            self.undo.append(lambda: setattr(target, attr, old))

    def unhide_eye(self, ob, view_layer):
        if ob.hide_get(view_layer=view_layer):
            ob.hide_set(False, view_layer=view_layer)
            self.undo.append(lambda: ob.hide_set(True, view_layer=view_layer))

    def restore(self):
        for undo in reversed(self.undo):
            undo()
        self.undo = []


@contextmanager
def render_view(scene, view_layer, depsgraph):
    """Inside: `depsgraph` holds every object a render of `view_layer` shows, also those hidden in
    the viewport. Yields the names of the view layer's objects that were hidden in the viewport and
    are shown for the bake. Everything changed is restored on exit."""
    ch = _Changes()
    try:
        objects = list(scene.objects)
        collections = _instanced_collections(objects)
        objects += [o for c in collections for o in c.objects]
        # by name_full (a linked object's name is not unique), looked up in this map: the view
        # layer's collection is keyed by name and does not know 'Obj [library.blend]'
        layer_objects = {o.name_full: o for o in view_layer.objects}
        in_layer = set(layer_objects)
        before = {n for n in in_layer if layer_objects[n].visible_get(view_layer=view_layer)}
        for ob in objects:
            state = ob.get(HIDDEN_BY_BAKE)
            if state is not None:    # a baked copy stands in for it: bake it as the user left it
                ch.set(ob, "hide_render", bool(state["hide_render"]))
            if ob.hide_render:
                continue
            ch.set(ob, "hide_viewport", False)
            if ob.name_full in in_layer:
                ch.unhide_eye(ob, view_layer)
        for lc in render_collections(view_layer).values():
            ch.set(lc, "hide_viewport", False)
            ch.set(lc.collection, "hide_viewport", False)
        for c in collections:
            if not c.hide_render:
                ch.set(c, "hide_viewport", False)
        revealed = []
        if ch.undo:
            depsgraph.update()
            revealed = sorted(n for n in in_layer - before
                              if layer_objects[n].visible_get(view_layer=view_layer)
                              and layer_objects[n].get(HIDDEN_BY_BAKE) is None)
        yield revealed
    finally:
        if ch.undo:
            ch.restore()
            depsgraph.update()
