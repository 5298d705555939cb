"""The project file: pydantic models of every section. Units are millimetres throughout.

The JSON Schema of :class:`Project` (``occa-build schema``) is the user reference: every field
has a default and a description. Loading with located errors lives in :mod:`occa_build.load`.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import (AfterValidator, BaseModel, ConfigDict, Discriminator, Field, Tag, ValidationInfo,
                      model_validator)

def _inside_project(value: str, info: ValidationInfo) -> str:
    """Paths are relative to the project file and stay in its folder unless the user allows more.

    The check is on the path as written (no '..' out, not absolute); links inside the folder are
    the user's own arrangement and are followed."""
    ctx = info.context or {}
    folder = ctx.get("folder")
    if folder is None or ctx.get("allow_outside"):
        return value
    root = Path(os.path.abspath(folder))
    target = Path(os.path.normpath(root / value))
    if Path(value).is_absolute() or not target.is_relative_to(root):
        raise ValueError(
            f"{value!r} is outside the project folder {root}; move it there or pass --allow-outside"
        )
    return value


ProjectPath = Annotated[str, Field(min_length=1), AfterValidator(_inside_project)]

PositiveMM = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegMM = Annotated[float, Field(ge=0, allow_inf_nan=False)]


class Section(BaseModel):
    """A table of the project file: unknown keys are errors, values are immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class ProjectInfo(Section):
    name: str = Field(
        "project",
        min_length=1,
        max_length=100,
        description="Project name; names the build folder (build/<name>/) and appears in the guide. "
        "Defaults to the project file's name without '.toml'.",
    )
    title: str = Field("", max_length=200, description="Title printed on the guide cover.")
    author: str = Field("", max_length=200, description="Designer or lab, printed on the guide cover.")


class Ring(Section):
    """One boundary ring (as `occa-build capture` writes it)."""

    centre: tuple[float, float, float] = Field(..., description="Ring centre [x, y, z], mm.")
    normal: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description="Ring axis direction.")
    radius: PositiveMM = Field(..., description="Ring radius, mm.")


class Catenoid(Section):
    """Two coaxial rings joined by a film; the classic minimal surface with an analytic answer."""

    kind: Literal["catenoid"] = Field("catenoid", description="Two coaxial rings.")
    radius: PositiveMM = Field(300.0, description="Ring radius R, mm.")
    separation: PositiveMM = Field(
        300.0, description="Distance h between the ring planes, mm. A film exists only for h/R < 1.3255."
    )
    around: int = Field(32, ge=3, le=100_000, description="Quads around the axis (ring direction).")
    along: int = Field(8, ge=1, le=100_000, description="Quads from ring to ring.")
    rings: list[Ring] = Field(
        default_factory=list, max_length=64,
        description="Two or more coaxial rings given exactly (e.g. pasted from `occa-build capture`); "
        "they replace radius and separation.",
    )
    rings_from: list[ProjectPath] = Field(
        default_factory=list, max_length=64,
        description="Photos of the ring rig (with the [capture] board in view); the rings measured in them "
        "replace radius and separation. Nominal rings go in [[capture.rings]].",
    )

    def base_faces(self) -> int:
        return self.around * self.along


class PolyhedronNode(Section):
    """A polyhedron's faces scaled down and open, each joined by quads to a small central copy."""

    size: PositiveMM = Field(1000.0, description="Size of the polyhedron, mm (see each kind).")
    outer_scale: float = Field(0.6, gt=0, lt=1, description="Scale of the open outer faces (the fixed boundary).")
    inner_scale: float = Field(0.25, gt=0, lt=1, description="Scale of the central polyhedron.")
    boundary: Literal["polygon", "circle"] = Field(
        "polygon", description="Fixed boundary: the scaled faces' polygons or their circumcircles."
    )


class FourLegNode(PolyhedronNode):
    """The paper's Figure 2: a tetrahedron's faces joined to a central tetrahedron by 3 quads each."""

    kind: Literal["four-leg-node"] = Field("four-leg-node", description="Tetrahedral node.")
    size: PositiveMM = Field(1000.0, description="Circumradius of the tetrahedron, mm.")

    def base_faces(self) -> int:
        return 12


class SixLegNode(PolyhedronNode):
    """The Schwarz P unit: a cube's faces joined to a central cube by 4 quads each."""

    kind: Literal["six-leg-node"] = Field("six-leg-node", description="Cubic node (Schwarz P).")
    size: PositiveMM = Field(1000.0, description="Edge length of the cube, mm.")
    inner_scale: float = Field(0.3, gt=0, lt=1, description="Scale of the central cube.")
    boundary: Literal["polygon", "circle"] = Field("circle", description="Fixed boundary shape.")

    def base_faces(self) -> int:
        return 24


class Tubes(Section):
    """Quad tubes along the branches of a line network."""

    radius: PositiveMM = Field(450.0, description="Tube radius, mm.")
    sides: int = Field(8, ge=4, le=512, multiple_of=2, description="Quads around each tube (even).")
    segments: int = Field(4, ge=1, le=512, description="Quads along each branch.")


class PipeNetwork(Tubes):
    """A line graph made into tubes: open branch ends are fixed rings, junctions add no faces."""

    kind: Literal["pipe-network"] = Field("pipe-network", description="Your own line network.")
    hoops: bool = Field(
        False, description="Hold the middle ring of every branch between two junctions (a structural hoop): "
        "such a tube has no boundary of its own and pinches when it is long for its radius.",
    )
    nodes: list[tuple[float, float, float]] = Field(
        default_factory=lambda: [(0.0, 0.0, 0.0), (1000.0, 0.0, 0.0), (-1000.0, 0.0, 0.0),
                                 (0.0, 1000.0, 0.0), (0.0, -1000.0, 0.0)],
        min_length=2, max_length=10_000, description="Node positions [x, y, z], mm.",
    )
    branches: list[tuple[int, int]] = Field(
        default_factory=lambda: [(0, 1), (0, 2), (0, 3), (0, 4)],
        min_length=1, max_length=20_000, description="Branches as pairs of node indices (0-based).",
    )

    def base_faces(self) -> int:
        return len(self.branches) * self.sides * self.segments

    @model_validator(mode="after")
    def _indices(self) -> "PipeNetwork":
        for i, (a, b) in enumerate(self.branches):
            if not (0 <= a < len(self.nodes) and 0 <= b < len(self.nodes)) or a == b:
                raise ValueError(f"branches: branch {i} = [{a}, {b}] must join two different nodes "
                                 f"among 0..{len(self.nodes) - 1}")
        return self


class Occa(Tubes):
    """The Occa installation (section 5.3): a closed pentagonal ring of four-legged nodes."""

    kind: Literal["occa"] = Field("occa", description="The paper's installation, as a pipe network.")
    radius: PositiveMM = Field(450.0, description="Tube radius, mm.")
    side: PositiveMM = Field(1100.0, description="Length of the pentagon's ring branches, mm.")
    leg: PositiveMM = Field(550.0, description="Length of the vertical legs and end branches, mm.")
    hoops: bool = Field(
        True, description="Hold the middle ring of the seven branches between two nodes (the ring branches "
        "and the links to the end nodes): without them no film of these proportions exists.",
    )

    def base_faces(self) -> int:
        return 21 * self.sides * self.segments


CellCount = Annotated[int, Field(ge=1, le=64)]


class Gyroid(Tubes):
    """A gyroid patch: tubes on one labyrinth (the srs net) of a box of cubic cells."""

    kind: Literal["gyroid"] = Field("gyroid", description="Triply periodic gyroid labyrinth, as a pipe network.")
    cell: PositiveMM = Field(1200.0, description="Edge of one cubic cell (the gyroid's period), mm.")
    cells: tuple[CellCount, CellCount, CellCount] = Field(
        (1, 1, 1), description="Cells along x, y and z; branches leaving the box end as open rings on its faces.",
    )
    radius: PositiveMM = Field(
        220.0, description="Tube radius, mm; about 0.18 cell fills half the cell, as the gyroid's labyrinths do.",
    )
    hoops: bool = Field(
        True, description="Hold the middle ring of every branch between two nodes: without them those tubes "
        "(about 1.9 radii long, no boundary of their own) pinch.",
    )

    @model_validator(mode="after")
    def _fits(self) -> "Gyroid":
        if self.radius >= 0.3 * self.cell:
            raise ValueError(f"radius {self.radius:g} must be below 0.3 x cell ({0.3 * self.cell:g}): "
                             "the tubes would overlap at the junctions")
        return self

    def base_faces(self) -> int:
        from occa_build.geometry.topologies import srs_counts

        full, stubs = srs_counts(self.cells)
        return self.sides * (full * self.segments + stubs * max(self.segments // 2, 1))


class MeshFile(Section):
    """Your own quad mesh (OBJ, e.g. exported from Rhino); naked edges are the fixed boundary."""

    kind: Literal["mesh"] = Field("mesh", description="A quad mesh from a file.")
    path: ProjectPath = Field("mesh.obj", description="OBJ file with quad faces, relative to the project file.")
    max_bytes: int = Field(200_000_000, ge=1, description="Largest OBJ file read, bytes.")

    def base_faces(self) -> int:
        return 0


def _kind(value: Any) -> str:
    """The topology kind; 'catenoid' when the table does not say."""
    return value.get("kind", "catenoid") if isinstance(value, dict) else getattr(value, "kind", "")


Topology = Annotated[
    Annotated[Catenoid, Tag("catenoid")]
    | Annotated[FourLegNode, Tag("four-leg-node")]
    | Annotated[SixLegNode, Tag("six-leg-node")]
    | Annotated[PipeNetwork, Tag("pipe-network")]
    | Annotated[Occa, Tag("occa")]
    | Annotated[Gyroid, Tag("gyroid")]
    | Annotated[MeshFile, Tag("mesh")],
    Discriminator(_kind),
]


class Subdivision(Section):
    steps: list[Literal["catmull-clark", "refine-strips"]] = Field(
        default_factory=list,
        max_length=8,
        description="Subdivision steps in order: 'catmull-clark' splits each quad in four (boundary "
        "creased, rings kept exact), 'refine-strips' splits each quad in two along the strips.",
    )


class Relax(Section):
    method: Literal["minimal", "springs", "none"] = Field(
        "minimal",
        description="'minimal': true area minimisation with the boundary fixed; 'springs': zero-length "
        "springs as in Kangaroo (not minimal except on conformal grids); 'none': keep the base mesh.",
    )
    tolerance: PositiveMM = Field(
        1e-6, description="Stop when the scale-free mean-curvature residual max |H|·L falls below this."
    )
    max_iterations: int = Field(400, ge=1, le=100_000, description="Upper bound on solver iterations.")
    tangential: NonNegMM = Field(
        0.5, description="Weight of tangential regularisation that keeps quads fair for strips (0 = none)."
    )
    start: Literal["input", "springs"] = Field(
        "input",
        description="Where 'minimal' starts: the subdivided mesh as it is, or its zero-length-spring "
        "equilibrium (evenly spread quads; helps networks whose junctions would otherwise drag the quads).",
    )


class Strips(Section):
    inner: Literal["rings", "edges-0-2", "edges-1-3"] = Field(
        "rings",
        description="Which strip family is the inner (black) layer: 'rings' = the strips that close "
        "around branches; or the family crossing edges 0/2 or 1/3 of each face.",
    )
    gap: NonNegMM = Field(2.0, description="Gap between neighbouring strips of one colour, mm.")
    allow_discontinuous: bool = Field(
        False, description="Accept odd-valence vertices (strips break there) instead of stopping."
    )
    tab_quads: int = Field(
        1, ge=1, le=8, description="Length of closure tabs and splice overlaps, in quads of the strip."
    )
    splice_cost: float | None = Field(
        None, gt=0, le=1,
        description="What one more splice is worth, as a fraction of the cutter's bay area. A strip that "
        "does not fit the bay is cut into the fewest pieces by default; with this, into the pieces whose "
        "minimum rectangles plus this much per piece have the least total area, which may be more pieces "
        "(more splices and rivets, fewer sheets: on Occa 0.15 gives 408 parts instead of 382, 64 sheets "
        "instead of 68).",
    )


class Material(Section):
    name: str = Field(
        "PVC",
        description="Catalogue name (PVC, PP, PETG, plywood, ...) or your own name with density given.",
    )
    thickness: PositiveMM = Field(3.0, description="Sheet thickness t, mm; layers sit at ±t/2.")
    density: float | None = Field(
        None, gt=0, description="Density in kg/m³; taken from the catalogue when omitted."
    )
    inner_colour: str = Field("black", description="Colour of the inner strips' sheets.")
    outer_colour: str = Field("white", description="Colour of the outer strips' sheets.")


class Cutter(Section):
    kind: Literal["laser", "knife", "router"] = Field(
        "knife",
        description="'laser' (kerf), 'knife' (digital drag/oscillating knife, no kerf) or 'router' "
        "(tool radius in inner corners, small holes as drill points).",
    )
    kerf: NonNegMM = Field(0.0, description="Width of material the cut removes, mm (laser ≈ 0.15-0.3).")
    tool_diameter: PositiveMM = Field(3.0, description="Router bit diameter, mm.")
    min_hole: PositiveMM = Field(2.0, description="Smallest hole the cutter can make, mm.")
    cut_speed: PositiveMM = Field(50.0, description="Cutting speed, mm/s (for machine-time estimates).")
    engrave_speed: PositiveMM = Field(150.0, description="Engraving/scoring speed, mm/s.")
    bay: tuple[PositiveMM, PositiveMM] = Field(
        (980.0, 1580.0),
        description="Largest part the cutter makes, mm, in any orientation: longer strips are spliced to fit. "
        "Default: the sheet's usable area (sheet less margins). Give it to keep the parts, and their splices, "
        "when you change the sheet: then only nesting and what follows re-run.",
    )
    fume_extraction_rated: bool = Field(
        False,
        description="Set true only if your laser has fume extraction rated for chlorinated plastics; "
        "otherwise PVC on a laser is refused.",
    )


class Sheet(Section):
    width: PositiveMM = Field(1000.0, description="Sheet width, mm.")
    height: PositiveMM = Field(1600.0, description="Sheet height, mm.")
    margin: NonNegMM = Field(10.0, description="Border left free around the sheet edge, mm.")
    spacing: NonNegMM = Field(5.0, description="Minimum distance between parts, mm (kerf is added).")
    rotation: Literal["free", "steps", "locked"] = Field(
        "steps",
        description="Part rotations allowed when nesting: any angle, multiples of rotation_step, or "
        "only 0/180 degrees (grain). Parts are never mirrored.",
    )
    rotation_step: float = Field(15.0, gt=0, le=180, description="Rotation step in degrees for 'steps'.")
    time_budget: float = Field(30.0, gt=0, le=3600, description="Seconds the nester may spend.")
    compaction: float = Field(
        0.0, ge=0, le=3600,
        description="Seconds more for sparrow to empty the emptiest sheets, by laying out other sheets afresh "
        "with their parts (or with a part in a smaller one's place): fewer sheets for more time (0 = off). "
        "Like time_budget, a deterministic budget; it tops each colour up to the same whole budget "
        "(its time share plus compaction), as the colours are nested side by side.",
    )


class Rivets(Section):
    diameter: PositiveMM = Field(4.1, description="Rivet hole diameter, mm.")
    edge_clearance: NonNegMM = Field(
        3.0, description="Minimum material between a hole's edge and the strip edge, mm."
    )
    spares: float = Field(0.1, ge=0, le=5, description="Extra rivets to order, as a fraction of the total.")
    lap_rivets: int = Field(
        2, ge=2, le=8, multiple_of=2, description="Rivets per overlapped quad of a closure tab or splice (even)."
    )


class Tags(Section):
    inner_prefix: str = Field("B", pattern=r"^[A-Za-z]{1,3}$", description="Tag prefix of inner strips.")
    outer_prefix: str = Field("W", pattern=r"^[A-Za-z]{1,3}$", description="Tag prefix of outer strips.")
    text_height: PositiveMM = Field(6.0, description="Engraved tag text height, mm.")
    engrave: bool = Field(True, description="Engrave tags and hole numbers on the parts.")
    label_height: NonNegMM = Field(
        0.0, description="Height of the hole numbers, mm (0: half the tag height, at least 2.5)."
    )
    margin: NonNegMM = Field(1.0, description="Clearance between engraving and edges or holes, mm.")


class Assembly(Section):
    groups: int = Field(4, ge=1, le=100, description="Pre-assembly groups (built in the lab, joined on site).")
    hanging_points: int = Field(4, ge=1, le=64, description="Suspension points to propose.")
    box: tuple[PositiveMM, PositiveMM, PositiveMM] = Field(
        (2000.0, 1200.0, 1000.0), description="Transport box length, width, height, mm."
    )
    paper: Literal["A4", "A3"] = Field("A4", description="Paper size of the printed guide.")


class Outputs(Section):
    model: bool = Field(True, description="Write model/surface.obj and model/surface.glb.")
    cut_formats: list[Literal["dxf", "svg", "png"]] = Field(
        default_factory=lambda: ["dxf", "svg", "png"], description="Cut-file formats per sheet."
    )
    guide_formats: list[Literal["html", "pdf"]] = Field(
        default_factory=lambda: ["html", "pdf"], description="Assembly guide formats."
    )


class Board(Section):
    squares_x: int = Field(7, ge=3, le=50, description="ChArUco squares along x.")
    squares_y: int = Field(5, ge=3, le=50, description="ChArUco squares along y.")
    square: PositiveMM = Field(36.0, description="Square side, mm (measure the print).")
    marker: PositiveMM = Field(27.0, description="Marker side, mm.")
    dictionary: str = Field("DICT_5X5_100", description="ArUco dictionary name.")

    @model_validator(mode="after")
    def _marker_fits(self) -> "Board":
        if self.marker >= self.square:
            raise ValueError("marker: must be smaller than square")
        return self


class NominalRing(Section):
    """Where a ring roughly is, in the board frame (origin at the chessboard's bottom-left corner,
    x along squares_x, y along squares_y, z up), so the photo search knows where to look."""

    radius: PositiveMM = Field(..., description="Approximate ring radius, mm (a prior, not the answer).")
    centre: tuple[float, float, float] = Field(..., description="Approximate centre [x, y, z], mm, board frame.")
    normal: tuple[float, float, float] = Field((0.0, 0.0, 1.0), description="Ring axis direction.")
    plane_known: bool = Field(
        False, description="The ring's plane is exact (e.g. it rests on spacers of known height); otherwise "
        "its height is measured (needs a coaxial ring with a known plane, or two photos).",
    )
    wire: PositiveMM = Field(1.6, description="Wire diameter, mm.")


class Capture(Section):
    board: Board = Field(default_factory=Board, description="The ChArUco board lying in the photos.")
    calibration: ProjectPath | None = Field(
        None, description="Saved camera calibration (JSON), relative to the project file; without it the "
        "focal length is estimated from the board in the photos.",
    )
    rings: list[NominalRing] = Field(default_factory=list, max_length=16,
                                     description="The rings to look for, roughly where they are.")
    check_film: bool = Field(True, description="Measure the film's neck where a photo shows it from the side.")


class SweepVariant(Section):
    name: str = Field(..., min_length=1, max_length=64, description="Variant name (a folder name).")
    set: dict[str, Any] = Field(
        default_factory=dict, description="Values to change, by dotted key: {\"sheet.width\" = 1200}."
    )


class Sweep(Section):
    """Design variants built together by `occa-build sweep`; shared tasks run once."""

    mode: Literal["grid", "list"] = Field(
        "grid", description="'grid': every combination of `parameters`; 'list': the `variants` given."
    )
    parameters: dict[str, list[Any]] = Field(
        default_factory=dict,
        description="Dotted key -> values, e.g. \"topology.radius\" = [400, 450, 500] (grid mode).",
    )
    variants: list[SweepVariant] = Field(default_factory=list, description="Named variants (list mode).")


class Limits(Section):
    max_faces: int = Field(
        2_000_000, ge=1, le=50_000_000, description="Largest quad count any stage may create."
    )
    max_image_pixels: int = Field(
        60_000_000, ge=1, le=1_000_000_000, description="Largest photo (width × height) capture decodes."
    )
    max_variants: int = Field(64, ge=1, le=10_000, description="Largest number of sweep variants.")


class Project(Section):
    """An occa-build project file."""

    model_config = ConfigDict(extra="forbid", frozen=True, title="occa-build project")

    project: ProjectInfo = Field(default_factory=ProjectInfo, description="Name and credits.")
    topology: Topology = Field(default_factory=Catenoid, description="The base quad mesh to start from.")
    subdivision: Subdivision = Field(default_factory=Subdivision, description="How the base mesh is refined.")
    relax: Relax = Field(default_factory=Relax, description="Form-finding.")
    strips: Strips = Field(default_factory=Strips, description="U/V strips and their layers.")
    material: Material = Field(default_factory=Material, description="Sheet material.")
    cutter: Cutter = Field(default_factory=Cutter, description="The cutting machine.")
    sheet: Sheet = Field(default_factory=Sheet, description="Sheets and nesting.")
    rivets: Rivets = Field(default_factory=Rivets, description="Rivet holes.")
    tags: Tags = Field(default_factory=Tags, description="Part labels.")
    assembly: Assembly = Field(default_factory=Assembly, description="Groups, order, suspension, guide.")
    outputs: Outputs = Field(default_factory=Outputs, description="Which files the build writes.")
    capture: Capture = Field(default_factory=Capture, description="Boundary rings from photos.")
    limits: Limits = Field(default_factory=Limits, description="Budgets checked before allocation.")
    sweep: Sweep = Field(default_factory=Sweep, description="Design variants for `occa-build sweep`.")

    @model_validator(mode="after")
    def _exact_rings(self) -> "Project":
        rings = getattr(self.topology, "rings", None)
        if rings and len(rings) < 2:
            raise ValueError("topology.rings: a film needs at least two rings")
        if rings and getattr(self.topology, "rings_from", None):
            raise ValueError("topology.rings_from: give either measured photos or exact rings, not both")
        return self

    @model_validator(mode="after")
    def _capture_rings(self) -> "Project":
        if getattr(self.topology, "rings_from", None) and len(self.capture.rings) < 2:
            raise ValueError("capture.rings: topology.rings_from needs at least two [[capture.rings]] "
                             "(approximate radius and centre of each ring in the board frame)")
        return self

    @model_validator(mode="before")
    @classmethod
    def _default_bay(cls, data: Any) -> Any:
        """``cutter.bay`` not given: the sheet's usable area (when the sheet values are usable numbers)."""
        if not isinstance(data, dict) or not isinstance(data.get("cutter", {}), dict):
            return data
        cutter, sheet = data.get("cutter", {}), data.get("sheet", {})
        if "bay" in cutter or not isinstance(sheet, dict):
            return data
        try:
            w, h, m = (float(sheet.get(k, Sheet.model_fields[k].default)) for k in ("width", "height", "margin"))
        except (TypeError, ValueError):
            return data
        if not (math.isfinite(w) and math.isfinite(h) and math.isfinite(m)) or min(w, h) - 2 * m <= 0 or m < 0:
            return data
        return {**data, "cutter": {**cutter, "bay": [w - 2 * m, h - 2 * m]}}

    @model_validator(mode="after")
    def _bay_on_sheet(self) -> "Project":
        s = self.sheet
        usable = sorted((s.width - 2 * s.margin, s.height - 2 * s.margin))
        bay = sorted(self.cutter.bay)
        if bay[0] > usable[0] + 1e-9 or bay[1] > usable[1] + 1e-9:
            raise ValueError(
                f"cutter.bay: {self.cutter.bay[0]:g} x {self.cutter.bay[1]:g} mm parts would not fit the sheet's "
                f"usable {usable[0]:g} x {usable[1]:g} mm (sheet.width/height less 2 x sheet.margin); set "
                "cutter.bay to at most that")
        return self

    @model_validator(mode="after")
    def _material_on_cutter(self) -> "Project":
        """The material exists and the cutter may cut it (no PVC on a laser without rated fume extraction),
        checked before anything is built."""
        from occa_build.fabrication.materials import Cutter as Machine
        from occa_build.fabrication.materials import LaserSafetyError, MaterialError, check_safety, find_material

        m, c = self.material, self.cutter
        try:
            material = find_material(m.name, density=m.density, thickness=m.thickness)
        except MaterialError as exc:
            raise ValueError(f"material.name: {exc}") from None
        try:
            check_safety(material, Machine(kind=c.kind, kerf=c.kerf, fume_extraction_rated=c.fume_extraction_rated))
        except LaserSafetyError as exc:
            raise ValueError(f"cutter.kind: {exc}") from None
        return self

    @model_validator(mode="after")
    def _budgets(self) -> "Project":
        base = self.topology.base_faces()
        if base > self.limits.max_faces:
            raise ValueError(
                f"topology: makes {base:,} quads, over limits.max_faces = {self.limits.max_faces:,}"
            )
        faces = base
        for step in self.subdivision.steps:
            faces *= 4 if step == "catmull-clark" else 2
        if faces > self.limits.max_faces:
            raise ValueError(
                f"subdivision.steps: would make {faces:,} quads, over limits.max_faces = "
                f"{self.limits.max_faces:,}; remove a step or raise the limit"
            )
        return self
