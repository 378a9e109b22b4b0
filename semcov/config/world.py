"""world.yaml: schema, reading and validation (the root of the configuration layer).

A world names a map source, an optional class table and capability profiles, the team, the planner
and output options. Relative paths inside it are relative to the world file. Every error a user can
make raises SemcovError naming the field and what was expected. Each section is validated once, here,
into the typed objects a `World` carries (`semcov.config.*`).

Reading a world runs nothing: `read_world` validates the document, `semcov.maps.sources.load_map` reads the map sources
that are data (inline, npy, mask, scene, movingai) and `build_world` checks the team and the mission
against the grid. A `map.image` source needs a segmenter, so it is resolved one layer up, by
`semcov.pipeline.load_world` (which is also `semcov.load_world`); `semcov.maps.sources.load_world` refuses it.

    name: flooded block
    seed: 0
    cell_size_m: 2.0
    map:                     # exactly one of inline | npy | mask | scene | image
      scene: {rows: 20, cols: 20, seed: 3}
    robots:
      - {name: spot, platform: quadruped, start: [0, 0], capabilities: ground}
      - {name: hawk, platform: uav, start: [19, 19], capabilities: [0, 1, 2, 6]}
    planner: {name: proposed, params: {}}
    output: {dir: out/flooded, figures: true}
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from semcov.config.loading import DEFAULT_LIMITS, Limits, abbreviate, check_file, check_image, load_yaml_file, shorten

from semcov.config.maps import MapSpec
from semcov.config.mission import FaultsSpec, SharingSpec, TruthSpec, check_mission
from semcov.config.motion import GeometrySpec, GroundingSpec, motion_limits
from semcov.config.operations import OperationsSpec, check_operations
from semcov.config.safety import SafetySpec
from semcov.config.validation import Bool, Channel, Float, Int, Seed, bounded_message, field_errors
from semcov.core.errors import SemcovError
from semcov.core.grid import DEFAULT_CELL_SIZE_M, SemanticGrid
from semcov.core.perception_report import PerceptionInfo
from semcov.core.taxonomy import DEFAULT_CLASSES, DEFAULT_PROFILES, TerrainClass, Taxonomy
from semcov.core.team import PLATFORMS, Robot, check_team


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ClassSpec(_Strict):
    id: Int = Field(ge=0, le=254)
    name: str = Field(min_length=1, max_length=200)
    description: str = Field(default="", max_length=10_000)
    color: tuple[Channel, Channel, Channel] = (128, 128, 128)


class RobotSpec(_Strict):
    name: str = Field(min_length=1, max_length=200)
    platform: Literal[PLATFORMS] = "other"  # type: ignore[valid-type]
    start: tuple[Int, Int]
    capabilities: str | list[Int]
    motion: dict[str, Any] = Field(default_factory=dict)


class PlannerSpec(_Strict):
    name: str = "proposed"
    params: dict[str, Any] = Field(default_factory=dict)  # checked against the planner's declared parameters


class OutputSpec(_Strict):
    dir: str | None = Field(default=None, min_length=1, max_length=4096, pattern=r"^[^\x00]*$")
    figures: Bool = True


class WorldSpec(_Strict):
    name: str = Field(default="world", max_length=1000)
    seed: Seed = 0
    cell_size_m: Float = Field(default=DEFAULT_CELL_SIZE_M, gt=0, le=10_000)
    map: MapSpec
    classes: list[ClassSpec] | None = Field(default=None, min_length=1, max_length=255)
    profiles: dict[str, list[Int]] = Field(default_factory=dict)
    robots: list[RobotSpec] = Field(min_length=1, max_length=100)
    planner: PlannerSpec = PlannerSpec()
    output: OutputSpec = OutputSpec()
    truth: TruthSpec | None = None
    sharing: SharingSpec = SharingSpec()
    faults: FaultsSpec | None = None
    safety: SafetySpec = SafetySpec()  # the closed loop's entry rule (semcov.config.safety)
    geometry: GeometrySpec = GeometrySpec()  # per-class 3D geometry of the grounding stage
    grounding: GroundingSpec = GroundingSpec()  # treatment of undecided verdicts
    operations: OperationsSpec = OperationsSpec()  # deconfliction and dropout (semcov.config.operations)


@dataclass(frozen=True)
class World:
    """A loaded, validated world.

    Attributes:
        name: world name.
        grid: the semantic map.
        taxonomy: class table and profiles in force.
        team: the robots, in world-file order (the order breaks distance ties).
        planner, planner_params: the planner to run and its parameters.
        seed: seed for every random process of a run.
        source: the world file, or None for a world built in code.
        spec: the raw world document (as parsed), for provenance in plan.json.
        mask: the pixel label mask the grid was aggregated from, if any.
        output_dir: where `semcov.run` writes by default, or None.
        figures: whether `semcov.run` draws figures.
        truth, sharing, faults: closed-loop mission sections (`semcov.config.mission`); truth None
            means the perceived map is the true world and no closed loop runs.
        safety: the closed loop's entry rule (`semcov.config.safety`).
        perception: for a map.image source, the segmenter, image size, segmentation seconds and,
            with a truth mask, cell-level agreement (`semcov.core.perception_report.PerceptionInfo`,
            built by `semcov.perception.source`); else None.
        geometry, grounding: the world's `geometry:` and `grounding:` sections (`semcov.config.motion`).
        operations: deconfliction and dropout (`semcov.config.operations`).
        Each robot's `motion:` is validated into `Robot.motion` (QuadrupedMotion, UAVMotion or None).
    """

    name: str
    grid: SemanticGrid
    taxonomy: Taxonomy
    team: tuple[Robot, ...]
    planner: str = "proposed"
    planner_params: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    source: Path | None = None
    spec: dict[str, Any] = field(default_factory=dict)
    mask: np.ndarray | None = None
    output_dir: Path | None = None
    figures: bool = True
    truth: TruthSpec | None = None
    sharing: SharingSpec = field(default_factory=SharingSpec)
    faults: FaultsSpec | None = None
    safety: SafetySpec = field(default_factory=SafetySpec)
    perception: PerceptionInfo | None = None  # map.image: segmenter, timing, truth agreement
    geometry: GeometrySpec = field(default_factory=GeometrySpec)
    grounding: GroundingSpec = field(default_factory=GroundingSpec)
    operations: OperationsSpec = field(default_factory=OperationsSpec)


@dataclass(frozen=True)
class WorldDocument:
    """A world document that passed schema validation, before its map is read.

    Attributes:
        spec: the validated document.
        doc: the raw document (as parsed), for provenance in plan.json.
        taxonomy: its class table and profiles.
        base_dir: the directory relative paths are resolved against.
        source: the world file, or None for a world built in code.
        limits: the size budgets its map sources are read under (`semcov.config.loading.Limits`).
    """

    spec: WorldSpec
    doc: dict[str, Any]
    taxonomy: Taxonomy
    base_dir: Path
    source: Path | None
    limits: Limits = DEFAULT_LIMITS

    @property
    def label(self) -> str:
        """How error messages name this world: its file, or "world"."""
        return str(self.source) if self.source else "world"


def read_world(path: str | Path, seed: int | None = None, limits: Limits = DEFAULT_LIMITS) -> WorldDocument:
    """Read and validate the world file `path` (YAML); `seed` overrides the world's seed.

    The file goes through the one loading path (`semcov.config.loading`): a regular file of at most
    `limits.world_bytes`, UTF-8, the strict YAML loader (no duplicate keys, bounded aliases and
    nesting, plain-data tags only). `limits` also bounds the map sources read later (`load_map`)."""
    path = Path(path)
    label = _label(path)
    doc = load_yaml_file(path, label, limits, what="world file")
    if not isinstance(doc, dict):
        raise SemcovError(f"{label}: expected a mapping of world fields at the top level, got {type(doc).__name__}")
    if seed is not None:
        if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed < 2**63:
            raise SemcovError(f"--seed: expected an integer 0 <= seed < 2**63, got {abbreviate(seed)}")
        doc = {**doc, "seed": seed}
    return parse_world(doc, base_dir=path.parent, source=path, limits=limits)


def _label(source: Path | None) -> str:
    return shorten(str(source), 200) if source is not None else "world"


def parse_world(doc: dict[str, Any], base_dir: Path = Path("."), source: Path | None = None,
                limits: Limits = DEFAULT_LIMITS) -> WorldDocument:
    """Validate a world document (as parsed from YAML); relative paths are relative to `base_dir`.

    Besides the schema, every file the document names (map sources, an image's weights, mask and
    truth, `sharing.auth.key_file`) is checked to be a regular file within `limits`, images by
    their header (`check_sources`); `map.image.device: cuda` needs a CUDA build of torch."""
    label = _label(source)
    if not isinstance(doc, dict):
        raise SemcovError(f"{label}: expected a mapping of world fields at the top level, got {type(doc).__name__}")
    try:
        spec = WorldSpec.model_validate(doc)
    except ValidationError as e:
        raise SemcovError(bounded_message("\n".join(f"{label}: {line}" for line in field_errors(e)))) from None
    except (RecursionError, MemoryError, OverflowError) as e:
        raise SemcovError(f"{label}: the world document is too large or too deep to validate ({type(e).__name__})") from None
    try:
        taxonomy = _taxonomy(spec)
        check_sources(spec, Path(base_dir), limits)
    except SemcovError as e:
        raise SemcovError(f"{label}: {e}") from None
    return WorldDocument(spec, doc, taxonomy, Path(base_dir), source, limits)


def check_sources(spec: WorldSpec, base: Path, lim: Limits = DEFAULT_LIMITS) -> None:
    """Check the files a validated world names before anything reads them (see `parse_world`);
    paths are relative to `base`. SemcovError names the field."""
    m = spec.map
    if m.npy is not None:
        file = base / m.npy
        if "\x00" not in m.npy and not file.exists():
            raise SemcovError(f"map.npy: cannot load {shorten(str(file), 160)}: file not found")
        check_file(file, "map.npy", lim.file_bytes, ".npy file")
    if m.mask is not None:
        check_image(base / m.mask.path, "map.mask.path", lim, "label image")
    if m.movingai is not None:
        check_file(base / m.movingai.path, "map.movingai.path", min(lim.file_bytes, 2 * lim.cells + (1 << 16)),
                   "MovingAI map")
    if m.image is not None:
        image = m.image
        check_image(base / image.path, "map.image.path", lim, "aerial image")
        for name in ("mask", "truth"):
            if getattr(image, name) is not None:
                check_image(base / getattr(image, name), f"map.image.{name}", lim, "label image")
        if image.weights is not None:
            check_file(base / image.weights, "map.image.weights", lim.file_bytes, "weights file")
        if image.device.startswith("cuda"):
            _require_cuda(image.device)
    auth = spec.sharing.auth
    if auth is not None and auth.key_file is not None:
        check_file(base / auth.key_file, "sharing.auth.key_file", lim.world_bytes, "key file")


def _require_cuda(device: str) -> None:
    """SemcovError unless this torch sees the CUDA device `device` ('cuda' or 'cuda:N')."""
    try:
        import torch
    except ImportError:
        raise SemcovError(f"map.image.device: {device!r} needs torch with CUDA; torch is not installed") from None
    if not torch.cuda.is_available():
        raise SemcovError(f"map.image.device: {device!r}, but this torch ({torch.__version__}) sees no CUDA GPU; "
                          "expected device: cpu or auto")
    index = int(device.partition(":")[2] or 0)
    if index >= torch.cuda.device_count():
        raise SemcovError(f"map.image.device: {device!r}, but torch sees {torch.cuda.device_count()} CUDA device(s)")


def build_team(wd: WorldDocument) -> tuple[Robot, ...]:
    """The robots of a validated document: capability sets resolved in its class table, each
    robot's `motion` validated for its platform. SemcovError names the field (not the file)."""
    return tuple(
        Robot(
            name=r.name,
            platform=r.platform,
            start=(int(r.start[0]), int(r.start[1])),
            capabilities=wd.taxonomy.capability(r.capabilities, f"robots[{i}].capabilities"),
            motion=motion_limits(r.platform, r.motion, f"robots[{i}].motion"),
        )
        for i, r in enumerate(wd.spec.robots)
    )


def build_world(wd: WorldDocument, grid: SemanticGrid, mask: np.ndarray | None = None,
                perception: PerceptionInfo | None = None) -> World:
    """The World of a validated document and its map: builds the team (`build_team`) and checks
    the team, the mission sections and the geometry against the grid (the geometry's shape is
    checked when its scene is built). SemcovError names the world file and the field."""
    spec = wd.spec
    try:
        team = build_team(wd)
        check_team(grid, team)
        check_mission(spec.truth, spec.faults, grid.shape, wd.taxonomy.ids, [r.name for r in team],
                      labelled_truth=perception is not None and perception.truth_grid is not None)
        check_budgets(spec, grid.shape, wd.limits)
        check_operations(spec.operations, [r.name for r in team])
    except SemcovError as e:
        raise SemcovError(bounded_message(f"{wd.label}: {e}")) from None
    out = spec.output.dir
    return World(
        name=spec.name,
        grid=grid,
        taxonomy=wd.taxonomy,
        team=team,
        planner=spec.planner.name,
        planner_params=dict(spec.planner.params),
        seed=spec.seed,
        source=wd.source,
        spec=wd.doc,
        mask=mask,
        output_dir=(wd.base_dir / out) if out else None,
        figures=spec.output.figures,
        truth=spec.truth,
        sharing=spec.sharing,
        faults=spec.faults,
        safety=spec.safety,
        perception=perception,
        geometry=spec.geometry,
        grounding=spec.grounding,
        operations=spec.operations,
    )


def check_height_field(world: World, limits: Limits = DEFAULT_LIMITS) -> None:
    """SemcovError unless the grounding stage's height field of `world` (cells x (cell_size_m /
    resolution_m)^2 samples, the default resolution about 0.1 m) stays within `limits.pixels`; for
    runs with motion grounding (`semcov.run` without --no-dynamics)."""
    rows, cols = world.grid.shape
    res = world.geometry.resolution_m or 0.1
    samples = rows * cols * (world.grid.cell_size_m / res) ** 2
    if samples > limits.pixels:
        raise SemcovError(f"{_label(world.source)}: cell_size_m: {world.grid.cell_size_m} m cells at a {res} m height-field "
                          f"resolution give {samples:.3g} height samples for {rows}x{cols} cells, over the limit of "
                          f"{limits.pixels} (raise geometry.resolution_m, run with --no-dynamics, or --max-pixels)")


def check_budgets(spec: WorldSpec, shape: tuple[int, int], limits: Limits = DEFAULT_LIMITS) -> None:
    """Check what a world would make later stages allocate or simulate, against `limits`:

    - `geometry.elevation_m` has the grid's shape (rows x cols heights);
    - a closed-loop mission (a `truth:` section) runs at most `limits.mission_ticks` ticks: its
      longest possible simulated time (sharing.max_time_s, else the loop's cap of three times the
      grid's cells at speed_cells_per_s plus the last truth event, faults.until_s and 60 s) times
      sharing.f_hz.

    SemcovError names the field."""
    rows, cols = shape
    geo = spec.geometry
    if geo.elevation_m is not None and (len(geo.elevation_m), len(geo.elevation_m[0])) != (rows, cols):
        raise SemcovError(f"geometry.elevation_m: expected {rows} rows of {cols} heights (the grid's shape), got "
                          f"{len(geo.elevation_m)} rows of {len(geo.elevation_m[0])}")
    if spec.truth is not None:
        sh = spec.sharing
        last = max([e.t for e in spec.truth.events], default=0.0)
        until = (spec.faults.until_s or 0.0) if spec.faults is not None else 0.0
        span = sh.max_time_s if sh.max_time_s is not None else (3.0 * rows * cols / sh.speed_cells_per_s + last + until + 60.0)
        ticks = span * sh.f_hz
        if ticks > limits.mission_ticks:
            raise SemcovError(
                f"sharing: the closed loop may run {span:.3g} s simulated at f_hz {sh.f_hz} = {ticks:.3g} ticks, over the "
                f"limit of {limits.mission_ticks} (from {rows * cols} cells at speed_cells_per_s {sh.speed_cells_per_s}, "
                f"the last truth event at {last} s, faults.until_s {until}; lower them, set sharing.max_time_s, "
                "or raise --max-mission-ticks)")


def _taxonomy(spec: WorldSpec) -> Taxonomy:
    classes = (
        tuple(TerrainClass(c.id, c.name, c.description, (c.color[0], c.color[1], c.color[2])) for c in spec.classes)
        if spec.classes
        else DEFAULT_CLASSES
    )
    base = Taxonomy(classes, profiles={})
    profiles = {k: v for k, v in DEFAULT_PROFILES.items() if v <= base.ids}
    for name, ids in spec.profiles.items():
        profiles[name] = base.check_ids(ids, f"profiles.{name}")
    return Taxonomy(classes, profiles)


def _check_cells(where: str, rows: int, cols: int, limits: Limits) -> None:
    if rows * cols > limits.cells:
        raise SemcovError(f"{where}: {rows}x{cols} = {rows * cols} cells, over the limit of {limits.cells} "
                          "(raise it with --max-cells if this machine has the memory)")
