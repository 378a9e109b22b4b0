"""Bounded resources (docs/wire_format.md "Limits"): length limits before decoding, decoder memory
at most twice the message plus a fixed working set, held-back deltas and relays bounded in bytes,
RESYNC rate-limited per robot, Zenoh's message-size limit configured."""

import tracemalloc

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.sharing import wire
from semcov.sharing.sync import Codec, EndpointConfig, MapServer, RobotEndpoint, ServerConfig

WORKING_SET = 256 * 1024  # bytes: the decoder's fixed working set (chunks of records)


def _peak(fn) -> int:
    tracemalloc.start()
    tracemalloc.reset_peak()
    try:
        fn()
    except SemcovError:
        pass
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def test_longest_valid_message_per_type_and_one_byte_more():
    shape, k = (20, 20), 10
    assert [wire.max_message_bytes(t, shape, k, 2) for t in sorted(wire.TYPE_NAMES)] == [1224, 2024, 428, 24, 2064, 674, 24, 40, 56]
    rng = np.random.default_rng(0)
    cells, cls = rng.permutation(400), rng.integers(-1, 10, 400)
    for v in (1, 2):
        tag = bytes(16) if v == 2 else b""
        for msg in (wire.encode_delta(1, 1, cells, cls, 400, version=v, epoch=3) + tag,
                    wire.encode_compact(1, 1, cells, cls, 400, k, version=v, epoch=3) + tag,
                    wire.encode_snapshot(255, 1, cls.reshape(20, 20), version=v, epoch=3) + tag):
            assert len(msg) == wire.max_message_bytes(msg[0] >> 4, shape, k, v)
            wire.decode(msg, shape)
            longer = msg + b"\x00"
            with pytest.raises(SemcovError, match=f"byte {len(msg)}: .* longer than the longest valid one"):
                wire.decode(longer, shape)


def test_issue_zero_compact_delta_is_rejected_without_allocating():
    """Issue: a 10.5 MB compact delta of zeros cost 744 MB of decoder memory before rejection."""
    data = bytes([0x61, 1, 0, 1]) + bytes(10_500_000)
    peak = _peak(lambda: wire.decode(data, (20, 20)))
    assert peak < 64 * 1024
    with pytest.raises(SemcovError, match="byte 654: DELTA_COMPACT of 10500004 bytes is longer"):
        wire.decode(data, (20, 20))
    # the longest compact delta the grid allows, all zeros: rejected at record 1 (cell 0 repeated)
    big = (1000, 1000)
    n = wire.max_message_bytes(wire.DELTA_COMPACT, big)
    zeros = bytes([0x61, 1, 0, 1]) + bytes(n - 4)
    with pytest.raises(SemcovError, match="byte 7: record 1: cell index 0 repeated"):
        wire.decode(zeros, big)
    assert _peak(lambda: wire.decode(zeros, big)) <= 2 * len(zeros) + WORKING_SET


@pytest.mark.parametrize("shape", [(20, 20), (256, 256), (300, 300), (1000, 1000)])
def test_decoder_peak_memory_at_most_twice_the_message(shape):
    n = shape[0] * shape[1]
    rng = np.random.default_rng(n)
    cells, cls = rng.permutation(n), rng.integers(-1, 10, n)
    msgs = [wire.encode_delta(1, 1, cells, cls, n), wire.encode_compact(1, 1, cells, cls, n, 10),
            wire.encode_snapshot(255, 1, cls.reshape(shape))]
    for msg in msgs:
        m = wire.decode(msg, shape)
        assert m.cells.size == n or m.classes.size == n
        del m
        assert _peak(lambda msg=msg: wire.decode(msg, shape)) <= 2 * len(msg) + WORKING_SET, wire.TYPE_NAMES[msg[0] >> 4]


def test_server_rejects_oversize_before_decoding(monkeypatch):
    codec = Codec((4, 4))
    server = MapServer(np.full((4, 4), 6, np.int16), codec, [0])
    calls = []
    real = wire.decode
    monkeypatch.setattr(wire, "decode", lambda *a, **k: calls.append(1) or real(*a, **k))
    assert server.handle(bytes(codec.max_bytes + 1)) == [] and server.stats.rejections["too_long"] == 1
    assert calls == []


def test_server_holds_early_deltas_within_a_byte_budget():
    codec = Codec((100, 100))
    server = MapServer(np.full((100, 100), 6, np.int16), codec, [0, 1], ServerConfig(hold_bytes=4096))
    big = np.arange(100)  # a 304-byte delta (+256 bookkeeping = 560 bytes held each)
    for s in range(2, 40):
        server.handle(codec.delta(0, s, big + s, np.full(100, 4)))
    assert sum(c for _, c in server.held[0].values()) == server.held_bytes[0] <= 4096
    assert len(server.held[0]) == 4096 // 560 and server.stats.rejections["hold_full"] == 38 - 4096 // 560
    server.handle(codec.delta(1, 2, [5], [4]))  # another robot has its own budget
    assert len(server.held[1]) == 1
    server.handle(codec.delta(0, 1, [0], [4]))  # the gap fills: the held ones are applied in order
    assert server.accepted_through(0) == 1 + 4096 // 560 and server.held_bytes[0] == 0


def test_robot_holds_early_relays_within_a_byte_budget():
    codec = Codec((100, 100))
    ep = RobotEndpoint(0, np.full((100, 100), 6, np.int16), codec, EndpointConfig(hold_bytes=4096))
    for s in range(2, 40):
        ep.receive(codec.delta(wire.SERVER_ID, s, np.arange(100) + s, np.full(100, 4)), 0.0)
    assert ep.held_bytes <= 4096 and ep.stats.rejections["hold_full"] > 0
    out = ep.due(1.0)
    assert any(wire.decode(m).kind == wire.RESYNC for m in out)  # the gap is recovered by a snapshot


def test_resync_is_rate_limited_per_robot():
    codec = Codec((4, 4))
    server = MapServer(np.full((4, 4), 6, np.int16), codec, [0, 1], ServerConfig(resync_min_interval_s=1.0))
    r0, r1 = wire.encode_resync(0, 0), wire.encode_resync(1, 0)
    answered = [len(server.handle(r0, now=t)) > 0 for t in (0.0, 0.2, 0.9, 1.0, 1.5, 2.1)]
    assert answered == [True, False, False, True, False, True]
    assert server.handle(r1, now=0.2) and server.stats.rejections["rate_limited"] == 3
    assert server.stats.snapshots == 4


def test_zenoh_limits_configured():
    pytest.importorskip("zenoh")
    import json

    from semcov.sharing.zenoh_transport import ZENOH_MARGIN, acl_config, check_names, zenoh_config

    cfg = zenoh_config("client", connect=["tcp/127.0.0.1:1"], max_message_bytes=2064 + ZENOH_MARGIN)
    assert json.loads(cfg.get_json("transport/link/rx/max_message_size")) == 2064 + ZENOH_MARGIN
    acl = acl_config("m", ["spot"])
    assert acl["default_permission"] == "deny" and {r["id"] for r in acl["rules"]} == {"up-spot", "sub-spot", "down-spot", "match-spot"}
    with pytest.raises(SemcovError, match="cannot be used over Zenoh"):
        check_names(["a/b"])
