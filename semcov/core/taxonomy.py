"""Terrain classes and capability profiles.

The default class table is the 10-class post-disaster taxonomy of the reference paper (Table I).
A capability set is the set of class ids a robot may occupy, traverse and be assigned for coverage.
Worlds may replace the class table and add their own named profiles.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

from semcov.core.errors import SemcovError

UNKNOWN = -1
"""Class id of a cell with no labelled pixel; never traversed, outside the coverage denominator."""


@dataclass(frozen=True)
class TerrainClass:
    """One semantic class: integer id, short name, description and an RGB display colour (0-255)."""

    id: int
    name: str
    description: str
    color: tuple[int, int, int] = (128, 128, 128)


DEFAULT_CLASSES: tuple[TerrainClass, ...] = (
    TerrainClass(0, "water", "Flooded areas, standing water and ponds", (30, 110, 220)),
    TerrainClass(1, "building_no_damage", "Intact structures without visible damage", (150, 150, 150)),
    TerrainClass(2, "building_medium_damage", "Roof or structural damage, structure still standing", (230, 180, 60)),
    TerrainClass(3, "building_major_damage", "Partial collapse or severe structural failure", (230, 110, 40)),
    TerrainClass(4, "building_total_destruction", "Rubble or fully collapsed structure", (170, 30, 30)),
    TerrainClass(5, "vehicle", "Cars and trucks", (200, 60, 200)),
    TerrainClass(6, "clear_road", "Unobstructed roads and open land (grass, sand)", (235, 235, 215)),
    TerrainClass(7, "blocked_road", "Roads obstructed by debris", (120, 85, 50)),
    TerrainClass(8, "tree", "Vegetation and tree canopy", (40, 150, 50)),
    TerrainClass(9, "pool", "Man-made swimming pools", (90, 220, 230)),
)

DEFAULT_PROFILES: dict[str, frozenset[int]] = {
    # the paper's benchmark sets: a legged ground robot and an aerial robot
    "ground": frozenset({6, 7, 8}),
    "uav": frozenset({0, 1, 2, 3, 4, 5, 6, 7, 9}),
}


@dataclass(frozen=True)
class Taxonomy:
    """A class table with its named capability profiles."""

    classes: tuple[TerrainClass, ...] = DEFAULT_CLASSES
    profiles: Mapping[str, frozenset[int]] = field(default_factory=lambda: dict(DEFAULT_PROFILES))

    def __post_init__(self) -> None:
        ids = [c.id for c in self.classes]
        if len(set(ids)) != len(ids):
            raise SemcovError(f"classes: duplicate class id in {sorted(ids)}")
        if any(i < 0 or i > 254 for i in ids):
            raise SemcovError("classes: ids must lie in 0..254 (-1 is reserved for unknown)")
        for name, members in self.profiles.items():
            self.check_ids(members, f"profiles.{name}")

    @property
    def ids(self) -> frozenset[int]:
        """All class ids of the table."""
        return frozenset(c.id for c in self.classes)

    @property
    def num_classes(self) -> int:
        """One more than the largest class id: the length of a per-class histogram."""
        return max(c.id for c in self.classes) + 1

    def check_ids(self, members: Sequence[int] | frozenset[int], where: str) -> frozenset[int]:
        """Return `members` as a frozenset after checking it is non-empty and inside the table."""
        members = frozenset(int(m) for m in members)
        if not members:
            raise SemcovError(f"{where}: capability set is empty; expected at least one class id")
        unknown = sorted(members - self.ids)
        if unknown:
            raise SemcovError(f"{where}: class ids {unknown} are not in the class table {sorted(self.ids)}")
        return members

    def capability(self, spec: str | Sequence[int], where: str = "capabilities") -> frozenset[int]:
        """Resolve a profile name or an explicit list of class ids to a checked capability set."""
        if isinstance(spec, str):
            if spec not in self.profiles:
                raise SemcovError(f"{where}: unknown profile {spec!r}; expected one of {sorted(self.profiles)}")
            return frozenset(self.profiles[spec])
        return self.check_ids(spec, where)

    def colors(self) -> dict[int, tuple[int, int, int]]:
        """Display colour per class id."""
        return {c.id: c.color for c in self.classes}
