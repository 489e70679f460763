"""Every sentence the bake says to the user: the plan, the progress line, the warnings and the summary.

The solver speaks of its own face and mesh numbers ("face 284: hidden under coplanar face 272");
nobody can find those in Blender, so its findings are translated here to the objects and materials
they belong to (through the Extraction's chunks, each of which covers a range of solver faces) and
repeated findings are grouped into one line. The operator puts `status_line` in the status bar; the
Last Bake panel shows `lines`.
"""
import math
import re
from dataclasses import dataclass, field

import numpy as np


@dataclass
class BakeReport:
    ok: bool                    # results were written (also when cancelled: the partial result is kept)
    cancelled: bool
    lines: list = field(default_factory=list)     # the plan, warnings and statistics, one human line each
    stats: dict = field(default_factory=dict)
    seconds: float = 0.0
    warnings: list = field(default_factory=list)  # the lines of `lines` that ask for the user's attention

    @property
    def status_line(self):
        """One line for the status bar: what happened and how many warnings wait in Last Bake."""
        head = "Radiosity bake cancelled, partial result kept" if self.cancelled else "Radiosity bake done"
        line = f"{head} in {self.seconds:.1f} s"
        n = len(self.warnings)
        if n:
            line += f"; {n} warning{'s' if n != 1 else ''}: see Last Bake"
        return line


def names(items, limit=6):
    """'A', 'B' and 3 more."""
    items = list(items)
    if not items:
        return "none"
    s = ", ".join(f"'{n}'" for n in items[:limit])
    return s + (f" and {len(items) - limit} more" if len(items) > limit else "")


def plural(n, word):
    return f"{n:,} {word}{'' if n == 1 else 's'}"


def stale_copies_line(originals):
    """The panel's line when baked copies no longer match what they stand for (baked_copies.stale)."""
    return (f"Baked copies out of date: {names(originals)} changed since the bake "
            "(the copies show the old shape: bake again)")


# -- where a solver face comes from -----------------------------------------------------------------
class FaceNames:
    """Solver face -> the object and material it belongs to, from an Extraction's chunks."""

    def __init__(self, extraction, depsgraph=None):
        self.chunks = [c for c in extraction.chunks if len(c.faces)]
        self.starts = np.array([c.faces.start for c in self.chunks], np.int64)
        self.material_names = getattr(extraction, "material_names", None)   # core id -> name, if extract gives it
        self.depsgraph = depsgraph
        self._slot_cache = {}

    def chunk(self, face):
        i = int(np.searchsorted(self.starts, face, side="right")) - 1
        if i < 0 or face not in self.chunks[i].faces:
            return None
        return self.chunks[i]

    def mesh(self, index):
        """The chunk of the solver's mesh `index` (one add_mesh per chunk with faces, in order)."""
        return self.chunks[index] if 0 <= index < len(self.chunks) else None

    @staticmethod
    def object_label(chunk):
        if chunk.is_light:
            return f"area light '{chunk.object_name}'"
        return f"'{chunk.name}'"

    def polygon(self, face):
        c = self.chunk(face)
        return None if c is None or c.is_light else int(c.tri_poly[face - c.faces.start])

    def material(self, face):
        """The name of the material on solver face `face`, or None when it cannot be told."""
        c = self.chunk(face)
        if c is None or c.is_light:
            return None
        local = face - c.faces.start
        if self.material_names is not None:
            return self.material_names.get(int(c.tri_material[local]))
        slots = self._slots(c)
        if slots is None:
            return None
        mat_index, materials = slots
        p = int(c.tri_poly[local])
        if p >= len(mat_index) or not materials:
            return None
        return materials[min(int(mat_index[p]), len(materials) - 1)]

    def _slots(self, c):
        # (material index per evaluated polygon, material name per slot) of the chunk's object
        key = id(c)
        if key not in self._slot_cache:
            self._slot_cache[key] = _object_slots(c, self.depsgraph)
        return self._slot_cache[key]


def _object_slots(chunk, depsgraph):
    import bpy
    from .extract import foreach
    ob = bpy.data.objects.get(chunk.object_name)
    if ob is None or ob.type != "MESH":
        return None
    mesh = ob.data
    if not chunk.same_topology and depsgraph is not None:
        mesh = ob.evaluated_get(depsgraph).data   # the polygons the chunk was made of
    materials = [s.material.name if s.material is not None else "(no material)" for s in ob.material_slots]
    return foreach(mesh.polygons, "material_index"), materials


# -- the solver's findings, in the user's words --------------------------------------------------------
_HIDDEN = re.compile(r"face (\d+): hidden under coplanar face (\d+) \((all of it|the part beneath), left out\)")
_DEGENERATE = re.compile(r"mesh (\d+): skipped (\d+) degenerate face\(s\)")
_UNSEEN = re.compile(r"(\d+) emitting face\(s\) send less than 1% of their light onto any surface \(faces ([\d, ]+)")
_ANY_FACE = re.compile(r"\bfaces? (\d+(?:, \d+)*)")
_ANY_MESH = re.compile(r"\bmesh (\d+)\b")


def solver_warnings(warnings, extraction, depsgraph=None):
    """The core's warnings as report lines naming objects and materials, repeated findings grouped."""
    where = FaceNames(extraction, depsgraph)
    hidden = {}     # (object, material, covering object, wholly) -> set of polygons
    unseen = {}     # (object, material) -> faces
    out = []
    for w in warnings:
        w = str(w)
        m = _HIDDEN.fullmatch(w)
        if m and where.chunk(int(m[1])) is not None and where.chunk(int(m[2])) is not None:
            face, top = int(m[1]), int(m[2])
            key = (where.object_label(where.chunk(face)), where.material(face),
                   where.object_label(where.chunk(top)), m[3] == "all of it")
            hidden.setdefault(key, set()).add(where.polygon(face))
            continue
        m = _DEGENERATE.match(w)
        if m and where.mesh(int(m[1])) is not None:
            out.append(f"{where.object_label(where.mesh(int(m[1])))}: {plural(int(m[2]), 'degenerate face')} "
                       "left out (zero area or fewer than 3 distinct corners)")
            continue
        m = _UNSEEN.match(w)
        if m:
            for f in (int(x) for x in m[2].split(",") if x.strip()):
                c = where.chunk(f)
                if c is not None:
                    unseen.setdefault((where.object_label(c), where.material(f)), set()).add(f)
            if unseen:
                continue
        out.append(_name_numbers(w, where))
    for (ob, mat, top, wholly), polys in hidden.items():
        on = f"{ob}" + (f" (material '{mat}')" if mat else "")
        what = "hidden under" if wholly else "partly hidden under"
        cover = "its own coplanar faces" if top == ob else f"coplanar faces of {top}"
        out.append(f"{on}: {plural(len(polys), 'face')} {what} {cover}; "
                   f"the covered {'faces are' if wholly else 'parts are'} left out of the bake")
    if unseen:
        who = ", ".join(ob + (f" (material '{mat}')" if mat else "") for ob, mat in unseen)
        out.append(f"Emitting faces of {who} send less than 1% of their light onto any surface; "
                   "the rest escapes: do they face away from the scene?")
    return out


def _name_numbers(line, where):
    """A finding this module does not know: at least its face and mesh numbers become names."""
    def faces(m):
        chunks = []
        for x in m[1].split(", "):
            c = where.chunk(int(x))
            label = where.object_label(c) if c is not None else None
            if label and label not in chunks:
                chunks.append(label)
        return ("faces of " + ", ".join(chunks)) if chunks else "faces"

    def mesh(m):
        c = where.mesh(int(m[1]))
        return where.object_label(c) if c is not None else "a mesh"

    return _ANY_MESH.sub(mesh, _ANY_FACE.sub(faces, line))


# -- the plan, the statistics, the progress line ---------------------------------------------------
def _mean(v):
    try:
        return float(np.mean(v))
    except (TypeError, ValueError):
        return float("nan")


def _count(v):
    return len(v) if isinstance(v, (list, tuple)) else int(v or 0)


def plan_lines(plan, stats=None):
    """One line per effect of the solver's plan: on or off and why; after a bake (stats), also what
    the decision cost or saved."""
    out = []
    for effect, on in plan.needs.items():
        line = f"  {effect.replace('_', ' ')}: {'on' if on else 'off'} - {plan.reasons.get(effect, '')}"
        cost = _effect_cost(effect, on, stats) if stats is not None else ""
        out.append(line + (f" [{cost}]" if cost else ""))
    return out


def _effect_cost(effect, on, stats):
    stage = stats.get("stage_seconds") or {}
    if effect == "occlusion":
        return (f"{_count(stats.get('rays')):,} rays, {stats.get('ray_seconds', 0.0):.2f} s in ray casting" if on
                else "no ray cast: exact analytic factors")
    if effect == "color":
        return "3 colour bands solved" if on else "1 band solved for all three"
    if effect == "interreflection":
        return (f"{_count(stats.get('shots')):,} shots, {stage.get('shooting', 0.0):.2f} s" if on
                else "one direct pass, no shooting loop")
    if effect in ("point_lights", "sun", "sky"):
        return f"light stage {stage.get('lights', 0.0):.2f} s" if on else "no light stage for it"
    if effect == "refinement" and on:
        return f"{_count(stats.get('refined_patches'))} patches refined, {stage.get('refinement', 0.0):.2f} s"
    if effect == "final_gather" and on:
        return "rays at every corner and texel instead of interpolation"
    return ""


def stat_lines(stats, quality, seconds):
    """What the bake did and cost; the solver's own warnings are not among them (solver_warnings)."""
    lines = []
    head = "Cancelled: partial result kept" if stats.get("cancelled") else "Done"
    lines.append(f"{head}: {quality} quality, {seconds:.2f} s; {stats.get('shots', 0)} shots, "
                 f"{stats.get('patches', '?')} patches, {stats.get('elements', '?')} elements, "
                 f"unsent {_mean(stats.get('residual', float('nan'))):.3%} of emitted")
    e, a, x, u = (_mean(stats.get(k, float("nan"))) for k in ("emitted", "absorbed", "escaped", "unsent"))
    if math.isfinite(e) and e > 0:
        err = abs(e - (a + x + u)) / e
        lines.append(f"Energy (band mean, W): emitted {e:.4g} = absorbed {a:.4g} + escaped {x:.4g} "
                     f"+ unsent {u:.4g} (balance {err:.1e})")
    if stats.get("estimated_error") is not None:
        if (stats.get("plan") or {}).get("final_gather"):
            # the Cornell box's figure says nothing of a scene of many small faces
            lines.append(f"Expected error: these settings measure about {stats['estimated_error']:.1%} on the "
                         "Cornell box, but this scene is made of many small faces, where they measure about 10 % "
                         "(a real 125k-triangle scene at draft and medium, docs/scale.md)")
        else:
            lines.append(f"Expected error for these settings: about {stats['estimated_error']:.1%} "
                         "(on the Cornell box: a preset's measured error, else the study's fitted model)")
    est = stats.get("estimate_before")
    if est:
        lines.append(f"Time: estimated {est:.1f} s before the bake, took {seconds:.1f} s "
                     f"({seconds / est:.1f}x the estimate)")
    elif stats.get("estimated_seconds"):
        ratio = stats.get("estimate_ratio")
        lines.append(f"Time estimate before the bake: {stats['estimated_seconds']:.1f} s"
                     + (f" (took {ratio:.1f}x that)" if ratio else ""))
    if stats.get("skipped_faces") or stats.get("contact_cuts"):
        lines.append(f"Solver: {_count(stats.get('skipped_faces'))} degenerate faces skipped, "
                     f"{_count(stats.get('contact_cuts'))} faces cut where objects touch or cross")
    return lines


def setup_message(p):
    """The progress line of a setup stage: 'Radiosity setup: contact lines: 124,706 faces, about 4 s left'."""
    if p is None:
        return "Radiosity setup: starting"
    eta = getattr(p, "eta", None)
    return f"Radiosity setup: {p.stage}" + (f", about {eta:.0f} s left" if eta is not None else "")


def eta_text(eta):
    if eta is None or not math.isfinite(eta):
        return ""
    return f", about {eta:.0f} s left" if eta >= 1 else ", under a second left"


def assemble(*, head, notes, warnings, stats_lines, plan, results):
    """The Last Bake panel's lines: the scene, notes, the warnings under their count, the statistics,
    the plan, what was written. Returns (lines, warnings)."""
    warnings = list(dict.fromkeys(warnings))    # the same sentence from two sources is said once
    lines = list(head) + list(notes)
    if warnings:
        lines.append(f"{plural(len(warnings), 'warning')}:")
        lines += warnings
    lines += list(stats_lines) + list(plan) + list(results)
    return lines, warnings
