"""Wire codec: paper encoding byte by byte, round trips, malformed input rejected (hypothesis fuzz)."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from semcov.errors import SemcovError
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
