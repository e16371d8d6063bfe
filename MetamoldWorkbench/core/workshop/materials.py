"""Mold silicones, casting resins and the printed plastic: presets and the masses to weigh out.

Presets live in ``Resources/materials.json`` (typical values of material classes; a user's
own file given with ``--materials`` adds to or overrides them). The resin's linear shrinkage
scales the cavity (prepare.shrinkage_factor); the masses here are what a workshop weighs:
silicone per piece split into parts A and B by the mix ratio, resin for one cast, and the
plastic of each metamold and of the walls printed solid.
"""
import json
import os

from .. import ROOT
from ..errors import MetamoldError

PRESETS = os.path.join(ROOT, "Resources", "materials.json")
DEFAULT_SILICONE = "platinum-1to1"


def load(extra=None):
    """The presets, with those of the JSON file ``extra`` added on top."""
    with open(PRESETS) as fh:
        data = json.load(fh)
    if extra:
        try:
            with open(extra) as fh:
                more = json.load(fh)
        except (OSError, ValueError) as exc:
            raise MetamoldError(f"cannot read the materials file {extra} ({exc}); give a JSON "
                                f"file shaped like {PRESETS}") from None
        for group in ("silicones", "resins"):
            data[group].update(more.get(group, {}))
        if "plastic" in more:
            data["plastic"] = more["plastic"]
    return data


def pick(data, group, name):
    """One preset by name, or a MetamoldError that lists the names there are."""
    if name is None:
        return None
    try:
        m = dict(data[group][name])
    except KeyError:
        raise MetamoldError(f"unknown {group[:-1]} '{name}'; choose one of "
                            f"{', '.join(sorted(data[group]))} or add it with --materials FILE"
                            ) from None
    m["name"] = name
    return m


def _split(total, ratio):
    a, b = (float(x) for x in ratio)
    return total * a / (a + b), total * b / (a + b)


def masses(silicone_volumes_mm3, resin_volume_mm3, metamold_volumes_mm3, wall_volume_mm3,
           silicone=None, resin=None, plastic_density=1.24):
    """Grams to weigh out (1 cm3 = 1000 mm3), rounded to 0.1 g.

    ``silicone`` and ``resin`` are preset dicts (``pick``); without a resin only its volume is
    given.
    """
    out = {"plastic_density_g_cm3": plastic_density}
    r1 = lambda x: round(float(x), 1)  # noqa: E731
    if silicone:
        pieces = []
        for i, v in enumerate(silicone_volumes_mm3):
            g = v / 1000.0 * silicone["density"]
            a, b = _split(g, silicone["mix_ratio_by_weight"])
            pieces.append({"index": i, "total_g": r1(g), "A_g": r1(a), "B_g": r1(b)})
        out["silicone"] = silicone
        out["silicone_g"] = pieces
    out["resin_volume_cm3"] = round(resin_volume_mm3 / 1000.0, 2)
    if resin:
        g = resin_volume_mm3 / 1000.0 * resin["density"]
        a, b = _split(g, resin.get("mix_ratio_by_weight", [1, 0]))
        out["resin"] = resin
        out["resin_g"] = {"total_g": r1(g), "A_g": r1(a), "B_g": r1(b)}
    out["metamold_plastic_g"] = [r1(v / 1000.0 * plastic_density) for v in metamold_volumes_mm3]
    out["wall_plastic_g"] = r1(wall_volume_mm3 / 1000.0 * plastic_density)
    return out
