"""radiosity_core: progressive hemi-cube radiosity (pure Python + numpy, Embree for visibility).

    import radiosity_core as rc
    scene = rc.Scene()
    m = scene.add_material(reflectance=(0.5, 0.5, 0.5), emission=(0, 0, 0))
    faces = scene.add_mesh(vertices, faces, material=m, two_sided=False)
    result = rc.solve(scene, rc.Settings(), progress=None)
    result.face_radiance, result.radiance_at(points, faces), result.stats

No bpy anywhere in this package."""
from . import estimate
from .analysis import Plan, analyze
from .errors import Cancelled, RadiosityError
from .scene import Scene
from .settings import PRESETS, Settings
from .solver import Progress, Solver, solve
from .result import Result
from .visibility import HAVE_EMBREE

__all__ = ["Cancelled", "analyze", "Plan", "RadiosityError", "Scene", "Settings", "PRESETS", "Solver", "solve", "Result", "Progress", "HAVE_EMBREE"]
