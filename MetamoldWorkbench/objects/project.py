"""MoldProject and Segmentation: the design's inputs and the paper's labels (§4)."""
from MetamoldWorkbench.objects.base import BaseProxy


class MoldProject(BaseProxy):
    """The source mesh (embedded in the document) and the engine's parameters."""

    Type = "MoldProject"
    PROPERTIES = (
        ("App::PropertyFileIncluded", "SourceMesh", "Model", "The model mesh, embedded", None),
        ("App::PropertyLength", "Size", "Model", "Longest side in mm (0: file units are mm)", 0.0),
        ("App::PropertyInteger", "Directions", "Segmentation", "Candidate directions k", 650),
        ("App::PropertyInteger", "MaxPieces", "Segmentation", "Upper bound T on pieces", 3),
        ("App::PropertyInteger", "Faces", "Segmentation", "Segmentation resolution", 60000),
        ("App::PropertyFloat", "Lambda", "Segmentation", "Smoothing weight lambda", 0.1),
        ("App::PropertyLength", "Clearance", "Mold", "Model to box wall distance", 10.0),
        ("App::PropertyLength", "VentDiameter", "Mold", "Default air vent diameter", 3.0),
        ("App::PropertyLength", "SpoutDiameter", "Mold", "Default pour spout diameter", 8.0),
        ("App::PropertyStringList", "StageStatus", "Engine", "State of each engine stage", None),
        ("App::PropertyString", "Result", "Engine", "The engine's result.json", None),
    )

    def ensure_properties(self, obj):
        super().ensure_properties(obj)
        for name in ("StageStatus", "Result"):
            obj.setEditorMode(name, 1)


class Segmentation(BaseProxy):
    """Per-face piece labels of the segmentation mesh and each piece's direction (§4.1)."""

    Type = "Segmentation"
    PROPERTIES = (
        ("App::PropertyFileIncluded", "SegmentationMesh", "Segmentation",
         "segmentation.ply: the segmented surface with a label per face", None),
        ("App::PropertyIntegerList", "Labels", "Segmentation", "Piece index of each face", None),
        ("App::PropertyVectorList", "Directions", "Segmentation",
         "Extraction direction of each piece", None),
        ("App::PropertyInteger", "Pieces", "Segmentation", "Number of pieces", 0),
    )
