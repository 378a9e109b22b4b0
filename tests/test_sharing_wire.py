"""Wire codec: paper encoding byte by byte, round trips, malformed input rejected (hypothesis fuzz)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from semcov.core.errors import SemcovError
from semcov.sharing import wire


def test_delta_bytes_match_the_spec():
    msg = wire.encode_delta(3, 0x0102, [5, 399], [4, -1], 400)
    assert msg == bytes([0x11, 3, 0x01, 0x02, 0x00, 0x05, 4, 0x01, 0x8F, 0xFF])
    assert len(wire.encode_delta(0, 0, [7], [6], 400)) == 7  # h = 4, b = 3


def test_wide_form_for_large_grids():
    msg = wire.encode_delta(1, 9, [70000], [6], 300 * 300)
    assert msg[0] == 0x21 and len(msg) == 4 + 5 and msg[4:8] == (70000).to_bytes(4, "big")
    assert wire.decode(msg, (300, 300)).cells.tolist() == [70000]
    with pytest.raises(SemcovError, match="byte 4: record 0: cell index 70000 out of range"):
        wire.decode(msg, (200, 200))


def test_snapshot_resync_ack_roundtrip():
    m = np.arange(-1, 9, dtype=np.int16).reshape(2, 5)
    snap = wire.decode(wire.encode_snapshot(255, 77, m), (2, 5))
    assert snap.kind == wire.SNAPSHOT and snap.seq == 77 and np.array_equal(snap.classes, m)
    assert wire.decode(wire.encode_resync(4, 65535)).seq == 65535
    ack = wire.decode(wire.encode_ack(12, [(0, 3), (1, 65535)]))
    assert ack.acks == ((0, 3), (1, 65535)) and ack.seq == 12


def test_compact_is_smaller_and_roundtrips():
    cells, classes = [5, 399, 17], [4, -1, 9]
    c = wire.encode_compact(2, 8, cells, classes, 400, 10)
    assert len(c) == 4 + 5 < len(wire.encode_delta(2, 8, cells, classes, 400))
    m = wire.decode(c, (20, 20))
    assert m.cells.tolist() == cells and m.classes.tolist() == classes


@pytest.mark.parametrize(
    "data, shape, where",
    [
        (b"\x11\x00", (20, 20), "byte 2: truncated header"),
        (b"\x13\x00\x00\x00\x00\x01\x02", (20, 20), "byte 0: unsupported version 3"),
        (b"\x71\x00\x00\x00", (20, 20), "byte 0: unknown message type 7"),
        (b"\x11\x00\x00\x01\x00\x01", (20, 20), "byte 4: truncated record"),
        (b"\x11\x00\x00\x01", (20, 20), "byte 4: DELTA without records"),
        (bytes.fromhex("1103000701900a"), (20, 20), "byte 4: record 0: cell index 400 out of range"),
        (bytes.fromhex("1103000701000a"), (20, 20), "byte 6: record 0: unknown class 10"),
        (bytes.fromhex("11030007000504000504"), (20, 20), "byte 7: record 1: cell index 5 repeated"),
        (bytes.fromhex("31ff0000000200020606"), (2, 2), "byte 10: truncated snapshot"),
        (bytes.fromhex("41000000aa"), (2, 2), "byte 4: RESYNC has no body"),
    ],
)
def test_malformed_input_names_the_byte(data, shape, where):
    with pytest.raises(SemcovError, match=where):
        wire.decode(data, shape)


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=64), st.sampled_from([(20, 20), (3, 7), (300, 300)]))
def test_fuzz_random_bytes_only_semcov_errors(data, shape):
    try:
        m = wire.decode(data, shape)
    except SemcovError as e:
        assert str(e).startswith("wire:")
        return
    if m.kind in wire.DELTA_TYPES:
        assert (m.cells < shape[0] * shape[1]).all() and ((m.classes >= -1) & (m.classes < 10)).all()


@settings(max_examples=200, deadline=None)
@given(st.data())
def test_fuzz_roundtrip_and_single_byte_mutations(data):
    rows, cols = data.draw(st.integers(1, 300)), data.draw(st.integers(1, 300))
    n = rows * cols
    k = data.draw(st.integers(1, min(n, 20)))
    cells = data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k, unique=True))
    classes = data.draw(st.lists(st.integers(-1, 9), min_size=k, max_size=k))
    for msg in (wire.encode_delta(1, 2, cells, classes, n), wire.encode_compact(1, 2, cells, classes, n, 10)):
        m = wire.decode(msg, (rows, cols))
        assert m.cells.tolist() == cells and m.classes.tolist() == classes
        pos = data.draw(st.integers(0, len(msg) - 1))
        mutated = bytearray(msg)
        mutated[pos] ^= data.draw(st.integers(1, 255))
        try:
            wire.decode(bytes(mutated), (rows, cols))
        except SemcovError:
            pass
        try:
            wire.decode(msg[: data.draw(st.integers(0, len(msg) - 1))], (rows, cols))
        except SemcovError:
            pass


def test_seq_diff_wraps():
    assert wire.seq_diff(2, 65534) == 4 and wire.seq_diff(65534, 2) == -4 and wire.seq_diff(9, 9) == 0


# ---- version 2 and the spec gaps of issue 12 -------------------------------------------------


def test_v2_bytes_match_the_spec():
    d = wire.encode_delta(0, 258, [5, 399], [4, -1], 400, version=2, epoch=7)
    assert d == bytes.fromhex("12 00 01 02 00 00 00 07 00 05 04 01 8f ff".replace(" ", ""))
    c = wire.encode_compact(0, 258, [5, 399], [4, -1], 400, 10, version=2, epoch=7)
    assert c.hex(" ") == "62 00 01 02 00 00 00 07 02 a6 3e 80"
    a = wire.encode_ack(12, [(0, 3, 7, 1)], version=2, epoch=2)
    assert a.hex(" ") == "52 ff 00 0c 00 00 00 02 00 00 00 00 07 00 03 01"
    assert wire.encode_done(0, 2, epoch=7).hex(" ") == "72 00 00 02 00 00 00 07"
    tag = bytes(range(16))
    m = wire.decode(d + tag, (20, 20))
    assert (m.version, m.epoch, m.seq, m.tag, m.cells.tolist(), m.classes.tolist()) == (2, 7, 258, tag, [5, 399], [4, -1])
    ack = wire.decode(a + tag)
    assert ack.acks == ((0, 3),) and ack.ack_epochs == (7,) and ack.ack_flags == (1,)
    assert wire.decode(wire.encode_done(0, 2, epoch=7) + tag).kind == wire.DONE
    assert wire.decode(wire.encode_resync(3, 9, version=2, epoch=0) + tag).epoch == 0  # "which epoch is mine?"
    with pytest.raises(SemcovError, match="byte 0: version 1 not accepted by this receiver; expected 2"):
        wire.decode(wire.encode_delta(0, 1, [1], [1], 400), (20, 20), version=2)
    with pytest.raises(SemcovError, match="byte 0: unknown message type 7 for version 1"):
        wire.decode(b"\x71\x00\x00\x01")


def test_compact_padding_inside_a_record_must_be_zero():
    """Issue: when the record width exceeds index + class bits the padding was not checked."""
    # 4x4 grid, 1 class: ib = 4, cb = 1, w = 8, so 3 padding bits per record
    ok = wire.encode_compact(0, 1, [5, 9], [0, -1], 16, 1)
    assert ok[4:] == bytes([0b01010000, 0b10011000])
    wire.decode(ok, (4, 4), num_classes=1)
    for body, at in ((bytes([0b01010001, 0b10011000]), 4), (bytes([0b01010000, 0b10011100]), 5)):
        with pytest.raises(SemcovError, match=f"byte {at}: record {at - 4}: non-zero padding bits after the class field"):
            wire.decode(ok[:4] + body, (4, 4), num_classes=1)


def test_sparse_class_table_is_enforced():
    """Issue: a world with classes {0, 1, 2, 200} let ids 3..199 through (codec got classes=None)."""
    import yaml

    from semcov.pipeline.sharing import world_codec
    from semcov.maps.sources import world_from_dict

    doc = yaml.safe_load(open("worlds/default_truth.yaml"))
    doc["map"] = {"inline": [[0, 1], [2, 200]]}
    doc["classes"] = [{"id": i, "name": f"c{i}"} for i in (0, 1, 2, 200)]
    doc["profiles"] = {"g": [0, 1], "u": [0, 1, 2, 200]}
    doc["robots"] = [{"name": "a", "start": [0, 0], "capabilities": "g"}, {"name": "b", "start": [0, 1], "capabilities": "u"}]
    doc.pop("truth")
    codec = world_codec(world_from_dict(doc, base_dir=Path("worlds")))  # its key file is relative to the world
    assert codec.classes == frozenset({0, 1, 2, 200}) and codec.num_classes == 201
    assert codec.decode(wire.encode_delta(0, 1, [3], [200], 4)).classes.tolist() == [200]
    for k in (3, 150, 199):
        with pytest.raises(SemcovError, match=f"byte 6: record 0: unknown class {k}"):
            codec.decode(wire.encode_delta(0, 1, [3], [k], 4))
        with pytest.raises(SemcovError, match=f"record 0: unknown class {k}"):
            wire.decode(wire.encode_compact(0, 1, [3], [k], 4, 201), (2, 2), codec.classes, 201)


@pytest.mark.parametrize(
    "call, match",
    [
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", (20, 20), num_classes=300), "num_classes 300 out of range"),
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", (20, 20), num_classes=0), "num_classes 0 out of range"),
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", (20, 20), classes=[300]), "class id 300 outside 0..9"),
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", (20, 20), classes=5), "classes must be an iterable"),  # type: ignore[arg-type]
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", (0, 5)), "shape 0x5 invalid"),
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", (2.5, 5)), "shape rows must be an integer"),  # type: ignore[arg-type]
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", "ab"), "shape rows must be an integer"),  # type: ignore[arg-type]
        (lambda: wire.decode(b"\x11\x00\x00\x01\x00\x01\x01", (20, 20), version=3), "version 3 unsupported"),
        (lambda: wire.decode("11000001"), "expected bytes, got str"),  # type: ignore[arg-type]
        (lambda: wire.encode_delta(0, 1, [1.5], [1], 400), "cells must be integers"),  # type: ignore[list-item]
        (lambda: wire.encode_delta(0, 1, [1], [1], 0), "n_cells must be >= 1"),
        (lambda: wire.encode_delta(300, 1, [1], [1], 400), "sender id 300 out of range"),
        (lambda: wire.encode_delta(0, 1, [1], [1], 400, version=2, epoch=0), "epoch 0 out of range"),
        (lambda: wire.encode_ack(1, [(255, 1)]), r"ack record \(255, 1\) out of range"),
        (lambda: wire.encode_ack(1, [(1, 2, 3, 4)], version=2), "out of range"),
        (lambda: wire.encode_compact(0, 1, [1], [3], 16, 300), "num_classes <= 255"),
        (lambda: wire.compact_widths(16, 256), "num_classes <= 255"),
        (lambda: wire.max_message_bytes(10, (2, 2)), "unknown message type 10"),
        (lambda: wire.encode_done(0, 1, epoch=0), "epoch 0 out of range"),
        (lambda: wire._header(wire.DONE, 0, 1, 1), "does not exist in version 1"),
    ],
)
def test_invalid_arguments_raise_semcov_error(call, match):
    """Issue: decode with more than 255 classes raised IndexError."""
    with pytest.raises(SemcovError, match=match):
        call()


def _v2(kind, body=b"", sender=1, epoch=5):
    return bytes([(kind << 4) | 2, sender, 0, 1]) + epoch.to_bytes(4, "big") + body + bytes(16)


@pytest.mark.parametrize(
    "data, shape, offset",
    [  # one case per row of the spec's validation table, with the byte it names
        (b"", (20, 20), 0),
        (b"\x10\x00\x00\x01", (20, 20), 0),
        (b"\x02\x00\x00\x01", (20, 20), 0),
        (bytes([0x11, 0, 0, 1]) + bytes(3 * 400 + 1), (20, 20), 1204),
        (b"\x12\x00\x00\x01\x00\x00\x00", (20, 20), 7),
        (_v2(4)[:20], (20, 20), 20),
        (_v2(1, b"\x00\x01\x02", epoch=0), (20, 20), 4),
        (_v2(3, b"\x00\x01\x00\x01\x00", sender=3), (1, 1), 1),
        (_v2(4, sender=255), (20, 20), 1),
        (_v2(1), (20, 20), 8),
        (_v2(1, b"\x00\x01\x02\x00"), (20, 20), 11),
        (_v2(1, b"\x00\x01\x02\x01\x90\x02"), (20, 20), 11),
        (_v2(1, b"\x00\x01\x02\x00\x02\x0a"), (20, 20), 13),
        (_v2(1, b"\x00\x01\x02\x00\x01\x03"), (20, 20), 11),
        (_v2(2, b"\x00\x00\x00\x01\x02\x00\x00\x00\x01\x03"), (20, 20), 13),
        (_v2(6), (20, 20), 8),
        (_v2(6, b"\x00\x00\x00"), (20, 20), 10),
        (_v2(6, bytes([0b11001000, 0b00000000])), (20, 20), 8),
        (_v2(6, bytes([0b00000010, 0b11111000])), (20, 20), 9),
        (_v2(6, bytes([0b00000010, 0b00101000, 0b00010001, 0b00000000])), (20, 20), 9),
        (_v2(6, bytes([0b00000010, 0b00100000, 0b00000001])), (20, 20), 10),
        (_v2(6, bytes([0b01001001])), (2, 2), 8),
        (_v2(3, b"\x00\x01", sender=255), (1, 1), 10),
        (_v2(3, b"\x00\x00\x00\x01\x00", sender=255), (1, 1), 8),
        (_v2(3, b"\x00\x01\x00\x00\x00", sender=255), (1, 1), 10),
        (_v2(3, b"\x00\x02\x00\x01\x00\x00", sender=255), (1, 2), 8),
        (_v2(3, b"\x00\x01\x00\x01", sender=255), (1, 1), 12),
        (_v2(3, b"\x00\x01\x00\x02\x00\x0b", sender=255), (1, 2), 13),
        (_v2(7, b"\x00"), (20, 20), 8),
        (_v2(5, b"\x00\x00\x00\x00\x01\x00\x01", sender=255), (20, 20), 8),
        (_v2(5, b"\xff\x00\x00\x00\x01\x00\x01\x00", sender=255), (20, 20), 8),
        (_v2(5, b"\x02\x00\x00\x00\x01\x00\x01\x00" * 2, sender=255), (20, 20), 16),
        (_v2(5, b"\x02\x00\x00\x00\x01\x00\x01\x02", sender=255), (20, 20), 15),
    ],
)
def test_every_error_kind_names_its_byte(data, shape, offset):
    from semcov.sharing.fuzz import OracleReject, oracle_decode

    with pytest.raises(SemcovError, match=f"^wire: byte {offset}: "):
        wire.decode(data, shape)
    with pytest.raises(OracleReject) as e:  # the spec-level oracle names the same byte
        oracle_decode(data, shape, None, 10)
    assert e.value.offset == offset


def test_structure_aware_fuzz_agrees_with_the_spec_oracle():
    from semcov.sharing.fuzz import oracle_fuzz

    counts = oracle_fuzz(3000, seed=12)
    assert counts["inputs"] >= 3000 and counts["ok"] > 300 and counts["rejected"] > 1000


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_relay_encoder_writes_the_same_bytes(data):
    n = data.draw(st.sampled_from([1, 400, 65536, 90000]))
    k = data.draw(st.integers(1, min(n, 30)))
    cells = data.draw(st.lists(st.integers(0, n - 1), min_size=k, max_size=k, unique=True))
    classes = data.draw(st.lists(st.integers(-1, 254), min_size=k, max_size=k))
    v = data.draw(st.sampled_from([1, 2]))
    kw = {"version": v, "epoch": 5 if v == 2 else 0}
    assert wire.encode_validated_delta(255, 9, np.array(cells), np.array(classes), n, **kw) == wire.encode_delta(255, 9, cells, classes, n, **kw)
