"""World-file sections for closed-loop missions: `truth`, `sharing` and `faults` (pydantic, strict).

    truth:                       # the true world, where it differs from the perceived map (a map.image
                                 # truth mask, when given, is the true world: only cells and events apply)
      hidden: {threshold: 0.3}   # cells whose concealed non-admitted pixel share exceeds this
      misclassified: {share: 0.02, seed: 1}
      cells: [{cell: [4, 7], class: 4}]
      events: [{t: 30.0, cells: [[5, 5], [5, 6]], class: 7, label: road blocked},
               {t: 60.0, region: [0, 0, 3, 3], class: 6, label: flood recedes}]
    sharing: {transport: inproc, encoding: delta, f_hz: 10, speed_cells_per_s: 1.0, sensor_radius: 1,
              sensor_error: 0.0,         # probability that one reading of a cell is wrong (semcov.mission.sensing)
              sensor_confirmations: 1,   # agreeing viewpoints before a reading corrects the map
              auth: {key_file: keys.json}}     # per-robot keys for the authenticated v2 protocol
    faults:  {default: {loss: 0.1, delay_s: 0.3}, links: {"spot->server": {loss: 0.5}}, until_s: 60, seed: 0}

Validation against the grid (cells on the grid, classes in the table) is done by `check_mission`.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from semcov.config.validation import Float, Int, Seed, Share
from semcov.core.errors import SemcovError

MAX_TIME_S = 86_400.0
"""Latest simulated time (s) a world may name: truth event times, faults.until_s, sharing.max_time_s."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)


class HiddenSpec(_Strict):
    threshold: Float = Field(default=0.3, gt=0, le=1)
    profiles: list[str] | None = None  # capability profiles to test; default: every robot's set


class MisclassifiedSpec(_Strict):
    share: Share
    seed: Seed | None = None


class CellSpec(_Strict):
    cell: tuple[Int, Int]
    cls: Int = Field(alias="class", ge=-1, le=254)


class EventSpec(_Strict):
    t: Float = Field(ge=0, le=MAX_TIME_S)
    cells: list[tuple[Int, Int]] | None = None
    region: tuple[Int, Int, Int, Int] | None = None  # r0, c0, r1, c1 inclusive
    cls: Int = Field(alias="class", ge=-1, le=254)
    label: str = Field(default="", max_length=500)

    @model_validator(mode="after")
    def _one_of(self) -> "EventSpec":
        if (self.cells is None) == (self.region is None):
            raise ValueError("expected exactly one of cells, region")
        return self


class TruthSpec(_Strict):
    hidden: HiddenSpec | None = None
    misclassified: MisclassifiedSpec | None = None
    cells: list[CellSpec] = Field(default_factory=list)
    events: list[EventSpec] = Field(default_factory=list)


HexKey = Annotated[str, Field(pattern=r"^([0-9a-fA-F]{2}){16,64}$")]
"""An HMAC key written as hex: 16 to 64 bytes (`semcov.sharing.auth`)."""


class KeysSpec(_Strict):
    """Inline keys (hex): for demo worlds only; real deployments use `key_file`."""

    format: str = Field(default="semcov-keys/1", max_length=100)
    server: HexKey
    robots: dict[str, HexKey] = Field(default_factory=dict)


class AuthSpec(_Strict):
    """Where the server and agents find their HMAC keys (`semcov.sharing.auth`): a key file
    (relative to the world file) or, for demo worlds, inline `keys`."""

    key_file: str | None = Field(default=None, min_length=1, max_length=4096)
    keys: KeysSpec | None = None

    @model_validator(mode="after")
    def _one_of(self) -> "AuthSpec":
        if (self.key_file is None) == (self.keys is None):
            raise ValueError("expected exactly one of key_file, keys")
        return self


class SharingSpec(_Strict):
    """Closed-loop sharing settings (seconds, Hz, cells, bytes).

    hold_bytes: bytes of early (out-of-order) deltas the server holds per robot, and a robot holds
    of early relays; resync_min_interval_s: the server answers at most one RESYNC per robot in this
    many seconds; auth: keys of the authenticated v2 protocol (server and agent processes).
    """

    transport: Literal["inproc", "zenoh"] = "inproc"
    encoding: Literal["delta", "compact"] = "delta"
    f_hz: Float = Field(default=10.0, ge=0.1, le=1000)
    speed_cells_per_s: Float = Field(default=1.0, ge=0.01, le=1000)
    sensor_radius: Int = Field(default=1, ge=1, le=50)
    sensor_error: Share = 0.0
    sensor_confirmations: Int = Field(default=1, ge=1, le=100)
    heartbeat_s: Float = Field(default=1.0, ge=0.001, le=3600)
    rto_s: Float = Field(default=1.0, ge=0.001, le=3600)
    max_time_s: Float | None = Field(default=None, gt=0, le=MAX_TIME_S)
    endpoint: str = Field(default="tcp/127.0.0.1:7447", max_length=500)
    hold_bytes: Int = Field(default=1 << 20, ge=1024, le=1 << 30)
    resync_min_interval_s: Float = Field(default=1.0, ge=0, le=3600)
    auth: AuthSpec | None = None


class LinkFaultSpec(_Strict):
    loss: Share = 0.0
    delay_s: Float = Field(default=0.0, ge=0, le=3600)
    jitter_s: Float = Field(default=0.0, ge=0, le=3600)
    reorder: Share = 0.0
    reorder_s: Float = Field(default=0.2, ge=0, le=3600)
    duplicate: Share = 0.0


class FaultsSpec(_Strict):
    default: LinkFaultSpec = LinkFaultSpec()
    links: dict[str, LinkFaultSpec] = Field(default_factory=dict)
    until_s: Float | None = Field(default=None, ge=0, le=MAX_TIME_S)
    seed: Seed = 0


def check_mission(truth: TruthSpec | None, faults: FaultsSpec | None, shape: tuple[int, int], class_ids, robot_names,
                  labelled_truth: bool = False) -> None:
    """Raise SemcovError unless every truth cell lies on the grid, every class is in the table (or
    -1) and every fault link names known nodes ("server" or a robot). With `labelled_truth` (the
    map has a truth mask, which gives the true classes), `truth.hidden` and `truth.misclassified`,
    which invent a truth from the perceived map, are refused."""
    rows, cols = shape
    if labelled_truth and truth is not None:
        for name in ("hidden", "misclassified"):
            if getattr(truth, name) is not None:
                raise SemcovError(f"truth.{name}: the map's truth mask gives the true classes; {name} invents "
                                  "them from the perceived map and cannot apply (keep cells and events)")
    ok = set(class_ids) | {-1}

    def cell(where: str, rc) -> None:
        r, c = rc
        if not (0 <= r < rows and 0 <= c < cols):
            raise SemcovError(f"{where}: cell {[r, c]} is outside the {rows}x{cols} grid")

    def cls(where: str, k: int) -> None:
        if k not in ok:
            raise SemcovError(f"{where}.class: class id {k} is not in the class table {sorted(class_ids)} (-1 is unknown)")

    if truth is not None:
        for i, c in enumerate(truth.cells):
            cell(f"truth.cells[{i}].cell", c.cell)
            cls(f"truth.cells[{i}]", c.cls)
        for i, e in enumerate(truth.events):
            for rc in e.cells or []:
                cell(f"truth.events[{i}].cells", rc)
            if e.region is not None:
                r0, c0, r1, c1 = e.region
                cell(f"truth.events[{i}].region", (r0, c0))
                cell(f"truth.events[{i}].region", (r1, c1))
                if r1 < r0 or c1 < c0:
                    raise SemcovError(f"truth.events[{i}].region: expected r0 <= r1 and c0 <= c1, got {list(e.region)}")
            cls(f"truth.events[{i}]", e.cls)
    if faults is not None:
        nodes = {"server", *robot_names}
        for link in faults.links:
            src, sep, dst = link.partition("->")
            if not sep or src not in nodes or dst not in nodes or (src == "server") == (dst == "server"):
                raise SemcovError(
                    f"faults.links: link {link!r} must be 'ROBOT->server' or 'server->ROBOT' with ROBOT one of {sorted(robot_names)}"
                )
