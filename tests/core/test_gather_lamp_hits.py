"""The final gather reads the light of sun, point and spot lamps where each of its rays lands, not
interpolated between coarse elements: a point under a roof's sun shadow on the floor below it sees
that band of shadow where it falls."""
import numpy as np

from closed_form import rect_z
import radiosity_core as rc
from radiosity_core import lights


def sun_band_scene():
    """A 10 m floor in sun, a roof strip at 3 m casting a shadow band across it, and a small plate
    at 1 m facing down over the band's edge (it sees only the floor)."""
    s = rc.Scene()
    grey = s.add_material(reflectance=(0.5,) * 3)
    s.add_mesh(rect_z(0, 10, 0, 10, 0), [[0, 1, 2, 3]], material=grey)
    s.add_mesh(rect_z(3, 5, -5, 15, 3, up=False), [[0, 1, 2, 3]], material=grey, two_sided=True)
    plate = s.add_mesh(rect_z(6, 6.2, 4.9, 5.1, 1, up=False), [[0, 1, 2, 3]], material=grey)[0]
    s.add_sun_light((1, 0, -1), strength=(3,) * 3)
    return s, plate


def test_the_gather_sees_the_sun_shadow_on_the_floor_where_it_falls():
    s, plate = sun_band_scene()
    r = rc.solve(s, rc.Settings.preset("draft", force={"final_gather"}))
    point = np.array([[6.1, 5.0, 1.0]])
    E = r.evaluate(point, [plate], quantity="irradiance")[0][0, 0]
    # the floor's sunlit radiance (rho E_sun / pi, the sun's own shadow rays) integrated over a fine
    # grid as the point sees it; the floor's own light from the roof's underside is left out: gathers
    # of thousands of rays read 1.055 x this, and the sun interpolated from the elements read 1.106
    m = r._model
    g = (np.arange(400) + 0.5) / 40
    X, Y = np.meshgrid(g, g)
    floor = np.stack([X.ravel(), Y.ravel(), np.zeros(X.size)], 1)
    up = np.tile([0.0, 0.0, 1.0], (len(floor), 1))
    q = (floor - m.centre) * m.scale
    L = 0.5 * lights.lamp_irradiance(m, q, up, m.eps.max() * up)[:, 0] / np.pi
    v = floor - point[0]
    r2 = np.einsum("ij,ij->i", v, v)
    cos = point[0, 2] / np.sqrt(r2)          # at the point (facing down) and at the floor alike
    E_floor = float((L * cos * cos / r2).sum() * (10 / 400) ** 2)
    assert r.stats["elements"] < 400            # elements a metre or more across
    assert E_floor < E < 1.075 * E_floor, (E, E_floor)
