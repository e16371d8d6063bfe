<?xml version="1.0" encoding="utf-8"?>
<!DOCTYPE TS>
<TS version="2.1">
<context>
    <name>App::Property</name>
    <message>
        <source>How far the metamolds move off the model (mm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Per member of Group: the unit direction it moves along</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Per member of Group: its move along its direction, in units of Distance</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Per member of Group: the unit sideways move of a wall (zero for others)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Index of the silicone piece</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Extraction direction of the piece</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Vents, spout, dams and keys</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The engine's metamold body before features</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Cache: the base body with its sealing dams, as a solid</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Cache key: the sealing dams BaseShape was built with</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Cache: BaseShape as a mesh, which the vents, spout and keys are applied to</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The printable side walls of this metamold (Fig. 13), a compound of solids</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Number of each wall in Walls (wall_&lt;n&gt;.stl of the engine)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The side walls without holes for pipes (as Walls; empty: the engine made no holes); the walls as printed have a hole round each pipe of the document as it is now (wall_solids)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The printed pipes that stand on this metamold's pegs (Vents with a PipeDiameter), a compound of solids in the order of Features</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add to or subtract from the metamold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The feature as the engine made it (JSON; empty: added by the user)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Where the channel starts on the model</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Channel direction (the resin pour direction)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Channel diameter</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Length from Position to the channel end</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>How far the rod reaches back into the metamold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The channel's diameter in a printed pipe that stands on this rod as its peg (0: no pipe, the rod is the channel)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>From Position along Axis to the pipe's outer end, past the mold box</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Centre on the parting surface</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Sphere diameter</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Centre line on the parting surface</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Tube diameter of the dam</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The path is a loop (off: a run between two pieces, capped at its ends)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The Metamold that is split</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Normal of each cut plane</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Offset (mm) of each cut plane along its normal</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Dowel hole centres, in cut order</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>How many Dowels each cut has</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The mold box's axes: the parts are box-aligned in this frame on the bed</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Printed dowel diameter</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Hole depth on each side of a cut</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Hole diameter minus dowel's</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>-1: split the Source metamold; n &gt;= 0: split its side wall number n</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>segmentation.ply: the segmented surface with a label per face</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Piece index of each face</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Extraction direction of each piece</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Number of pieces</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The silicone pieces, one after another (decimated; for the exploded view)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Faces of each piece in SiliconePieces, in piece order</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Silicone volume of each piece (mm3, full resolution)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Scale the model so that its longest side is this long (none: the file's units are mm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Segmentation resolution in triangles</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Keep only the largest body of a file with several</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Candidate parting directions k (§4.1)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Upper bound T on the number of mold pieces</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Smoothing weight lambda of the segmentation (§4.1)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>A direction that must be one of the pieces' (repeatable)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Forbid the directions within DEG of X,Y,Z (repeatable)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Largest area of a piece that is not directly visible from its direction (none: no bound) (mm^2)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Distance from the model to the mold box wall</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Diameter of the air vents</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Diameter of the pour spout</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Thickness of the blades that cut the topological membranes of a model with tunnels (genus &gt; 0); they taper to 0.2 mm where they meet the model</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Cells on the mold box's longest side for the parting field</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The resin's linear shrinkage in percent: the cavity is scaled by 1/(1 - s) so the cast comes out at the model's size (none: the resin preset's, else 0) (%)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Mold silicone preset for the masses (Resources/materials.json; none: platinum-1to1)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Casting resin preset: its density and shrinkage</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>JSON of faces assigned to pieces: [{"direction": [x,y,z], "points": [[x,y,z], ...], "radius": mm}] in mm (Paint piece writes it)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Each metamold's STEP is simplified within this distance of the exact body so CAD programs open it quickly (the STL keeps every triangle); 0: every triangle</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>DesignPanel</name>
    <message>
        <source>Design mold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Model and results</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Model</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The mesh to cast: STL, OBJ, OFF or PLY</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Browse</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Output folder</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Where mold.FCStd, the STL and STEP files, the pictures and the casting sheet are written (a new folder, or an empty one). Empty: a temporary folder.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>a temporary folder</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Mold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Materials and printer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Silicone</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Resin</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Printer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Advanced</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Ready</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold</name>
    <message>
        <source>Cancel</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Metamold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Designing the mold...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Sets the grams of parts A and B on the casting sheet (Resources/materials.json)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Its density gives the grams of resin, its shrinkage scales the cavity</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>none (no bed check)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Metamolds and walls larger than its build volume are turned or split with dowel holes (OUTDIR/print); your own printer's bed is set in Edit &gt; Preferences &gt; Metamold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Model to mold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Output folder</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Done</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>none</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Choose a mesh file first.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The output folder is not empty; choose a new or an empty folder.</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Stopped</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>My printer ({0})</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>The Python of the engine's environment; empty: this workbench's .venv, which the button below creates</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Engine Python</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Create the engine's environment</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Download the engine's packages from PyPI into this workbench's .venv (a few minutes; no administrator rights needed)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>first GPU, else CPU</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>OpenCL device</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>installing...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>{0} does not exist</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Directions</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Resolution (faces)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Max pieces</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Clearance (mm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Printer bed X (mm, 0: none)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Printer bed Y (mm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Printer bed Z (mm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Create the engine's environment again</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>the set-up failed</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>using {0}</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>{0} could not be started: install Python 3 (the Debian package python3-venv)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Recomputing {0} ({1} of {2})</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>A new piece pulled toward the viewer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Clear all painting</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Paint piece</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Faces go to</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Brush radius (mm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Show moldability</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Direction x,y,z (choose or type)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Piece {0} (pulled along {1:.2f}, {2:.2f}, {3:.2f})</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>toward the viewer</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>piece {0}</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Re-solving...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add vent</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add key</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add dam</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Adding the dam: a mesh boolean, then a new B-rep of each metamold it touches...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Adding the feature to each metamold it touches...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Export</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Format</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Export folder</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Writing {0}.{1} ({2} of {3})</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Exporting the metamolds to {0}...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Longest side</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Scale the model so that its longest side is this long (none: the file's units are mm)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Segmentation resolution in triangles</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Candidate directions</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Candidate parting directions k (§4.1)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Upper bound T on the number of mold pieces</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Fixed direction</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>A direction that must be one of the pieces' (repeatable)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Forbidden cone</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Forbid the directions within DEG of X,Y,Z (repeatable)</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Clearance</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Distance from the model to the mold box wall</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_AddDam</name>
    <message>
        <source>Add dam</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add a sealing dam along the loop through the points picked (Ctrl+click, in order, 3 or more) on a metamold's parting face: a ridge there and the groove on the metamold it meets</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_AddKey</name>
    <message>
        <source>Add key</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add a registration key at the point picked on a metamold's parting surface</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_AddVent</name>
    <message>
        <source>Add vent</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Add an air vent at the point picked on a metamold, along the resin pour direction through every piece it crosses; where it leaves the mold across a piece's pull it is a peg with a printed pipe</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_CastingSheet</name>
    <message>
        <source>Casting sheet</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>A page with the silicone and resin to weigh out, the pour order and the print list</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_Design</name>
    <message>
        <source>Design mold...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Segment a mesh into moldable pieces and build the silicone pieces and 3D-printed metamolds</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_ExplodedView</name>
    <message>
        <source>Exploded view</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Move the metamolds, walls and silicone pieces off the model along their directions (again: back together); its Distance property spreads them</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_Export</name>
    <message>
        <source>Export...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>One STEP, STL or 3MF file per printable part, in mm</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_Import</name>
    <message>
        <source>Import model...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Load an STL, OBJ, OFF or PLY mesh into the document; select it and Design mold uses it</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_PaintPiece</name>
    <message>
        <source>Paint piece...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Assign the faces around the points picked on the segmentation view (Ctrl+click for several) to a piece, or to a new piece pulled toward you; Re-solve keeps them there</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_Rebuild</name>
    <message>
        <source>Re-solve</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Run the engine again for the stages that a changed parameter made stale, and replace the mold</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_ShowMoldability</name>
    <message>
        <source>Show moldability...</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Colour the model by how moldable each part is from a direction you choose (default: the first piece's)</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Metamold_ShowSegmentation</name>
    <message>
        <source>Show segmentation</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Colour the model by mold piece and draw each piece's extraction direction</source>
        <translation type="unfinished"></translation>
    </message>
</context>
<context>
    <name>Workbench</name>
    <message>
        <source>Metamold</source>
        <translation type="unfinished"></translation>
    </message>
    <message>
        <source>Design silicone molds and 3D-printed metamolds for casting a model</source>
        <translation type="unfinished"></translation>
    </message>
</context>
</TS>
