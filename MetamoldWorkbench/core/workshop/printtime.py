"""How long a printed part takes on an FDM printer, and the plastic it takes as printed.

An estimate, not a slicer: a slicer lays each layer as perimeters round the part's outline,
solid layers under and over it, and a sparse infill between. Here that shell is the part's
surface area times the shell's thickness there (``perimeters`` lines where the surface is
upright, ``solid_layers`` layers where it faces up or down, blended by the normal), at most
the part's volume; the infill is the rest times ``infill``. Each is extruded at its
volumetric rate (line width x layer height x speed), and every layer adds ``layer_s`` for
travel and the layer change. Accelerations, retractions, supports and the first layer's
slower speed are not modelled, so the figure is for planning a day of printing: a slicer's
time for the same profile is the one to trust. The profile is the ``print`` entry of the
plastic preset (``Resources/materials.json``).
"""
import numpy as np

from ..geometry import mesh as M

#: a common 0.4 mm nozzle profile at moderate speeds, as most slicers ship it
DEFAULT_PROFILE = {"layer_mm": 0.2, "line_width_mm": 0.45, "perimeters": 3, "solid_layers": 4,
                   "infill": 0.2, "perimeter_speed_mm_s": 40.0, "infill_speed_mm_s": 80.0,
                   "layer_s": 2.0}


def estimate(V, F, up, profile=None, density=1.24):
    """``{"hours", "plastic_g"}`` of printing the closed mesh (V, F) with ``up`` (a unit
    vector) pointing away from the bed, ``density`` in g/cm3."""
    p = {**DEFAULT_PROFILE, **(profile or {})}
    V = np.asarray(V, np.float64)
    up = np.asarray(up, np.float64) / np.linalg.norm(up)
    area = M.face_areas(V, F)
    nz2 = np.square(M.face_normals(V, F) @ up)
    wall = p["perimeters"] * p["line_width_mm"]
    cap = p["solid_layers"] * p["layer_mm"]
    volume = max(float(M.signed_volume(V, F)), 0.0)
    upright = float(np.sum(area * (1.0 - nz2))) * wall
    flat = float(np.sum(area * nz2)) * cap
    if upright + flat > volume:     # thinner than its shell: printed solid
        upright, flat = (upright * volume / (upright + flat), flat * volume / (upright + flat))
    sparse = p["infill"] * (volume - upright - flat)
    line = p["line_width_mm"] * p["layer_mm"]
    seconds = (upright / (line * p["perimeter_speed_mm_s"])
               + (flat + sparse) / (line * p["infill_speed_mm_s"]))
    height = float(np.ptp(V @ up))
    seconds += np.ceil(height / p["layer_mm"]) * p["layer_s"]
    return {"hours": round(seconds / 3600.0, 2),
            "plastic_g": round((upright + flat + sparse) / 1000.0 * density, 1)}
