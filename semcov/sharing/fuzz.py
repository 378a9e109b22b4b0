"""python -m semcov.sharing.fuzz [--runs N] [--engine atheris|mutate|oracle] [--seed S]

Fuzz the wire decoder against the spec (docs/wire_format.md):

- oracle (default): a structure-aware corpus — valid messages of every type of both versions, on
  grids from 1x1 to 300x300 and class tables dense and sparse, up to the longest valid message of
  each type — mutated (bit flips, truncation, insertion, splicing, field rewrites, length
  extension), and every input decoded twice: by `wire.decode` and by `oracle_decode`, an
  independent pure-Python decoder written from the spec's text (integers and bit strings, no numpy).
  Both must agree exactly: the same fields on acceptance, the same error byte offset on rejection.
- mutate: seeded mutations of valid messages, checking only that decoding raises nothing but
  SemcovError and returns messages satisfying the format's invariants.
- atheris: coverage-guided (libFuzzer) over raw bytes, with the oracle comparison; the first two
  bytes pick the receiver's grid and class table, the rest is the message.
"""

from __future__ import annotations

import argparse
import re
import sys
import time

from typing import Any

import numpy as np

SHAPES = [(20, 20), (1, 1), (3, 7), (256, 256), (300, 300), (2, 65535), (16, 16), (23, 23)]
TABLES = [(10, None), (1, None), (201, (0, 1, 2, 200)), (4, (0, 3)), (255, None), (128, (0, 127))]


class OracleReject(Exception):
    """The oracle's rejection: `offset` is the byte the spec names."""

    def __init__(self, offset: int, what: str):
        super().__init__(f"byte {offset}: {what}")
        self.offset = offset


def _be(b: bytes) -> int:
    v = 0
    for x in b:
        v = v * 256 + x
    return v


def _bitlen(x: int) -> int:
    n = 0
    while x:
        n += 1
        x //= 2
    return n


def oracle_max_len(kind: int, n: int, k: int, ver: int) -> int:
    """Longest valid message of a type, from the spec's "Limits" table."""
    h, t = (4, 0) if ver == 1 else (8, 16)
    if kind == 1:
        return h + 3 * min(n, 65536) + t
    if kind == 2:
        return h + 5 * n + t
    if kind == 6:
        ib, cb = max(1, _bitlen(n - 1)), max(1, _bitlen(k))
        w = max(8, ib + cb)
        return h + -(-(n * w) // 8) + t
    if kind == 3:
        return h + 4 + n + t
    if kind == 5:
        return h + (3 if ver == 1 else 8) * 255 + t
    return h + t


def _oracle_compact(body: bytes, h: int, n: int, k: int, ids: set[int]) -> dict[str, list[int]]:
    """The cells and classes of a DELTA_COMPACT body (bit by bit, as the spec words it)."""
    ib, cb = max(1, _bitlen(n - 1)), max(1, _bitlen(k))
    w = max(8, ib + cb)
    if not body:
        raise OracleReject(h, "no records")
    bits = "".join(format(x, "08b") for x in body)
    count = len(bits) // w
    if len(body) != -(-(count * w) // 8):
        raise OracleReject(h + len(body) - 1, "not whole records")
    cells, classes, seen = [], [], set()
    for j in range(count):
        rec = bits[j * w : (j + 1) * w]
        idx, cv, pad = int(rec[:ib], 2), int(rec[ib : ib + cb], 2), rec[ib + cb :]
        if idx >= n:
            raise OracleReject(h + (j * w) // 8, "index")
        if cv > k or (cv < k and cv not in ids):
            raise OracleReject(h + (j * w + ib) // 8, "class")
        if "1" in pad:
            raise OracleReject(h + (j * w + ib + cb) // 8, "padding in record")
        if idx in seen:
            raise OracleReject(h + (j * w) // 8, "repeat")
        seen.add(idx)
        cells.append(idx)
        classes.append(-1 if cv == k else cv)
    if "1" in bits[count * w :]:
        raise OracleReject(h + (count * w) // 8, "padding after records")
    return {"cells": cells, "classes": classes}


def _oracle_acks(body: bytes, h: int, ver: int) -> list[tuple[int, int, int, int]]:
    """The (robot, seq, epoch, flags) records of an ACK body."""
    rl = 3 if ver == 1 else 8
    if len(body) % rl:
        raise OracleReject(h + (len(body) // rl) * rl, "truncated ack")
    if len(body) // rl > 255:
        raise OracleReject(h + 255 * rl, "too many acks")
    acks, seen = [], set()
    for j in range(len(body) // rl):
        o = j * rl
        robot = body[o]
        if robot == 255:
            raise OracleReject(h + o, "robot 255")
        if robot in seen:
            raise OracleReject(h + o, "robot twice")
        seen.add(robot)
        if ver == 1:
            acks.append((robot, _be(body[o + 1 : o + 3]), 0, 0))
        else:
            if body[o + 7] & 0xFE:
                raise OracleReject(h + o + 7, "flags")
            acks.append((robot, _be(body[o + 5 : o + 7]), _be(body[o + 1 : o + 5]), body[o + 7]))
    return acks


def oracle_decode(data: bytes, shape: tuple[int, int], table: tuple[int, ...] | None, k: int) -> dict:
    """Decode `data` following docs/wire_format.md step by step (section "Validation"): returns the
    fields of an accepted message, raises OracleReject(offset) for a rejected one."""
    rows, cols = shape
    n = rows * cols
    ids = set(range(k)) if table is None else set(table)
    size = len(data)
    if size == 0:
        raise OracleReject(0, "empty")
    kind, ver = data[0] // 16, data[0] % 16
    if ver not in (1, 2):
        raise OracleReject(0, "version")
    if kind not in ((1, 2, 3, 4, 5, 6) if ver == 1 else (1, 2, 3, 4, 5, 6, 7, 8, 9)):
        raise OracleReject(0, "type")
    h, t = (4, 0) if ver == 1 else (8, 16)
    if kind not in (4, 7, 8, 9) and size > oracle_max_len(kind, n, k, ver):
        raise OracleReject(oracle_max_len(kind, n, k, ver), "too long")
    if size < h + t:
        raise OracleReject(size, "truncated header or tag")
    sender, seq = data[1], _be(data[2:4])
    epoch = _be(data[4:8]) if ver == 2 else 0
    if ver == 2 and epoch == 0 and kind not in (4, 8):
        raise OracleReject(4, "epoch 0")
    if kind in (3, 5, 9) and sender != 255:
        raise OracleReject(1, "sender")
    if kind in (4, 7, 8) and sender == 255:
        raise OracleReject(1, "sender")
    body = data[h : size - t]
    out = {"kind": kind, "version": ver, "sender": sender, "seq": seq, "epoch": epoch, "tag": data[size - t :] if t else b""}

    def cls_of(byte: int) -> int:
        return -1 if byte == 255 else byte

    if kind in (1, 2):
        width = 2 if kind == 1 else 4
        rl = width + 1
        limit = n
        if not body:
            raise OracleReject(h, "no records")
        if len(body) % rl:
            raise OracleReject(h + (len(body) // rl) * rl, "truncated record")
        cells, classes, seen = [], [], set()
        for j in range(len(body) // rl):
            o = j * rl
            idx, c = _be(body[o : o + width]), body[o + width]
            if idx >= limit:
                raise OracleReject(h + o, "index")
            if c != 255 and c not in ids:
                raise OracleReject(h + o + width, "class")
            if idx in seen:
                raise OracleReject(h + o, "repeat")
            seen.add(idx)
            cells.append(idx)
            classes.append(cls_of(c))
        return {**out, "cells": cells, "classes": classes}
    if kind == 6:
        return {**out, **_oracle_compact(body, h, n, k, ids)}
    if kind == 3:
        if len(body) < 4:
            raise OracleReject(size - t, "truncated dims")
        r, c = _be(body[0:2]), _be(body[2:4])
        if r == 0:
            raise OracleReject(h, "rows 0")
        if c == 0:
            raise OracleReject(h + 2, "cols 0")
        if (r, c) != (rows, cols):
            raise OracleReject(h, "shape")
        payload = body[4:]
        if len(payload) != r * c:
            raise OracleReject(h + 4 + min(len(payload), r * c), "snapshot length")
        for j, x in enumerate(payload):
            if x != 255 and x not in ids:
                raise OracleReject(h + 4 + j, "class")
        return {**out, "map": [cls_of(x) for x in payload]}
    if kind in (4, 7):
        if body:
            raise OracleReject(h, "body")
        return out
    if kind in (8, 9):  # HELLO: a 16-byte nonce; MISSION: nonce and 16-byte mission id
        want = 16 if kind == 8 else 32
        if len(body) != want:
            raise OracleReject(h + min(len(body), want), "fixed body length")
        return {**out, "nonce": bytes(body[:16]), "mission": bytes(body[16:])}
    return {**out, "acks": _oracle_acks(body, h, ver)}


_OFFSET = re.compile(r"^wire: byte (\d+): ")


def compare(data: bytes, shape, table, k: int) -> str:
    """Decode with both decoders; raise AssertionError on any disagreement. Returns "ok" or
    "rejected"."""
    from semcov.core.errors import SemcovError
    from semcov.sharing import wire

    want: dict[str, Any] | OracleReject
    try:
        want = oracle_decode(data, shape, table, k)
    except OracleReject as e:
        want = e
    try:
        got = wire.decode(data, shape, table, k)
    except SemcovError as e:
        m = _OFFSET.match(str(e))
        assert m is not None, f"error without a byte offset: {e}"
        assert isinstance(want, OracleReject), f"decoder rejected ({e}) what the oracle accepts: {data.hex()} {shape} {table}"
        assert int(m.group(1)) == want.offset, f"offsets differ: decoder {e}, oracle {want} for {data.hex()} {shape} {table}"
        return "rejected"
    assert not isinstance(want, OracleReject), f"decoder accepted what the oracle rejects ({want}): {data.hex()} {shape} {table}"
    head = (got.kind, got.version, got.sender, got.seq, got.epoch, got.tag)
    assert head == tuple(want[f] for f in ("kind", "version", "sender", "seq", "epoch", "tag")), (head, want)
    if got.kind in wire.DELTA_TYPES:
        assert got.cells.tolist() == want["cells"] and got.classes.tolist() == want["classes"]
    elif got.kind == wire.SNAPSHOT:
        assert got.classes.shape == tuple(shape) and got.classes.ravel().tolist() == want["map"]
    elif got.kind in (wire.HELLO, wire.MISSION):
        assert (got.nonce, got.mission) == (want["nonce"], want["mission"])
    elif got.kind == wire.ACK:
        recs = [(r, s, e, f) for (r, s), e, f in zip(got.acks, got.ack_epochs or [0] * len(got.acks), got.ack_flags or [0] * len(got.acks))]
        assert recs == want["acks"], (recs, want["acks"])
    return "ok"


def corpus(rng: np.random.Generator, shape, k: int, table) -> list[bytes]:
    """Valid messages of every type and both versions on this grid and table (tags are random
    bytes: the codec does not check them), one of them as long as the type allows."""
    from semcov.sharing import wire

    n = shape[0] * shape[1]
    ids = list(range(k)) if table is None else list(table)
    out = []
    for ver in (1, 2):
        kw = {"version": ver, "epoch": int(rng.integers(1, 1 << 32))} if ver == 2 else {"version": 1}
        tag = rng.integers(0, 256, size=16, dtype=np.uint8).tobytes() if ver == 2 else b""
        big = int(rng.random() < 0.1)
        m = n if big and n <= 70000 else int(rng.integers(1, min(n, 12) + 1))
        cells = rng.choice(n, size=m, replace=False)
        cls = rng.choice(ids + [-1], size=m)
        seq = int(rng.integers(65536))
        out.append(wire.encode_delta(int(rng.integers(256)), seq, cells, cls, n, **kw) + tag)  # DELTA or DELTA_WIDE
        other = 4 if n <= 1 << 16 else 2  # the other index width, which decoders accept on any grid
        few = cells[cells < 65536][:12] if other == 2 else cells[:12]
        if few.size:
            recs = b"".join(int(c).to_bytes(other, "big") + bytes([255 if x < 0 else int(x)]) for c, x in zip(few, cls[: few.size]))
            out.append(wire._header(wire.DELTA_WIDE if other == 4 else wire.DELTA, int(rng.integers(256)), seq, ver, kw.get("epoch", 0))
                       + recs + tag)
        out.append(wire.encode_compact(int(rng.integers(255)), seq, cells, cls, n, k, **kw) + tag)
        if n <= 1 << 17:
            out.append(wire.encode_snapshot(255, seq, rng.choice(ids + [-1], size=shape), **kw) + tag)
        out.append(wire.encode_resync(int(rng.integers(255)), seq, **kw) + tag)
        acked = rng.choice(255, size=int(rng.integers(0, 6)), replace=False)
        if ver == 1:
            out.append(wire.encode_ack(seq, [(int(r), int(rng.integers(65536))) for r in acked], **kw))
        else:
            out.append(wire.encode_ack(seq, [(int(r), int(rng.integers(65536)), int(rng.integers(1 << 32)), int(rng.integers(2))) for r in acked],
                                       **kw) + tag)
            out.append(wire.encode_done(int(rng.integers(255)), seq, epoch=kw["epoch"]) + tag)
            out.append(wire.encode_hello(int(rng.integers(255)), rng.bytes(16), epoch=int(rng.integers(2)) * kw["epoch"]) + tag)
            out.append(wire.encode_mission(seq, rng.bytes(16), rng.bytes(16), epoch=kw["epoch"]) + tag)
    return out


def mutate(rng: np.random.Generator, base: bytes, others: list[bytes]) -> bytes:
    """One structure-aware mutation of `base`."""
    data = bytearray(base)
    op = int(rng.integers(9))
    if op == 0 and data:
        data[int(rng.integers(len(data)))] ^= 1 << int(rng.integers(8))
    elif op == 1:
        data = data[: int(rng.integers(len(data) + 1))]
    elif op == 2:
        pos = int(rng.integers(len(data) + 1))
        data[pos:pos] = rng.integers(0, 256, size=int(rng.integers(1, 6)), dtype=np.uint8).tobytes()
    elif op == 3 and data:
        data[int(rng.integers(len(data)))] = int(rng.integers(256))
    elif op == 4 and others:
        other = others[int(rng.integers(len(others)))]
        cut = int(rng.integers(len(data) + 1))
        data = data[:cut] + other[int(rng.integers(len(other) + 1)) :]
    elif op == 5 and data:  # rewrite the type / version nibble
        data[0] = (int(rng.integers(11)) << 4) | int(rng.choice([1, 2, 0, 3, 15]))
    elif op == 6 and len(data) > 1:  # rewrite the sender
        data[1] = int(rng.choice([0, 1, 254, 255]))
    elif op == 7:  # extend past the longest valid message
        data += bytes(int(rng.integers(1, 64)))
    elif op == 8 and len(data) >= 8:  # epoch 0
        data[4:8] = bytes(4)
    return bytes(data)


def oracle_fuzz(runs: int, seed: int) -> dict:
    """`runs` inputs compared against the oracle; returns counts (raises AssertionError on a
    disagreement)."""
    rng = np.random.default_rng(seed)
    counts = {"inputs": 0, "ok": 0, "rejected": 0}
    while counts["inputs"] < runs:
        shape = SHAPES[int(rng.integers(len(SHAPES)))]
        k, table = TABLES[int(rng.integers(len(TABLES)))]
        base = corpus(rng, shape, k, table)
        for msg in base:
            for j in range(20):
                if len(msg) > 20_000 and j > 2:  # big valid ones: few mutations (the oracle is slow)
                    break
                data = msg if j == 0 else mutate(rng, msg, base)
                counts[compare(data, shape, table, k)] += 1
                counts["inputs"] += 1
    return counts


def _check(data: bytes, shape) -> None:
    from semcov.core.errors import SemcovError
    from semcov.sharing import wire

    try:
        m = wire.decode(data, shape)
    except SemcovError:
        return
    n = shape[0] * shape[1]
    if m.kind in wire.DELTA_TYPES:
        assert m.cells.size >= 1 and m.cells.max() < n and m.cells.min() >= 0
        assert np.unique(m.cells).size == m.cells.size
        assert ((m.classes >= -1) & (m.classes <= 9)).all()
    elif m.kind == wire.SNAPSHOT:
        assert m.classes.shape == tuple(shape)


def mutate_fuzz(runs: int, seed: int) -> int:
    """Run `runs` mutated inputs; returns the number run."""
    rng = np.random.default_rng(seed)
    done = 0
    while done < runs:
        shape = SHAPES[int(rng.integers(len(SHAPES)))]
        base = corpus(rng, shape, 10, None)
        for msg in base:
            for _ in range(50):
                _check(mutate(rng, msg, base), shape)
                done += 1
    return done


def atheris_fuzz(runs: int, seed: int) -> None:
    """Coverage-guided fuzzing with atheris for `runs` inputs (exits the process when done)."""
    import atheris

    with atheris.instrument_imports():
        from semcov.sharing import wire  # noqa: F401

    def one(data: bytes) -> None:
        if len(data) < 2:
            return
        k, table = TABLES[data[1] % len(TABLES)]
        compare(data[2:], SHAPES[data[0] % len(SHAPES)], table, k)

    atheris.Setup([sys.argv[0], f"-runs={runs}", f"-seed={seed + 1}", "-max_len=2048", "-print_final_stats=1"], one)
    atheris.Fuzz()


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m semcov.sharing.fuzz", description=__doc__.split("\n\n")[1])
    p.add_argument("--runs", type=int, default=100_000)
    p.add_argument("--engine", choices=["atheris", "mutate", "oracle"], default="oracle")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    t0 = time.perf_counter()
    if args.engine == "atheris":
        atheris_fuzz(args.runs, args.seed)
        return 0
    if args.engine == "mutate":
        n = mutate_fuzz(args.runs, args.seed)
        print(f"mutate fuzz: {n} inputs, no crash, {time.perf_counter() - t0:.1f} s")
        return 0
    c = oracle_fuzz(args.runs, args.seed)
    print(f"oracle fuzz: {c['inputs']} inputs ({c['ok']} accepted, {c['rejected']} rejected), decoder and spec oracle agree, "
          f"{time.perf_counter() - t0:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
