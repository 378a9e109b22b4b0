"""python -m semcov.export live: the run's ROS 2 messages over Zenoh in rmw_zenoh's layout.

No ROS 2 install is reachable here, so a plain Zenoh peer in the test (listening on a free loopback
port; the exporter connects to it as a ROS 2 node's session connects to its router) receives
everything, and the bytes are checked against what rmw_zenoh documents:

- key expression `<domain>/<topic without leading slash>/<pkg>::msg::dds_::<Type>_/RIHS01_<hash>`;
- payload: CDR, decoded with mcap-ros2-support's decoder and the shipped .msg schemas, byte-equal
  to the MCAP export's message of the same topic and index;
- attachment: int64 sequence number, int64 source timestamp, 16-byte GID, decoded with zenoh-ext's
  own deserializer (rmw_zenoh encodes it with zenoh-ext's serializer);
- liveliness tokens `@ros2_lv/...` of the node and of one publisher per topic, with QoS text.

Type hashes are compared with values published by others (ros2/rmw_zenoh docs/design.md quotes the
hash of std_msgs/msg/String; captures of live rmw_zenoh traffic show tf2_msgs/msg/TFMessage's).
"""

from __future__ import annotations

import hashlib
import socket
import subprocess
import sys
import threading
import time
from collections import Counter, defaultdict
from pathlib import Path

import pytest
import zenoh
import zenoh.ext as zext
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic

from semcov.export import live, msgdefs
from semcov.export.__main__ import main as export_main
from semcov.export.mcap_io import export_run
from semcov.sharing.zenoh_transport import zenoh_config

ROOT = Path(__file__).resolve().parents[1]

# Independent values:
# - std_msgs/msg/String: ros2/rmw_zenoh, docs/design.md (commit 2feea92b2e423b74ae2a4c0171c56ac851db45af),
#   section "Topic and Service name mapping to Zenoh key expressions", example
#   `0/chatter/std_msgs::msg::dds_::String_/RIHS01_df668c74...` of demo_nodes_cpp's talker;
#   std_msgs/msg/String.msg is the one line `string data` (ros2/common_interfaces).
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
# - tf2_msgs/msg/TFMessage: key expressions `0/tf/tf2_msgs::msg::dds_::TFMessage_/RIHS01_e369d0f0...`
#   captured from a ROS 2 Jazzy rmw_zenoh system and a hand-written rmw_zenoh liveliness token in a
#   Zenoh C++ example, both public files in the stored code corpus (search string
#   "TFMessage_/RIHS01_"); same value in both.
TFMESSAGE_HASH = "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"
# - geometry_msgs/msg/PoseStamped: only a prefix is quoted (a zenoh-mcp README's key
#   `0/kuka/pose/geometry_msgs::msg::dds_::PoseStamped_/RIHS01_10f3786d7d40fd2b…`).
POSESTAMPED_PREFIX = "RIHS01_10f3786d7d40fd2b"


def test_type_hashes_equal_published_values():
    assert live.type_hash("std_msgs/msg/String", lambda t: "string data\n") == STRING_HASH
    assert live.type_hash("tf2_msgs/msg/TFMessage") == TFMESSAGE_HASH  # from the shipped Jazzy .msg files
    assert live.type_hash("geometry_msgs/PoseStamped").startswith(POSESTAMPED_PREFIX)
    # comments, constants and default values are not part of the hash; field types and names are
    assert live.type_hash("std_msgs/String", lambda t: "# a comment\nint8 A=1\nstring data \"x\" # d\n") == STRING_HASH
    assert live.type_hash("std_msgs/String", lambda t: "wstring data\n") != STRING_HASH
    assert live.type_hash("std_msgs/String", lambda t: "string text\n") != STRING_HASH


def test_type_description_follows_rosidl():
    """TFMessage: a sequence of a nested type (145), the referenced types sorted by name, float64 =
    11, int32 / uint32 = 6 / 7, string = 17 (type_description_interfaces/FieldType)."""
    d = live.type_description("tf2_msgs/TFMessage")
    assert d["type_description"] == {"type_name": "tf2_msgs/msg/TFMessage", "fields": [
        {"name": "transforms", "type": {"type_id": 145, "capacity": 0, "string_capacity": 0,
                                        "nested_type_name": "geometry_msgs/msg/TransformStamped"}}]}
    names = [r["type_name"] for r in d["referenced_type_descriptions"]]
    assert names == sorted(names) == ["builtin_interfaces/msg/Time", "geometry_msgs/msg/Quaternion",
                                      "geometry_msgs/msg/Transform", "geometry_msgs/msg/TransformStamped",
                                      "geometry_msgs/msg/Vector3", "std_msgs/msg/Header"]
    time_fields = d["referenced_type_descriptions"][0]["fields"]
    assert [(f["name"], f["type"]["type_id"]) for f in time_fields] == [("sec", 6), ("nanosec", 7)]
    # fixed arrays (48 + id, capacity), bounded sequences (96 + id), bounded strings (21)
    arr = live.type_description("a/T", lambda t: "float64[9] c\nuint8[<=4] b\nstring<=8 s\nchar k\nbyte y\n")
    assert [(f["type"]["type_id"], f["type"]["capacity"], f["type"]["string_capacity"])
            for f in arr["type_description"]["fields"]] == [(59, 9, 0), (99, 4, 0), (21, 0, 8), (3, 0, 0), (16, 0, 0)]


def test_attachment_layout():
    gid = bytes(range(16))
    a = live.attachment(7, 1_700_000_000_123_456_789, gid)
    assert len(a) == 33  # rmw_zenoh docs/design.md: 8 + 8 + 1 (length, always 16) + 16
    assert zext.z_deserialize(tuple[zext.Int64, zext.Int64, bytes], zenoh.ZBytes(a)) == (7, 1_700_000_000_123_456_789, gid)
    assert a == zext.z_serialize((zext.Int64(7), zext.Int64(1_700_000_000_123_456_789), gid)).to_bytes()


def _free_port() -> int:
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Listener:
    """A plain Zenoh peer listening on a free loopback port, subscribed to one ROS domain's data and
    liveliness key expressions."""

    def __init__(self, domain: int):
        self.endpoint = f"tcp/127.0.0.1:{_free_port()}"
        self.session = zenoh.open(zenoh_config("peer", listen=[self.endpoint]))
        self.data: list[tuple[str, bytes, bytes | None, int]] = []
        self.tokens: list[tuple[str, str]] = []
        self.lock = threading.Lock()
        self.sub = self.session.declare_subscriber(f"{domain}/**", self._on_data)
        self.lsub = self.session.liveliness().declare_subscriber(f"@ros2_lv/{domain}/**", self._on_token)

    def _on_data(self, s):
        att = bytes(s.attachment.to_bytes()) if s.attachment is not None else None
        with self.lock:
            self.data.append((str(s.key_expr), bytes(s.payload.to_bytes()), att, time.time_ns()))

    def _on_token(self, s):
        with self.lock:
            self.tokens.append((str(s.key_expr), "PUT" if s.kind == zenoh.SampleKind.PUT else "DELETE"))

    def settle(self, n: int | None = None, timeout_s: float = 5.0):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and n is not None and len(self.data) < n:
            time.sleep(0.05)
        time.sleep(0.3)

    def close(self):
        self.session.close()


def _live(run_dir: Path, endpoint: str, *extra: str, timeout: float = 60) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "semcov.export", "live", str(run_dir), "--endpoint", endpoint, *extra],
                          capture_output=True, text=True, timeout=timeout, cwd=ROOT)


def _mcap_messages(run_dir: Path) -> tuple[dict[str, list[tuple[int, bytes]]], dict[str, str]]:
    """Per topic the MCAP export's (log time ns, CDR bytes) in order, and each topic's schema name."""
    out, _ = export_run(run_dir, run_dir / "mission.mcap")
    msgs: dict[str, list] = defaultdict(list)
    schema: dict[str, str] = {}
    with open(out, "rb") as f:
        for sch, ch, m in make_reader(f).iter_messages(log_time_order=False):
            msgs[ch.topic].append((m.log_time, bytes(m.data)))
            assert sch is not None, ch.topic
            schema[ch.topic] = sch.name
    return msgs, schema


@pytest.fixture()
def synthetic_run(tmp_path) -> Path:
    """The MCAP export tests' synthetic closed-loop run (poses, /tf, replans, map updates)."""
    from test_export_mcap import write_synthetic_run  # tests/ is on sys.path under pytest

    return write_synthetic_run(tmp_path / "run")


def test_live_view_of_a_closed_loop_run(synthetic_run):
    domain, rate = 232, 4.0  # the largest ROS domain id; 4 mission seconds per wall second
    expected, schema = _mcap_messages(synthetic_run)
    n_expected = sum(len(v) for v in expected.values())
    assert {"/tf", "/semcov/spot/pose", "/semcov/server/map_updates", "/semcov/spot/replan", "/semcov/map"} <= set(expected)
    lis = Listener(domain)
    try:
        t_before = time.time_ns()
        res = _live(synthetic_run, lis.endpoint, "--domain", str(domain), "--rate", str(rate), "--linger", "0.3")
        t_after = time.time_ns()
        assert res.returncode == 0, res.stderr
        lis.settle(n_expected)
    finally:
        lis.close()
    assert f"published {n_expected} messages on {len(expected)} topics" in res.stdout

    by_key: dict[str, list] = defaultdict(list)
    for key, payload, att, t_recv in lis.data:
        by_key[key].append((payload, att, t_recv))
    # one key per topic, in rmw_zenoh's layout with the type's REP 2011 hash
    keys = {}
    for topic, name in schema.items():
        pkg, _, typ = name.split("/")
        keys[topic] = f"{domain}/{topic[1:]}/{pkg}::msg::dds_::{typ}_/{live.type_hash(name)}"
    assert set(by_key) == set(keys.values())
    gids = {}
    for topic, key in keys.items():
        got = by_key[key]
        assert len(got) == len(expected[topic]), topic  # counts match the run's records
        atts = [zext.z_deserialize(tuple[zext.Int64, zext.Int64, bytes], zenoh.ZBytes(a)) for _, a, _ in got]
        assert sorted(s for s, _, _ in atts) == list(range(1, len(got) + 1))  # sequence numbers from 1
        assert all(t_before <= ts <= t_after for _, ts, _ in atts)  # source timestamps: wall clock, ns
        assert len({g for _, _, g in atts}) == 1 and len(atts[0][2]) == 16
        gids[topic] = atts[0][2]
        name = schema[topic]
        decode = generate_dynamic(name, msgdefs.concatenated(name))[name]
        ordered = [p for (p, _, _), _ in sorted(zip(got, atts), key=lambda x: x[1][0])]
        for payload, (t_ns, mcap_bytes) in zip(ordered, expected[topic]):
            assert payload[:4] == b"\x00\x01\x00\x00"  # CDR, little-endian encapsulation
            assert payload == mcap_bytes  # the MCAP export's message, byte for byte
            msg = decode(payload)
            if hasattr(msg, "header"):
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t_ns
    assert len(set(gids.values())) == len(gids)  # one GID per publisher

    # paced at --rate: no message arrives before (t - t_first) / rate after the first
    arrivals = sorted((t_recv, payload) for _, payload, _, t_recv in lis.data)
    first = arrivals[0][0]
    times = {b: t for msgs in expected.values() for t, b in msgs}
    span_s = (max(times.values()) - min(times.values())) / 1e9 / rate
    for t_recv, payload in arrivals:
        assert (t_recv - first) / 1e9 >= (times[payload] - min(times.values())) / 1e9 / rate - 0.05
    assert (arrivals[-1][0] - first) / 1e9 >= span_s - 0.05

    # liveliness: the node and one publisher per topic, with rmw_zenoh's compact QoS text; the
    # attachment's GID is that of the publisher's token; all tokens withdrawn at exit
    puts = [k for k, kind in lis.tokens if kind == "PUT"]
    deletes = {k for k, kind in lis.tokens if kind == "DELETE"}
    nodes = [k for k in puts if "/NN/" in k]
    assert len(nodes) == 1 and nodes[0].endswith("/0/0/NN/%/%/semcov_live") and nodes[0].startswith(f"@ros2_lv/{domain}/")
    pubs = [k for k in puts if "/MP/" in k]
    assert len(pubs) == len(keys)
    latched = {"/semcov/map", "/semcov/class_table", "/semcov/spot/region", "/semcov/server/map"}
    for topic, key in keys.items():
        _, _, ddstype, hash_ = key.rsplit("/", 3)
        [tok] = [k for k in pubs if f"/MP/%/%/semcov_live/{topic.replace('/', '%')}/{ddstype}/{hash_}/" in k]
        qos = tok.rsplit("/", 1)[1]
        if topic in latched:
            assert qos == ":1:,1:,:,:,,"  # transient_local, keep last 1
        elif topic in ("/tf", "/semcov/spot/pose", "/semcov/server/map_updates"):
            assert qos == "::,10:,:,:,,"  # volatile, keep last 10 (rmw_zenoh design.md's listener example)
        assert hashlib.sha256(tok.encode()).digest()[:16] == gids[topic]
    assert set(puts) <= deletes


@pytest.mark.slow
def test_late_subscriber_gets_latched_topics(synthetic_run):
    """A subscriber that joins after everything was put gets the last message of each latched
    (transient-local) topic from the publishers' caches, as an rmw_zenoh transient-local
    subscription does (zenoh-ext AdvancedSubscriber with history and late-publisher detection),
    and nothing of the volatile ones."""
    expected, schema = _mcap_messages(synthetic_run)
    lis = Listener(0)
    proc = subprocess.Popen([sys.executable, "-m", "semcov.export", "live", str(synthetic_run), "--endpoint", lis.endpoint,
                             "--rate", "0", "--wait", "0", "--linger", "4"], cwd=ROOT,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    late: list[str] = []
    try:
        deadline = time.monotonic() + 30
        while len(lis.data) < sum(len(v) for v in expected.values()) and time.monotonic() < deadline:
            time.sleep(0.05)
        hist = zext.HistoryConfig(detect_late_publishers=True, max_samples=1)
        sub = zext.declare_advanced_subscriber(lis.session, "0/**", lambda s: late.append(str(s.key_expr)), history=hist)
        time.sleep(2.0)
        out, err = proc.communicate(timeout=30)
        assert proc.returncode == 0, err
        sub.undeclare()
    finally:
        if proc.poll() is None:
            proc.kill()
        lis.close()

    latched_topics = {t for t in expected if t in ("/semcov/map", "/semcov/class_table", "/semcov/map_cells", "/semcov/semantic_legend",
                                                   "/semcov/refused_cells", "/semcov/server/map", "/tf_static")
                      or t.endswith(("/region", "/coverage_path", "/trajectory", "/map", "/robot_description"))}
    topics = Counter("/" + "/".join(k.split("/")[1:-2]) for k in late)
    assert set(topics) == latched_topics, topics
    assert all(n == 1 for n in topics.values())  # the last one only (cache depth 1)


@pytest.mark.slow
def test_real_run_counts(tmp_path):
    """`semcov.run worlds/default.yaml --no-dynamics`, published: every record arrives."""
    out = tmp_path / "run"
    r = subprocess.run([sys.executable, "-m", "semcov.run", "worlds/default.yaml", "--no-dynamics", "--no-figures", "--out", str(out)],
                       capture_output=True, text=True, timeout=600, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    expected, schema = _mcap_messages(out)
    lis = Listener(0)
    try:
        res = _live(out, lis.endpoint, "--rate", "0", "--linger", "0.3")
        assert res.returncode == 0, res.stderr
        lis.settle(sum(len(v) for v in expected.values()))
    finally:
        lis.close()
    counts = Counter("/" + "/".join(k.split("/")[1:-2]) for k, _, _, _ in lis.data)
    assert counts == Counter({t: len(v) for t, v in expected.items()})
    assert {"/semcov/map", "/semcov/spot/coverage_path", "/semcov/hawk/region"} <= set(counts)


@pytest.mark.parametrize("argv, message", [
    (["--endpoint", "localhost:7447"], "--endpoint must be a Zenoh locator"),
    (["--domain", "233"], "--domain must be a ROS domain id 0..232"),
    (["--domain", "-1"], "--domain must be a ROS domain id 0..232"),
    (["--rate", "-0.5"], "--rate must be a finite number >= 0"),
    (["--rate", "nan"], "--rate must be a finite number >= 0"),
])
def test_bad_arguments_exit_2(synthetic_run, capsys, argv, message):
    assert export_main(["live", str(synthetic_run), *argv]) == 2
    assert message in capsys.readouterr().err


def test_bad_run_dir_exits_2(tmp_path, capsys):
    assert export_main(["live", str(tmp_path), "--endpoint", "tcp/127.0.0.1:7447"]) == 2
    assert "has no plan.json" in capsys.readouterr().err


def test_unreachable_endpoint_exits_2(synthetic_run, capsys):
    endpoint = f"tcp/127.0.0.1:{_free_port()}"  # nothing listens there
    assert export_main(["live", str(synthetic_run), "--endpoint", endpoint]) == 2
    err = capsys.readouterr().err
    assert f"cannot reach a Zenoh router or peer at {endpoint}" in err and ".rs:" not in err
