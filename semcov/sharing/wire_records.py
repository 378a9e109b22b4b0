"""Validation of a wire message's records (`semcov.sharing.wire`): chunked, in record order, with
the first bad record named by its byte offset; repeated cells found in bounded memory."""

from __future__ import annotations

from typing import Callable

import numpy as np

from semcov.core.errors import SemcovError

UNKNOWN_BYTE = 255  # the class byte of an unknown cell (class -1)
CHUNK = 4096  # records validated per step (bounds the decoder's working set)
NARROW_LIMIT = 1 << 16  # cells addressable by the 2-byte index


def _fail(offset: int, what: str) -> SemcovError:
    return SemcovError(f"wire: byte {offset}: {what}")


def _bit_fields(raw: np.ndarray, offsets: np.ndarray, wb: int, lanes: np.ndarray) -> np.ndarray:
    """uint64 values of the wb-bit fields (wb <= 40) starting at bit `offsets` of `raw` (MSB first)."""
    start = offsets >> np.uint64(3)
    shift = offsets & np.uint64(7)
    pos = start[:, None] + lanes[None, :]
    last = np.uint64(raw.size - 1)
    got = raw[np.minimum(pos, last).astype(np.int64)].astype(np.uint64)
    got[pos > last] = 0
    window = np.zeros(offsets.size, dtype=np.uint64)
    for j in range(8):
        window = (window << np.uint64(8)) | got[:, j]
    return (window >> (np.uint64(64 - wb) - shift)) & np.uint64((1 << wb) - 1)


def _records(n: int, limit: int, budget: int, cls_dtype: type,
             fields: Callable[[int, int], tuple[np.ndarray, np.ndarray, tuple[np.ndarray, ...]]],
             where: Callable[[int, int], int], what: Callable[[int, int], str], chunk: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate and convert n delta records, `chunk` at a time, in record order.

    fields(a, b) -> (cell indices, class bytes, masks): one boolean mask per field in field order
    (index, class[, padding]) marking bad records a..b-1. The first failing record is reported:
    its first bad field, or, if its fields are all valid, a cell named by an earlier record."""
    cells = np.empty(n, dtype=np.uint16 if limit <= NARROW_LIMIT else np.uint32)
    cls: np.ndarray = np.empty(n, dtype=cls_dtype)
    rep = _Repeats(n, limit, budget)
    for a in range(0, n, chunk):
        b = min(n, a + chunk)
        c, k, masks = fields(a, b)
        firsts = [(int(np.argmax(m)), f) for f, m in enumerate(masks) if m.any()]
        bad = min(firsts) if firsts else None
        end = b if bad is None else a + bad[0]
        cells[a:end] = c[: end - a]
        j = rep.check(a, cells[a:end], cells, bad is not None)
        if j is not None:
            raise _fail(where(j, 0), f"record {j}: cell index {int(cells[j])} repeated; a delta names each cell once")
        if bad is not None:
            raise _fail(where(a + bad[0], bad[1]), what(a + bad[0], bad[1]))
        cls[a:b] = _class_values(k, cls_dtype)
    j = rep.finish(cells)
    if j is not None:
        raise _fail(where(j, 0), f"record {j}: cell index {int(cells[j])} repeated; a delta names each cell once")
    return cells, cls


class _Repeats:
    """Finds the first record whose cell an earlier record named, chunk by chunk: a packed bitmap
    of the grid (n_cells / 8 bytes) when that is no larger than the message, else one sorted copy
    of the cells once every record's fields are valid (or up to the first invalid one)."""

    def __init__(self, n: int, n_cells: int, budget: int):
        self.small = n <= CHUNK
        self.bits = np.zeros((n_cells + 7) // 8, dtype=np.uint8) if not self.small and (n_cells + 7) // 8 <= budget else None

    def check(self, a: int, chunk: np.ndarray, cells: np.ndarray, stopping: bool) -> int | None:
        """First repeat among the records before a + len(chunk), absolute index (`stopping`: the
        next record has an invalid field, so no later chunk follows)."""
        if self.small:
            return first_repeat(cells[: a + chunk.size])
        if self.bits is None:
            return first_repeat(cells[: a + chunk.size], sort=True) if stopping else None
        c = chunk.astype(np.int64)
        byte, bit = c >> 3, (np.uint8(1) << (c & 7).astype(np.uint8))
        hit = (self.bits[byte] & bit) != 0
        cand = [x for x in (first_repeat(chunk), int(np.argmax(hit)) if hit.any() else None) if x is not None]
        np.bitwise_or.at(self.bits, byte, bit)
        return a + min(cand) if cand else None

    def finish(self, cells: np.ndarray) -> int | None:
        """After the last chunk: the first repeat of the whole delta (sorted mode only)."""
        if self.small or self.bits is not None:
            return None
        return first_repeat(cells, sort=True)


def first_repeat(cells: np.ndarray, sort: bool = False) -> int | None:
    """Index of the first entry of `cells` equal to an earlier entry, or None (sort=True: with one
    sorted copy of `cells` and chunked scans instead of np.unique's index arrays)."""
    n = cells.size
    if n <= 1:
        return None
    if not sort:
        _, first = np.unique(cells, return_index=True)
        if first.size == n:
            return None
        rep = np.ones(n, dtype=bool)
        rep[first] = False
        return int(np.argmax(rep))
    s = np.sort(cells)
    dup = []
    for a in range(0, n - 1, CHUNK):
        hi, lo = s[a + 1 : a + 1 + CHUNK], s[a : a + CHUNK]
        eq = hi == lo[: hi.size]
        if eq.any():
            dup.append(np.unique(hi[eq]))
    del s
    if not dup:
        return None
    values = np.unique(np.concatenate(dup))
    seen: set[int] = set()
    for a in range(0, n, CHUNK):
        c = cells[a : a + CHUNK]
        for k in np.flatnonzero(np.isin(c, values)).tolist():
            v = int(c[k])
            if v in seen:
                return a + k
            seen.add(v)
    return None


def _class_values(cbytes: np.ndarray, dtype) -> np.ndarray:
    """Class bytes -> class ids (255 -> -1) in `dtype`."""
    if dtype == np.int8:
        return cbytes.view(np.int8)  # 255 reads as -1, ids <= 126 unchanged
    out = cbytes.astype(np.int16)
    out[cbytes == UNKNOWN_BYTE] = -1
    return out


def _valid_list(valid: np.ndarray) -> str:
    ids = [i for i in np.nonzero(valid)[0].tolist() if i != UNKNOWN_BYTE]
    return f"{ids} or 255 (unknown)"
