"""Every design parameter, defined once: its name in the engine, its command-line option, its
MoldProject property with unit, its Design panel field, default, help text, and the first
stage it affects.

The CLI (``cli.build_parser``), ``pipeline.DesignParams``' defaults, ``MoldProject``'s
properties and stage staleness (objects/project.py), the arguments a project's rebuild runs
(rebuild.engine_args), the Design panel's fields (gui/commands.py) and the batch options
are all generated from :data:`PARAMS`. Pure Python: FreeCAD imports it too.
"""
from dataclasses import dataclass

#: the formats `metamold export` and the GUI's Export write a document's solids in
EXPORT_FORMATS = ("step", "stl", "3mf")

#: the engine's stages as they run, each with the stages it reads (pipeline.Design)
STAGE_PARENTS = {
    "prepare": (), "topology": ("prepare",), "visibility": ("topology",),
    "tubeness": ("topology",), "moldability": ("visibility", "tubeness"),
    "segmentation": ("moldability",), "parting": ("segmentation",),
    "metamold": ("parting",), "export": ("metamold",),
}


@dataclass(frozen=True)
class Param:
    """One design parameter.

    name: the ``pipeline.DesignParams`` field. flag: the ``metamold design`` option.
    kind: how the option reads its value: "int" / "float" (positive), "real" (any float),
    "flag", "vector" (repeatable X,Y,Z), "cone" (repeatable X,Y,Z:DEG), "name", "file", "bed".
    default: the engine's default (None: not set). help: one sentence for --help, the
    property editor and the panel's tooltip. stage: the first stage a change recomputes.
    prop / prop_type / group: the MoldProject property (None: not a project parameter);
    prop_default: its value when the engine's default is None. panel: (label, minimum,
    maximum) of the Design panel's field, None when it has none. batch: passed on by
    ``metamold batch``; segment: an option of ``metamold segment`` too.
    """
    name: str
    flag: str
    kind: str
    default: object
    help: str
    stage: str
    metavar: str = None
    unit: str = ""
    prop: str = None
    prop_type: str = None
    group: str = None
    prop_default: object = None
    panel: tuple = None
    batch: bool = True
    segment: bool = False


PARAMS = (
    Param("size", "--size", "float", None, "Scale the model so that its longest side is this "
          "long (none: the file's units are mm)", "prepare", "MM", "mm", "Size",
          "App::PropertyLength", "Model", 0.0, ("Longest side", 0.0, 5000.0),
          segment=True),
    Param("faces", "--faces", "int", 60000, "Segmentation resolution in triangles",
          "prepare", "N", "", "Faces", "App::PropertyInteger", "Segmentation",
          panel=("Resolution (faces)", 500, 500000), segment=True),
    Param("largest", "--largest", "flag", False, "Keep only the largest body of a file with "
          "several", "prepare", None, "", "Largest", "App::PropertyBool", "Model",
          segment=True),
    Param("directions", "--directions", "int", 650, "Candidate parting directions k (§4.1)",
          "visibility", "K", "", "Directions", "App::PropertyInteger", "Segmentation",
          panel=("Candidate directions", 6, 10000), segment=True),
    Param("max_pieces", "--max-pieces", "int", 3, "Upper bound T on the number of mold "
          "pieces", "segmentation", "T", "", "MaxPieces", "App::PropertyInteger",
          "Segmentation", panel=("Max pieces", 2, 8), segment=True),
    Param("lam", "--smoothing", "float", 0.1, "Smoothing weight lambda of the segmentation "
          "(§4.1)", "segmentation", "LAMBDA", "", "Lambda", "App::PropertyFloat",
          "Segmentation", segment=True),
    Param("fixed_directions", "--fixed-direction", "vector", (), "A direction that must be "
          "one of the pieces' (repeatable)", "segmentation", "X,Y,Z", "", "FixedDirections",
          "App::PropertyVectorList", "Segmentation", panel=("Fixed direction", None, None),
          batch=False, segment=True),
    Param("forbidden_cones", "--forbid-cone", "cone", (), "Forbid the directions within DEG "
          "of X,Y,Z (repeatable)", "segmentation", "X,Y,Z:DEG", "", "ForbiddenCones",
          "App::PropertyStringList", "Segmentation", panel=("Forbidden cone", None, None),
          batch=False, segment=True),
    Param("max_occluded_area", "--max-occluded-area", "float", None, "Largest area of a "
          "piece that is not directly visible from its direction (none: no bound)",
          "segmentation", "MM2", "mm^2", "MaxOccludedArea", "App::PropertyFloat",
          "Segmentation", 0.0, batch=False, segment=True),
    Param("clearance_mm", "--clearance", "float", 10.0, "Distance from the model to the mold "
          "box wall", "parting", "MM", "mm", "Clearance", "App::PropertyLength", "Mold",
          panel=("Clearance", 1.0, 200.0)),
    Param("vent_diameter_mm", "--vent-diameter", "float", 3.0, "Diameter of the air vents",
          "parting", "MM", "mm", "VentDiameter", "App::PropertyLength", "Mold"),
    Param("spout_diameter_mm", "--spout-diameter", "float", 8.0, "Diameter of the pour spout",
          "parting", "MM", "mm", "SpoutDiameter", "App::PropertyLength", "Mold"),
    Param("blade_mm", "--membrane-blade", "float", 0.6, "Thickness of the blades that cut the "
          "topological membranes of a model with tunnels (genus > 0); they taper to 0.2 mm "
          "where they meet the model", "parting", "MM", "mm", "MembraneBlade",
          "App::PropertyLength", "Mold"),
    Param("grid_cells", "--grid-cells", "int", 110, "Cells on the mold box's longest side "
          "for the parting field", "parting", "N", "", "GridCells", "App::PropertyInteger",
          "Mold"),
    Param("shrinkage", "--shrinkage", "real", None, "The resin's linear shrinkage in percent: "
          "the cavity is scaled by 1/(1 - s) so the cast comes out at the model's size "
          "(none: the resin preset's, else 0)", "prepare", "PCT", "%", "Shrinkage",
          "App::PropertyFloat", "Materials", 0.0),
    Param("silicone", "--silicone", "name", None, "Mold silicone preset for the masses "
          "(Resources/materials.json; none: platinum-1to1)", "export", "NAME", "", "Silicone",
          "App::PropertyString", "Materials", "platinum-1to1"),
    Param("resin", "--resin", "name", None, "Casting resin preset: its density and "
          "shrinkage", "export", "NAME", "", "Resin", "App::PropertyString", "Materials", ""),
    Param("painted", "--paint", "file", None, "JSON of faces assigned to pieces: "
          "[{\"direction\": [x,y,z], \"points\": [[x,y,z], ...], \"radius\": mm}] in mm (Paint "
          "piece writes it)", "segmentation", "FILE", "", "Painted", "App::PropertyString",
          "Segmentation", "", batch=False, segment=True),
    Param("device", "--device", "name", None, "OpenCL device: 'gpu', 'cpu' or part of its "
          "name (none: the first GPU, else the CPU)", "visibility", "NAME", segment=True),
    Param("step_tolerance_mm", "--step-tolerance", "real", 0.05, "Each metamold's STEP is "
          "simplified within this distance of the exact body so CAD programs open it "
          "quickly (the STL keeps every triangle); 0: every triangle", "export", "MM", "mm",
          "StepTolerance", "App::PropertyLength", "Export"),
    Param("bed", "--bed", "bed", None, "Printer build volume X,Y,Z in mm: metamolds and walls "
          "that do not fit are turned, else split with dowel holes, into OUTDIR/print/",
          "export", "X,Y,Z", "mm"),
)

BY_NAME = {p.name: p for p in PARAMS}
#: the parameters of `metamold fields` (the stages up to visibility, as `segment` has them)
FIELDS = tuple(p.name for p in PARAMS if p.segment and p.stage in ("prepare", "visibility"))
BY_PROP = {p.prop: p for p in PARAMS if p.prop}


def downstream(stage):
    """``stage`` and every stage that reads it, directly or not, in run order."""
    out = {stage}
    for s, parents in STAGE_PARENTS.items():     # dict order is run order
        if any(q in out for q in parents):
            out.add(s)
    return [s for s in STAGE_PARENTS if s in out]


def stale_stages(changed_props):
    """The stages a change of these MoldProject properties makes stale, in run order.
    ``SourceMesh`` (the model itself) makes every stage stale."""
    stale = set()
    for prop in changed_props:
        if prop == "SourceMesh":
            stale.update(STAGE_PARENTS)
        elif prop in BY_PROP:
            stale.update(downstream(BY_PROP[prop].stage))
    return [s for s in STAGE_PARENTS if s in stale]


def property_doc(p):
    """The MoldProject property's description: the help, with the unit where the property
    type does not carry it (a Length does)."""
    unit = f" ({p.unit})" if p.unit and p.prop_type != "App::PropertyLength" else ""
    return p.help + unit


def property_value(p):
    """The MoldProject property's default for a parameter."""
    if p.prop_default is not None:
        return p.prop_default
    return list(p.default) if isinstance(p.default, tuple) else p.default


def cli_arguments(values):
    """``metamold design`` options for {name: value} (engine units, as DesignParams holds
    them, except ``shrinkage`` in percent and ``painted`` as a file path); values equal to
    the default, None or empty are left out. NAME=VALUE form, so that "-0.5,..." never reads
    as an option."""
    args = []
    for p in PARAMS:
        if p.name not in values:
            continue
        v = values[p.name]
        if v is None or (p.kind in ("vector", "cone") and not v) or v == p.default:
            continue
        if p.kind == "flag":
            if v:
                args.append(p.flag)
        elif p.kind == "vector":
            args += [f"{p.flag}={float(d[0])!r},{float(d[1])!r},{float(d[2])!r}" for d in v]
        elif p.kind == "cone":
            args += [f"{p.flag}={c}" if isinstance(c, str) else
                     f"{p.flag}={c[0][0]:g},{c[0][1]:g},{c[0][2]:g}:{c[1]:g}" for c in v]
        elif p.kind == "bed":
            args.append(f"{p.flag}={','.join(f'{float(x):g}' for x in v)}")
        elif p.kind == "int":
            args.append(f"{p.flag}={int(v)}")
        elif p.kind in ("float", "real"):
            args.append(f"{p.flag}={float(v)!r}")
        elif v != "":
            args.append(f"{p.flag}={v}")
    return args
