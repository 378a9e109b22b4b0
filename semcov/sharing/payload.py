"""Application-payload model of the sharing policies.

For an event-triggered policy the expected payload rate of one robot is

    R = f * q * (n_bar * b + h)          [bytes per second]

with f the semantic observation frequency (Hz), q the probability that an observation produces an
update, n_bar the mean number of changed cells in a non-empty update, b the bytes per changed cell
and h the message header (bytes). Periodic policies send every observation (q = 1). Raw image
streaming sends one uncompressed frame (width * height * channels bytes) per observation.

The reference assumptions (`PayloadAssumptions()`) are the paper's: 1920x1080 RGB frames, f = 10 Hz,
a 20x20 one-byte-per-cell full map with no header, b = 3 B, h = 4 B, n_bar = 1, q = 0.70.
Beside them the table gives the symmetric comparison (the full map with a 4 B header of its own,
as the delta has) and the authenticated wire format v2 (8 B header, 16 B tag per message).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from semcov.core.errors import SemcovError
from semcov.sharing import wire


@dataclass(frozen=True)
class PayloadAssumptions:
    """Inputs of the payload model.

    Attributes:
        rows, cols: the grid (cells); f_hz: semantic observations per second per robot (Hz);
        q: probability that an observation changes the map (0..1); n_bar: mean changed cells of
        a non-empty update (cells); robots: robots sending; image_width, image_height,
        image_channels: one raw frame (pixels, pixels, bytes per pixel); full_map_header: header
        bytes of a full-map message; num_classes: class-table size K.
    """

    rows: int = 20
    cols: int = 20
    f_hz: float = 10.0
    q: float = 0.70
    n_bar: float = 1.0
    robots: int = 1
    image_width: int = 1920
    image_height: int = 1080
    image_channels: int = 3
    full_map_header: int = 0  # the paper counts one byte per cell and nothing else
    num_classes: int = 10

    def __post_init__(self) -> None:
        if self.rows < 1 or self.cols < 1:
            raise SemcovError(f"payload: grid must be at least 1x1, got {self.rows}x{self.cols}")
        if not 0.0 <= self.q <= 1.0:
            raise SemcovError(f"payload: q is a probability; expected 0..1, got {self.q}")
        if self.f_hz <= 0 or self.robots < 1 or self.n_bar < 1:
            raise SemcovError(f"payload: expected f > 0, robots >= 1, n_bar >= 1; got {self.f_hz}, {self.robots}, {self.n_bar}")
        if self.n_bar > self.rows * self.cols:
            raise SemcovError(f"payload: n_bar {self.n_bar} exceeds the {self.rows * self.cols} cells of the grid")

    @property
    def n_cells(self) -> int:
        """Cells of the grid."""
        return self.rows * self.cols


PAPER = PayloadAssumptions()


def rate(f_hz: float, q: float, n_bar: float, b: float, h: float) -> float:
    """R = f q (n_bar b + h), bytes per second."""
    return f_hz * q * (n_bar * b + h)


def delta_record_bytes(n_cells: int) -> int:
    """Bytes per changed cell in this project's DELTA message: 3 (2-byte index) up to 65,536
    cells, else 5 (DELTA_WIDE, 4-byte index)."""
    return 3 if n_cells <= wire.NARROW_LIMIT else 5


@dataclass(frozen=True)
class PolicyRate:
    """One row of the payload table: bytes per message and per second for one robot and the team."""

    policy: str
    message_bytes: float
    rate_bps: float
    team_rate_bps: float


def payload_table(a: PayloadAssumptions = PAPER) -> list[PolicyRate]:
    """Rates of the four sharing policies (plus this project's measured wire encodings) under `a`.

    Rows: raw image streaming, periodic full map, event-triggered full map, event-triggered delta
    (the model with b, h as above), and the measured sizes of the actual DELTA / DELTA_COMPACT /
    SNAPSHOT messages of `semcov.sharing.wire` for a non-empty update of round(n_bar) cells.
    """
    frame = a.image_width * a.image_height * a.image_channels
    full = a.n_cells + a.full_map_header
    b = delta_record_bytes(a.n_cells)
    n = int(round(a.n_bar))
    cells = np.arange(n, dtype=np.int64)
    classes = np.zeros(n, dtype=np.int64)
    delta_msg = len(wire.encode_delta(0, 0, cells, classes, a.n_cells))
    compact_msg = len(wire.encode_compact(0, 0, cells, classes, a.n_cells, a.num_classes))
    snapshot_msg = wire.snapshot_size((a.rows, a.cols))
    # the symmetric comparison: the full map with a header of its own, as the delta has one
    full_h = a.n_cells + wire.HEADER_BYTES
    # wire format v2 (authenticated): 8-byte header (epoch) and a 16-byte tag on every message
    v2_extra = wire.HEADER_V2 - wire.HEADER_BYTES + wire.TAG_BYTES
    rows = [
        ("raw image streaming", frame, rate(a.f_hz, 1.0, 1, frame, 0)),
        ("periodic full map", full, rate(a.f_hz, 1.0, 1, full, 0)),
        ("event-triggered full map", full, rate(a.f_hz, a.q, 1, full, 0)),
        ("event-triggered delta", a.n_bar * b + wire.HEADER_BYTES, rate(a.f_hz, a.q, a.n_bar, b, wire.HEADER_BYTES)),
        ("  measured DELTA message", delta_msg, a.f_hz * a.q * delta_msg),
        ("  measured DELTA_COMPACT", compact_msg, a.f_hz * a.q * compact_msg),
        ("  measured SNAPSHOT (event)", snapshot_msg, a.f_hz * a.q * snapshot_msg),
        ("symmetric: full map + 4 B header", full_h, rate(a.f_hz, a.q, 1, full_h, 0)),
        ("  v2 DELTA (authenticated)", delta_msg + v2_extra, a.f_hz * a.q * (delta_msg + v2_extra)),
        ("  v2 DELTA_COMPACT (auth.)", compact_msg + v2_extra, a.f_hz * a.q * (compact_msg + v2_extra)),
        ("  v2 SNAPSHOT (auth., event)", snapshot_msg + v2_extra, a.f_hz * a.q * (snapshot_msg + v2_extra)),
    ]
    return [PolicyRate(name, float(m), float(r), float(r * a.robots)) for name, m, r in rows]


def reductions(table: list[PolicyRate]) -> dict[str, float]:
    """Reduction factors of the delta policy relative to the other policies (ratio of rates)."""
    by = {row.policy: row.rate_bps for row in table}
    delta = by["event-triggered delta"]
    if delta == 0:
        return {k: float("inf") for k in ("raw", "periodic_full", "event_full", "event_full_symmetric", "event_snapshot_v2_vs_delta_v2")}
    out = {
        "raw": by["raw image streaming"] / delta,
        "periodic_full": by["periodic full map"] / delta,
        "event_full": by["event-triggered full map"] / delta,
    }
    if "symmetric: full map + 4 B header" in by:
        out["event_full_symmetric"] = by["symmetric: full map + 4 B header"] / delta
        out["event_snapshot_v2_vs_delta_v2"] = by["  v2 SNAPSHOT (auth., event)"] / by["  v2 DELTA (authenticated)"]
    return out


def human_bytes(x: float) -> str:
    """Decimal SI formatting: 62.2 MB, 4.0 kB, 49 B."""
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if abs(x) >= scale:
            return f"{x / scale:.1f} {unit}"
    return f"{x:.0f} B" if float(x).is_integer() or x >= 10 else f"{x:.1f} B"


def format_table(a: PayloadAssumptions = PAPER) -> str:
    """The payload table as plain text, with the assumptions and the reduction factors."""
    table = payload_table(a)
    red = reductions(table)
    lines = [
        f"assumptions: grid {a.rows}x{a.cols} ({a.n_cells} cells), f = {a.f_hz:g} Hz, q = {a.q:g}, n_bar = {a.n_bar:g}, "
        f"b = {delta_record_bytes(a.n_cells)} B, h = {wire.HEADER_BYTES} B, image {a.image_width}x{a.image_height}x{a.image_channels}, "
        f"robots = {a.robots}",
        f"{'policy':<34}{'per message':>14}{'per robot':>14}{'team':>14}",
    ]
    for row in table:
        lines.append(
            f"{row.policy:<34}{human_bytes(row.message_bytes):>14}{human_bytes(row.rate_bps) + '/s':>14}"
            f"{human_bytes(row.team_rate_bps) + '/s':>14}"
        )
    lines.append(
        f"delta reduces payload {red['event_full']:.1f}x vs event-triggered full map, {red['periodic_full']:.1f}x vs "
        f"periodic full map, {red['raw']:.3g}x vs raw images"
    )
    lines.append(
        f"symmetric (both with a 4 B header): {red['event_full_symmetric']:.1f}x vs event-triggered full map; "
        f"authenticated v2 (+{wire.HEADER_V2 - wire.HEADER_BYTES + wire.TAG_BYTES} B per message): SNAPSHOT / DELTA "
        f"{red['event_snapshot_v2_vs_delta_v2']:.1f}x"
    )
    return "\n".join(lines)


def with_(a: PayloadAssumptions, **changes) -> PayloadAssumptions:
    """A copy of `a` with some fields changed (validated)."""
    return replace(a, **changes)
