"""Live view: a run's ROS 2 messages published over Zenoh in rmw_zenoh's key-expression layout.

`python -m semcov.export live RUN_DIR [--endpoint tcp/127.0.0.1:7447] [--domain 0] [--rate 1.0]`
publishes the records of the MCAP export (`semcov.export.ros2.run_records`: same topics, types,
stamps and messages) as CDR over Zenoh so that ROS 2 nodes on ROS 2's Zenoh middleware
(`rmw_zenoh_cpp`) can subscribe, e.g. RViz2 with `RMW_IMPLEMENTATION=rmw_zenoh_cpp` connected to
the same Zenoh router.

Layout followed (read from ros2/rmw_zenoh's sources and docs/design.md, the release line that
encodes the attachment with zenoh-ext's serializer, i.e. after rmw_zenoh PR #601; rmw_zenoh_cpp on
ROS 2 Jazzy / Rolling, Zenoh 1.x). No ROS 2 installation was available to check against: what was
tested is a plain Zenoh subscriber decoding the bytes (`tests/test_export_live.py`).

- Data key expression: `<domain>/<topic without leading slash>/<pkg>::msg::dds_::<Type>_/<hash>`,
  e.g. `0/semcov/map/nav_msgs::msg::dds_::OccupancyGrid_/RIHS01_<64 hex>`.
- `<hash>`: the REP 2011 type-description hash `RIHS01_<sha256 hex>` of the type, computed here
  from the shipped `.msg` definitions (`semcov/export/msg/`, ROS 2 Jazzy) the way
  `rosidl_generator_type_description` computes it: a JSON document of the type's fields and those of
  every type it uses (sorted by name), without default values, serialised with separators
  `", "` / `": "` and ASCII only, then SHA-256 (`type_hash`).
- Payload: the CDR bytes with their 4-byte encapsulation header (little-endian XCDR1 `00 01 00 00`),
  as `mcap_ros2`'s encoder writes them for the MCAP export.
- Attachment, 33 bytes: sequence number (int64 little-endian, from 1 per publisher), source
  timestamp (int64 little-endian, ns since the UNIX epoch, wall clock at publication), one byte 16
  (the GID's length, zenoh-ext's varint sequence prefix) and the 16-byte publisher GID.
- GID: rmw_zenoh takes XXH3-128 of the publisher's liveliness key expression; XXH3 is not available
  here, so the GID is the first 16 bytes of SHA-256 of that same key expression (`publisher_gid`).
  It is as stable and as unique per publisher; it is not byte-equal to what rmw_zenoh would
  compute for an entity with that key expression.
- Liveliness tokens (the ROS graph: `ros2 node list`, `ros2 topic list -v`): one node token
  `@ros2_lv/<domain>/<zid>/0/0/NN/%/%/semcov_live` and per topic a publisher token
  `@ros2_lv/<domain>/<zid>/0/<id>/MP/%/%/semcov_live/<topic, / -> %>/<dds type>/<hash>/<qos>`,
  where `<qos>` is rmw_zenoh's compact QoS text (reliable keep-last: `::,10:,:,:,,` for depth 10
  volatile, `:1:,1:,:,:,,` for latched topics, transient-local depth 1).
- Latched topics (`Record.latched`: the map, class table, regions, paths, ...) are published as
  rmw_zenoh publishes TRANSIENT_LOCAL ones: a zenoh-ext AdvancedPublisher with a cache of one
  sample, publisher detection and sporadic heartbeats (0.5 s), so a late transient-local
  subscriber (an rmw_zenoh subscription, or a Zenoh AdvancedSubscriber with history) still gets
  the last message while this process runs; volatile topics use a plain publisher. Puts block
  rather than drop under congestion (a recorded run is replayed, nothing is to be lost).

Time: record k is put at wall time start + t_k / rate (t_k its mission time, `--rate` mission
seconds per wall second; 0 = as fast as possible); message stamps stay mission time, as in the
MCAP file. The session is a Zenoh peer connecting to `--endpoint` (an rmw_zenoh router, `ros2 run
rmw_zenoh_cpp rmw_zenohd`, listens on tcp/[::]:7447), multicast and gossip scouting off.
"""

from __future__ import annotations

import hashlib
import json
import math
import re
import struct
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable

from semcov.core.errors import SemcovError
from semcov.export import msgdefs
from semcov.export.ros2 import Record, load_run, run_records

RIHS01_PREFIX = "RIHS01_"
NODE_NAME = "semcov_live"
ADMIN_SPACE = "@ros2_lv"
GID_SIZE = 16
HEARTBEAT_S = 0.5  # rmw_zenoh's SAMPLE_MISS_DETECTION_HEARTBEAT_PERIOD (500 ms)
DEPTH_VOLATILE, DEPTH_LATCHED = 10, 1  # the depths of the MCAP export's offered QoS

# type_description_interfaces/msg/FieldType ids of the .msg primitive types, after the .msg -> .idl
# mapping of rosidl_adapter (char -> uint8, byte -> octet, float32 -> float, float64 -> double)
FIELD_TYPE_IDS = {
    "int8": 2, "uint8": 3, "char": 3, "int16": 4, "uint16": 5, "int32": 6, "uint32": 7,
    "int64": 8, "uint64": 9, "float32": 10, "float64": 11, "bool": 15, "byte": 16,
    "string": 17, "wstring": 18,
}
NESTED_TYPE = 1
BOUNDED_STRING, BOUNDED_WSTRING = 21, 22
ARRAY_OFFSET, BOUNDED_SEQUENCE_OFFSET, UNBOUNDED_SEQUENCE_OFFSET = 48, 96, 144

_FIELD_TYPE_RE = re.compile(r"^(?P<base>[A-Za-z][A-Za-z0-9_/]*)(?:<=(?P<strmax>\d+))?(?P<array>\[(?P<bound><=)?(?P<size>\d*)\])?$")
_CONSTANT_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*\s*=")


# ---- REP 2011 type hash -------------------------------------------------------------------------
def _fields(datatype: str, lookup: Callable[[str], str]) -> list[dict[str, Any]]:
    """The field descriptions of one message type (`pkg/Type`), constants left out, in order."""
    pkg = msgdefs.short_name(datatype).split("/")[0]
    out: list[dict[str, Any]] = []
    for raw in lookup(datatype).splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            raise SemcovError(f"export: {datatype}: cannot read the field line {raw.strip()!r}")
        ftype, rest = parts
        if _CONSTANT_RE.match(rest):
            continue  # a constant: not part of the type description
        name = rest.split()[0]
        m = _FIELD_TYPE_RE.match(ftype)
        if m is None:
            raise SemcovError(f"export: {datatype}: cannot read the field type {ftype!r}")
        base, strmax = m.group("base"), m.group("strmax")
        nested = ""
        string_capacity = 0
        if base in FIELD_TYPE_IDS:
            type_id = FIELD_TYPE_IDS[base]
            if strmax is not None:
                if base not in ("string", "wstring"):
                    raise SemcovError(f"export: {datatype}: only strings take a bound, not {ftype!r}")
                type_id = BOUNDED_STRING if base == "string" else BOUNDED_WSTRING
                string_capacity = int(strmax)
        else:
            type_id = NESTED_TYPE
            full = msgdefs.short_name(base if "/" in base else f"{pkg}/{base}")
            nested = msgdefs.schema_name(full)
        capacity = 0
        if m.group("array"):
            size = m.group("size")
            if m.group("bound"):
                type_id += BOUNDED_SEQUENCE_OFFSET
                capacity = int(size)
            elif size:
                type_id += ARRAY_OFFSET
                capacity = int(size)
            else:
                type_id += UNBOUNDED_SEQUENCE_OFFSET
        out.append({"name": name, "type": {"type_id": type_id, "capacity": capacity,
                                           "string_capacity": string_capacity, "nested_type_name": nested}})
    if not out:  # rosidl gives a structure without members one placeholder member
        out.append({"name": "structure_needs_at_least_one_member",
                    "type": {"type_id": FIELD_TYPE_IDS["uint8"], "capacity": 0, "string_capacity": 0, "nested_type_name": ""}})
    return out


def type_description(datatype: str, lookup: Callable[[str], str] | None = None) -> dict[str, Any]:
    """The hashed form of a type's `type_description_interfaces/TypeDescription`: the type's own
    fields and, sorted by type name, those of every message type it uses directly or not; no
    default values (they are not hashed). `lookup(pkg/Type)` returns a `.msg` text (default: the
    shipped definitions)."""
    lookup = lookup or msgdefs.definition
    root = msgdefs.schema_name(datatype)
    descriptions: dict[str, list[dict[str, Any]]] = {}
    pending = [root]
    while pending:
        name = pending.pop()
        if name in descriptions:
            continue
        descriptions[name] = _fields(msgdefs.short_name(name), lookup)
        pending.extend(f["type"]["nested_type_name"] for f in descriptions[name] if f["type"]["nested_type_name"])
    return {
        "type_description": {"type_name": root, "fields": descriptions[root]},
        "referenced_type_descriptions": [{"type_name": n, "fields": descriptions[n]} for n in sorted(descriptions) if n != root],
    }


def type_hash(datatype: str, lookup: Callable[[str], str] | None = None) -> str:
    """REP 2011 hash `RIHS01_<64 hex>` of a message type (`pkg/msg/Type` or `pkg/Type`)."""
    text = json.dumps(type_description(datatype, lookup), ensure_ascii=True, allow_nan=False,
                      indent=None, separators=(", ", ": "), sort_keys=False)
    return RIHS01_PREFIX + hashlib.sha256(text.encode("utf-8")).hexdigest()


# ---- rmw_zenoh names ----------------------------------------------------------------------------
def dds_type_name(datatype: str) -> str:
    """`pkg/msg/Type` -> `pkg::msg::dds_::Type_` (the DDS type name rmw_zenoh puts in its keys)."""
    pkg, name = msgdefs.short_name(datatype).split("/")
    return f"{pkg}::msg::dds_::{name}_"


def mangle(name: str) -> str:
    """rmw_zenoh's mangled name: every `/` becomes `%`."""
    return name.replace("/", "%")


def topic_keyexpr(domain: int, topic: str, datatype: str, hash_: str) -> str:
    """Data key expression of `topic` (ROS name, leading `/`) on ROS domain `domain`."""
    return f"{domain}/{topic.strip('/')}/{dds_type_name(datatype)}/{hash_}"


def qos_keyexpr(latched: bool) -> str:
    """rmw_zenoh's compact QoS text (`qos_to_keyexpr`: reliability:durability:history,depth:
    deadline:lifespan:liveliness, defaults left empty) of the QoS this view offers: reliable,
    keep-last, depth 1 transient-local (latched) or depth 10 volatile."""
    if latched:
        return f":1:,{DEPTH_LATCHED}:,:,:,,"  # TRANSIENT_LOCAL = 1 (volatile is the default)
    return f"::,{DEPTH_VOLATILE}:,:,:,,"


def node_token(domain: int, zid: str, node_id: int = 0) -> str:
    """Liveliness key expression of the view's node."""
    return f"{ADMIN_SPACE}/{domain}/{zid}/{node_id}/{node_id}/NN/%/%/{NODE_NAME}"


def publisher_token(domain: int, zid: str, entity_id: int, topic: str, datatype: str, hash_: str,
                    latched: bool, node_id: int = 0) -> str:
    """Liveliness key expression of one publisher (entity kind `MP`)."""
    return (f"{ADMIN_SPACE}/{domain}/{zid}/{node_id}/{entity_id}/MP/%/%/{NODE_NAME}/{mangle(topic)}/"
            f"{dds_type_name(datatype)}/{hash_}/{qos_keyexpr(latched)}")


def publisher_gid(token: str) -> bytes:
    """16-byte GID of a publisher: SHA-256 of its liveliness key expression, first 16 bytes
    (rmw_zenoh uses XXH3-128 of the same text; see the module docstring)."""
    return hashlib.sha256(token.encode()).digest()[:GID_SIZE]


def attachment(sequence: int, source_timestamp_ns: int, gid: bytes) -> bytes:
    """rmw_zenoh's 33-byte attachment: int64 LE sequence number, int64 LE source timestamp (ns
    since the UNIX epoch), a length byte 16, the 16-byte GID."""
    if len(gid) != GID_SIZE:
        raise SemcovError(f"export: a publisher GID has {GID_SIZE} bytes, not {len(gid)}")
    return struct.pack("<qqB", int(sequence), int(source_timestamp_ns), GID_SIZE) + bytes(gid)


# ---- publishing ---------------------------------------------------------------------------------
@dataclass
class _Topic:
    key: str
    datatype: str
    latched: bool
    token: str
    gid: bytes
    publisher: Any
    encode: Callable[[dict], bytes]
    sent: int = 0


def _matching(publisher) -> bool:
    """Whether Zenoh knows a subscriber matching `publisher`'s key expression."""
    status = publisher.matching_status
    return bool(status if isinstance(status, bool) else status.matching)


def check_endpoint(endpoint: str) -> str:
    """A Zenoh locator `<protocol>/<address>`, e.g. tcp/127.0.0.1:7447; raises SemcovError."""
    if not isinstance(endpoint, str) or not re.match(r"^[a-z0-9]+/\S+$", endpoint):
        raise SemcovError(f"live: --endpoint must be a Zenoh locator like tcp/127.0.0.1:7447, got {endpoint!r}")
    return endpoint


def open_peer(endpoint: str, timeout_s: float = 3.0):
    """A Zenoh peer session connected to `endpoint` (scouting off); raises SemcovError if nothing
    answers there within `timeout_s` s."""
    import zenoh

    from semcov.sharing.zenoh_transport import zenoh_config

    cfg = zenoh_config("peer", connect=[check_endpoint(endpoint)])
    cfg.insert_json5("connect/timeout_ms", json.dumps(int(timeout_s * 1000)))
    cfg.insert_json5("connect/exit_on_failure", "true")
    cfg.insert_json5("timestamping/enabled", "true")  # the AdvancedPublisher's cache needs timestamps
    try:
        return zenoh.open(cfg)
    except Exception as e:  # zenoh raises its own ZError
        reason = re.sub(r" at \S+\.rs:\d+\.?$", "", str(e).strip())  # drop Zenoh's source location
        raise SemcovError(f"live: cannot reach a Zenoh router or peer at {endpoint}: {reason}") from None


def publish_records(records: Iterable[Record], endpoint: str = "tcp/127.0.0.1:7447", domain: int = 0,
                    rate: float = 1.0, wait_s: float = 2.0, linger_s: float = 1.0,
                    log: Callable[[str], None] | None = None) -> dict[str, int]:
    """Publish `records` (time-ordered, as `run_records` gives them) over Zenoh.

    Args:
        endpoint: Zenoh locator to connect to (a router or a listening peer).
        domain: ROS domain id (0..232, the first key-expression chunk).
        rate: mission seconds per wall second (0: no pacing).
        wait_s: at most this long (s) to wait, before the first put, for a subscriber matching the
            first record's topic (a volatile message put before its subscriber is known is lost).
        linger_s: how long (s) the session stays open after the last put (latched topics stay
            available to late subscribers meanwhile).
    Returns messages put per topic. Raises SemcovError on bad arguments or an unreachable endpoint.
    """
    import zenoh
    import zenoh.ext as zext
    from mcap_ros2._dynamic import serialize_dynamic  # the CDR encoder the MCAP export uses

    if isinstance(domain, bool) or not isinstance(domain, int) or not 0 <= domain <= 232:
        raise SemcovError(f"live: --domain must be a ROS domain id 0..232, got {domain!r}")
    if not isinstance(rate, (int, float)) or not math.isfinite(rate) or rate < 0:
        raise SemcovError(f"live: --rate must be a finite number >= 0 (mission s per wall s; 0 = no pacing), got {rate!r}")
    for name, v in (("wait_s", wait_s), ("linger_s", linger_s)):
        if not math.isfinite(v) or v < 0:
            raise SemcovError(f"live: {name} must be a finite number >= 0, got {v!r}")
    records = list(records)
    check_endpoint(endpoint)
    session = open_peer(endpoint)
    try:
        zid = str(session.info.zid())
        tokens = [session.liveliness().declare_token(node_token(domain, zid))]
        topics: dict[str, _Topic] = {}
        encoders: dict[str, Callable[[dict], bytes]] = {}
        hashes: dict[str, str] = {}
        for rec in records:
            if rec.topic in topics:
                if topics[rec.topic].datatype != rec.datatype:
                    raise SemcovError(f"live: topic {rec.topic} carries {topics[rec.topic].datatype}, not {rec.datatype}")
                continue
            name = msgdefs.schema_name(rec.datatype)
            if name not in encoders:
                encoders[name] = serialize_dynamic(name, msgdefs.concatenated(name))[name]
                hashes[name] = type_hash(name)
            key = topic_keyexpr(domain, rec.topic, name, hashes[name])
            token = publisher_token(domain, zid, len(topics) + 1, rec.topic, name, hashes[name], rec.latched)
            if rec.latched:
                pub = zext.declare_advanced_publisher(
                    session, key, congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE,
                    cache=zext.CacheConfig(DEPTH_LATCHED), publisher_detection=True,
                    sample_miss_detection=zext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=HEARTBEAT_S))
            else:
                pub = session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK,
                                                reliability=zenoh.Reliability.RELIABLE)
            tokens.append(session.liveliness().declare_token(token))
            topics[rec.topic] = _Topic(key, name, rec.latched, token, publisher_gid(token), pub, encoders[name])
        # a plain publisher on the first topic, only to learn when a subscriber is known
        # (an AdvancedPublisher does not report matching)
        probe = session.declare_publisher(topics[records[0].topic].key) if records else None
        deadline = time.monotonic() + wait_s
        while probe is not None and not _matching(probe) and time.monotonic() < deadline:
            time.sleep(0.02)
        if probe is not None:
            probe.undeclare()
        t0 = time.monotonic()
        for rec in records:
            topic = topics[rec.topic]
            if rate > 0:
                delay = t0 + rec.t_ns / 1e9 / rate - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            try:
                payload = topic.encode(rec.message)
            except (ValueError, TypeError, KeyError, OverflowError, struct.error) as e:
                raise SemcovError(f"live: {rec.topic}: cannot encode {topic.datatype}: {e}") from None
            topic.sent += 1
            topic.publisher.put(payload, attachment=attachment(topic.sent, time.time_ns(), topic.gid))
        if log is not None:
            log(f"published {len(records)} messages on {len(topics)} topics")
        time.sleep(linger_s)
        counts = {t: topics[t].sent for t in topics}
        for t in topics.values():
            t.publisher.undeclare()
        for tok in tokens:
            tok.undeclare()
    finally:
        session.close()
    return counts


def publish_run(run_dir: Path, endpoint: str = "tcp/127.0.0.1:7447", domain: int = 0, rate: float = 1.0,
                **kw) -> dict[str, int]:
    """Publish the run in `run_dir` (plan.json, wire_log.csv if any: the MCAP export's records)
    over Zenoh; returns messages per topic. Keywords as `publish_records`."""
    doc, wire_rows = load_run(Path(run_dir))
    return publish_records(run_records(doc, wire_rows), endpoint=endpoint, domain=domain, rate=rate, **kw)
