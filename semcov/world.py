"""world.yaml: schema, reading and validation (the root of the configuration layer).

A world names a map source, an optional class table and capability profiles, the team, the planner
and output options. Relative paths inside it are relative to the world file. Every error a user can
make raises SemcovError naming the field and what was expected. Each section is validated once, here,
into the typed objects a `World` carries (`semcov.config.*`).

Reading a world runs nothing: `read_world` validates the document, `load_map` reads the map sources
that are data (inline, npy, mask, scene, movingai) and `build_world` checks the team and the mission
against the grid. A `map.image` source needs a segmenter, so it is resolved one layer up, by
`semcov.pipeline.load_world` (which is also `semcov.load_world`); `load_world` here refuses it.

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

import cv2
import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from semcov.config.maps import MapSpec
from semcov.config.mission import FaultsSpec, SharingSpec, TruthSpec, check_mission
from semcov.config.motion import GeometrySpec, GroundingSpec, motion_limits
from semcov.config.safety import SafetySpec
from semcov.config.validation import field_errors
from semcov.errors import SemcovError
from semcov.grid import SemanticGrid, check_label_values, check_lossless_label_file, grid_from_mask
from semcov.movingai import load_movingai
from semcov.scenes import SceneParams, generate_grid
from semcov.taxonomy import DEFAULT_CLASSES, DEFAULT_PROFILES, TerrainClass, Taxonomy
from semcov.team import PLATFORMS, Robot, check_team


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ClassSpec(_Strict):
    id: int = Field(ge=0, le=254)
    name: str
    description: str = ""
    color: tuple[int, int, int] = (128, 128, 128)


class RobotSpec(_Strict):
    name: str = Field(min_length=1)
    platform: Literal[PLATFORMS] = "other"  # type: ignore[valid-type]
    start: tuple[int, int]
    capabilities: str | list[int]
    motion: dict[str, Any] = Field(default_factory=dict)


class PlannerSpec(_Strict):
    name: str = "proposed"
    params: dict[str, Any] = Field(default_factory=dict)


class OutputSpec(_Strict):
    dir: str | None = None
    figures: bool = True


class WorldSpec(_Strict):
    name: str = "world"
    seed: int = 0
    cell_size_m: float = Field(default=1.0, gt=0)
    map: MapSpec
    classes: list[ClassSpec] | None = None
    profiles: dict[str, list[int]] = Field(default_factory=dict)
    robots: list[RobotSpec] = Field(min_length=1)
    planner: PlannerSpec = PlannerSpec()
    output: OutputSpec = OutputSpec()
    truth: TruthSpec | None = None
    sharing: SharingSpec = SharingSpec()
    faults: FaultsSpec | None = None
    safety: SafetySpec = SafetySpec()  # the closed loop's entry rule (semcov.config.safety)
    geometry: GeometrySpec = GeometrySpec()  # per-class 3D geometry of the grounding stage
    grounding: GroundingSpec = GroundingSpec()  # treatment of undecided verdicts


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
            with a truth mask, cell-level agreement (`semcov.perception.source`); else None.
        geometry, grounding: the world's `geometry:` and `grounding:` sections (`semcov.config.motion`).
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
    perception: dict[str, Any] | None = None  # map.image: segmenter, timing, truth agreement
    geometry: GeometrySpec = field(default_factory=GeometrySpec)
    grounding: GroundingSpec = field(default_factory=GroundingSpec)


@dataclass(frozen=True)
class WorldDocument:
    """A world document that passed schema validation, before its map is read.

    Attributes:
        spec: the validated document.
        doc: the raw document (as parsed), for provenance in plan.json.
        taxonomy: its class table and profiles.
        base_dir: the directory relative paths are resolved against.
        source: the world file, or None for a world built in code.
    """

    spec: WorldSpec
    doc: dict[str, Any]
    taxonomy: Taxonomy
    base_dir: Path
    source: Path | None

    @property
    def label(self) -> str:
        """How error messages name this world: its file, or "world"."""
        return str(self.source) if self.source else "world"


def read_world(path: str | Path, seed: int | None = None) -> WorldDocument:
    """Read and validate the world file `path` (YAML); `seed` overrides the world's seed."""
    path = Path(path)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SemcovError(f"{path}: world file not found") from None
    except OSError as e:
        raise SemcovError(f"{path}: cannot read world file ({e.strerror})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        raise SemcovError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(doc, dict):
        raise SemcovError(f"{path}: expected a mapping of world fields at the top level, got {type(doc).__name__}")
    if seed is not None:
        doc = {**doc, "seed": seed}
    return parse_world(doc, base_dir=path.parent, source=path)


def parse_world(doc: dict[str, Any], base_dir: Path = Path("."), source: Path | None = None) -> WorldDocument:
    """Validate a world document (as parsed from YAML); relative paths are relative to `base_dir`."""
    label = str(source) if source else "world"
    try:
        spec = WorldSpec.model_validate(doc)
    except ValidationError as e:
        raise SemcovError("\n".join(f"{label}: {line}" for line in field_errors(e))) from None
    try:
        taxonomy = _taxonomy(spec)
    except SemcovError as e:
        raise SemcovError(f"{label}: {e}") from None
    return WorldDocument(spec, doc, taxonomy, Path(base_dir), source)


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
                perception: dict[str, Any] | None = None) -> World:
    """The World of a validated document and its map: builds the team (`build_team`) and checks
    the team, the mission sections and the geometry against the grid (the geometry's shape is
    checked when its scene is built). SemcovError names the world file and the field."""
    spec = wd.spec
    try:
        team = build_team(wd)
        check_team(grid, team)
        check_mission(spec.truth, spec.faults, grid.shape, wd.taxonomy.ids, [r.name for r in team],
                      labelled_truth=getattr(perception, "truth_grid", None) is not None)
    except SemcovError as e:
        raise SemcovError(f"{wd.label}: {e}") from None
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
    )


def load_world(path: str | Path, seed: int | None = None) -> World:
    """Read, validate and build the world in `path` (YAML); `seed` overrides the world's seed.

    A world whose map is an aerial image needs a segmenter: load it with `semcov.load_world`
    (`semcov.pipeline.load_world`), which resolves the image and otherwise does the same."""
    wd = read_world(path, seed)
    return build_world(wd, *load_map(wd))


def world_from_dict(doc: dict[str, Any], base_dir: Path = Path("."), source: Path | None = None) -> World:
    """Validate a world document (as parsed from YAML) and build the World; paths relative to
    base_dir. As `load_world`, it does not segment images."""
    wd = parse_world(doc, base_dir, source)
    return build_world(wd, *load_map(wd))


def load_map(wd: WorldDocument) -> tuple[SemanticGrid, np.ndarray | None]:
    """The grid (and the pixel label mask it was aggregated from, if any) of a world whose map
    source is data; SemcovError for `map.image`, which the pipeline resolves."""
    try:
        return _load_map(wd.spec, wd.taxonomy, wd.base_dir)
    except SemcovError as e:
        raise SemcovError(f"{wd.label}: {e}") from None


def _taxonomy(spec: WorldSpec) -> Taxonomy:
    classes = (
        tuple(TerrainClass(c.id, c.name, c.description, tuple(c.color)) for c in spec.classes)
        if spec.classes
        else DEFAULT_CLASSES
    )
    base = Taxonomy(classes, profiles={})
    profiles = {k: v for k, v in DEFAULT_PROFILES.items() if v <= base.ids}
    for name, ids in spec.profiles.items():
        profiles[name] = base.check_ids(ids, f"profiles.{name}")
    return Taxonomy(classes, profiles)


def _load_map(spec: WorldSpec, taxonomy: Taxonomy, base_dir: Path) -> tuple[SemanticGrid, np.ndarray | None]:
    m = spec.map
    mask = None
    if m.inline is not None:
        widths = {len(row) for row in m.inline}
        if not m.inline or len(widths) != 1 or 0 in widths:
            raise SemcovError(
                f"map.inline: expected a non-empty rectangular list of rows, got row lengths {[len(r) for r in m.inline]}"
            )
        classes = np.array(m.inline, dtype=np.int64)
        where = "map.inline"
    elif m.npy is not None:
        file = base_dir / m.npy
        try:
            classes = np.load(file, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise SemcovError(f"map.npy: cannot load {file}: {e}") from None
        if classes.ndim != 2 or not np.issubdtype(classes.dtype, np.integer):
            raise SemcovError(f"map.npy: expected a 2-D integer array, got shape {classes.shape} dtype {classes.dtype}")
        where = "map.npy"
    elif m.mask is not None:
        file = base_dir / m.mask.path
        check_lossless_label_file(file, "map.mask.path")
        mask = cv2.imread(str(file), cv2.IMREAD_UNCHANGED)
        if mask is None:
            raise SemcovError(f"map.mask.path: cannot read label image {file}")
        if mask.ndim != 2:
            raise SemcovError(f"map.mask.path: expected a single-channel label image, got shape {mask.shape}")
        check_label_values(mask, taxonomy.ids, f"map.mask.path {file}", unlabelled=(255,))
        grid = grid_from_mask(mask.astype(np.int64), m.mask.rows, m.mask.cols, taxonomy.num_classes, spec.cell_size_m)
        classes, where = grid.classes, "map.mask"
    elif m.movingai is not None:
        try:
            classes = load_movingai(base_dir / m.movingai.path, m.movingai.classes, taxonomy)
        except SemcovError as e:
            raise SemcovError(f"map.movingai: {e}") from None
        where = "map.movingai"
    elif m.image is not None:
        raise SemcovError("map.image: an aerial image needs its segmenter; load this world with semcov.load_world "
                          "(semcov.pipeline.load_world), which segments it")
    else:
        s = m.scene
        params = SceneParams.from_dict(s.params)
        seed = spec.seed if s.seed is None else s.seed
        grid, mask = generate_grid(
            s.rows, s.cols, seed=seed, pixels_per_cell=s.pixels_per_cell, params=params, cell_size_m=spec.cell_size_m
        )
        classes, where = grid.classes, "map.scene"
    bad = sorted(set(np.unique(classes).tolist()) - taxonomy.ids - {-1})
    if bad:
        raise SemcovError(f"{where}: class ids {bad} are not in the class table {sorted(taxonomy.ids)} (-1 is unknown)")
    if m.mask is not None or m.scene is not None:
        return grid, mask
    return SemanticGrid(classes, cell_size_m=spec.cell_size_m), mask
