"""MovingAI grid maps (`.map`, the format of the grid-based path-planning benchmarks) as semcov maps.

A `.map` file is a four-line header and then the rows of the map, one character per cell:

    type octile
    height 3
    width 5
    map
    ..@..
    .T@W.
    ..G..

The first map line is the top of the map: MovingAI's y grows downwards, as semcov's row index, so
MovingAI cell (x, y) is semcov cell (row = y, col = x) and row 0 is the north edge of the semcov
world (x east along the columns, `cell_size_m` metres per cell from the world file).

Symbols become class ids of the world's class table through a table (class ids of the default
10-class taxonomy, `semcov.core.taxonomy`):

    symbol  MovingAI meaning                       default class
    .       passable terrain                       6 clear_road
    G       passable terrain                       6 clear_road
    S       swamp, passable from regular terrain   6 clear_road
    @       out of bounds / obstacle               -1 unknown (no robot enters it, never covered)
    O       out of bounds                          -1 unknown (no robot enters it, never covered)
    T       trees, not passable                    1 building_no_damage
    W       water, not passable from terrain       0 water

Out of bounds is an obstacle for every robot: `@` and `O` become unknown cells, which no capability
set admits and which the capability-blind baselines leave out of their terrain graph too (they plan
on every known cell, `semcov.planning.baselines.common.terrain_graph`), so no planner plans through them,
and they are outside the coverage denominator. A class id would not do that: the blind baselines
walk every known class. The default keeps MovingAI's passability for the default `ground` profile
(classes 6, 7, 8): the passable symbols land on 6, `T` and `W` on classes a ground robot does not
enter and a UAV flies over (1 and 0). Semcov's own tree class 8 is walked under by the default
ground profile, so trees map to 1 unless the world asks for `T: tree`. Any symbol, including ones
outside the table, can be (re)mapped in the world file, by class id, class name or `unknown`; e.g.
walls a UAV may fly over:

    map:
      movingai: {path: maps/den009d.map, classes: {T: tree, W: 0, "@": building_no_damage}}
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Mapping

import numpy as np

from semcov.core.errors import SemcovError
from semcov.core.taxonomy import UNKNOWN, Taxonomy

DEFAULT_SYMBOLS: dict[str, int] = {".": 6, "G": 6, "S": 6, "@": UNKNOWN, "O": UNKNOWN, "T": 1, "W": 0}
"""MovingAI symbol -> class id of the default taxonomy (see the module docstring)."""

HEADER_KEYS = ("type", "height", "width")

MAX_MAP_BYTES = 64 << 20
"""Largest `.map` file `read_map` reads, bytes (a world run bounds it further by its cell budget)."""


def parse_map(text: str, where: str = "map") -> np.ndarray:
    """The (height, width) array of one-character symbols (dtype '<U1') of a `.map` file's text.

    Accepts LF or CRLF line ends, header keys in any letter case, and blank lines after the rows.
    Raises SemcovError naming the line for a missing or malformed header, a type other than
    octile, a row count or row length that differs from the header."""
    lines = text.replace("\r\n", "\n").replace("\r", "\n").split("\n")
    header: dict[str, str] = {}
    i = 0
    while i < len(lines) and lines[i].strip().lower() != "map":
        line = lines[i].strip()
        if line:
            key, _, value = line.partition(" ")
            key = key.lower()
            if key not in HEADER_KEYS:
                raise SemcovError(f"{where}: line {i + 1}: expected one of {', '.join(HEADER_KEYS)} or 'map' in the header, got {line!r}")
            header[key] = value.strip()
        i += 1
    if i == len(lines):
        raise SemcovError(f"{where}: no 'map' line: not a MovingAI map (type octile / height H / width W / map, then the rows)")
    missing = [k for k in HEADER_KEYS if k not in header]
    if missing:
        raise SemcovError(f"{where}: header lacks {', '.join(missing)} (expected type octile / height H / width W / map)")
    if header["type"].lower() != "octile":
        raise SemcovError(f"{where}: type {header['type']!r} is not supported; expected 'octile'")
    dims = {}
    for key in ("height", "width"):
        try:
            dims[key] = int(header[key])
        except ValueError:
            raise SemcovError(f"{where}: {key} {header[key]!r} is not an integer") from None
        if dims[key] <= 0:
            raise SemcovError(f"{where}: {key} must be positive, got {dims[key]}")
    height, width = dims["height"], dims["width"]
    rows = lines[i + 1 :]
    while rows and not rows[-1].strip():
        rows.pop()
    if len(rows) != height:
        raise SemcovError(f"{where}: header says height {height} but {len(rows)} map rows follow")
    for k, row in enumerate(rows):
        if len(row) != width:
            raise SemcovError(f"{where}: line {i + 2 + k} (map row {k}) has {len(row)} cells, the header says width {width}")
    return np.array([list(row) for row in rows], dtype="<U1").reshape(height, width)


def read_map(path: str | Path) -> np.ndarray:
    """The symbol array of the `.map` file at `path` (see `parse_map`)."""
    path = Path(path)
    try:
        st = os.stat(path)
        if not stat.S_ISREG(st.st_mode):  # a FIFO blocks, /dev/zero never ends
            raise SemcovError(f"{path}: a MovingAI map must be a regular file, not a directory, FIFO or device")
        if st.st_size > MAX_MAP_BYTES:
            raise SemcovError(f"{path}: a MovingAI map of {st.st_size} bytes, over the limit of {MAX_MAP_BYTES}")
        text = path.read_text(encoding="ascii")
    except FileNotFoundError:
        raise SemcovError(f"{path}: MovingAI map not found") from None
    except (OSError, UnicodeDecodeError, ValueError) as e:  # ValueError: a NUL byte in the path
        raise SemcovError(f"{path}: cannot read a MovingAI map ({str(e)[:200]})") from None
    return parse_map(text, str(path))


def symbol_table(overrides: Mapping[str, int | str], taxonomy: Taxonomy, where: str = "map.movingai.classes") -> dict[str, int]:
    """DEFAULT_SYMBOLS with `overrides` applied: symbol -> class id (-1 unknown). An override is a
    class id of `taxonomy`, a class name of it, or "unknown"/-1."""
    names = {c.name: c.id for c in taxonomy.classes}
    table = dict(DEFAULT_SYMBOLS)
    for symbol, value in overrides.items():
        if len(symbol) != 1 or symbol.isspace():
            raise SemcovError(f"{where}: key {symbol!r} must be one map character")
        if isinstance(value, str):
            if value == "unknown":
                cls = UNKNOWN
            elif value in names:
                cls = names[value]
            else:
                raise SemcovError(f"{where}.{symbol}: class {value!r} is not in the class table; expected one of {sorted(names)} or 'unknown'")
        else:
            cls = int(value)
            if cls != UNKNOWN and cls not in taxonomy.ids:
                raise SemcovError(f"{where}.{symbol}: class id {cls} is not in the class table {sorted(taxonomy.ids)} (-1 is unknown)")
        table[symbol] = cls
    return table


def classes_of(symbols: np.ndarray, table: Mapping[str, int], where: str = "map.movingai") -> np.ndarray:
    """(H, W) int16 class ids of a symbol array through `table`; a symbol outside it raises
    SemcovError naming the symbol, its count and its first cell (row, col)."""
    out = np.full(symbols.shape, UNKNOWN, dtype=np.int16)
    done = np.zeros(symbols.shape, dtype=bool)
    for symbol, cls in table.items():
        hit = symbols == symbol
        out[hit] = cls
        done |= hit
    if not done.all():
        bad = sorted(set(symbols[~done].tolist()))
        r, c = (int(v) for v in np.argwhere(symbols == bad[0])[0])
        raise SemcovError(
            f"{where}: symbol {bad[0]!r} ({int((symbols == bad[0]).sum())} cells, first at row {r}, col {c}) has no class; "
            f"known symbols {''.join(sorted(table))}; map it with classes: {{{bad[0]!r}: <class id or name>}}"
            + (f" (also unmapped: {''.join(bad[1:])!r})" if len(bad) > 1 else "")
        )
    return out


def load_movingai(file: Path, overrides: Mapping[str, int | str], taxonomy: Taxonomy) -> np.ndarray:
    """Class ids (H, W) of the `.map` file `file`, its symbols mapped by DEFAULT_SYMBOLS with
    `overrides` (symbol -> class id, class name or "unknown") applied over it."""
    table = symbol_table(overrides, taxonomy)
    try:
        symbols = read_map(file)
    except SemcovError as e:
        raise SemcovError(f"map.movingai.path: {e}") from None
    return classes_of(symbols, table)


def write_map(path: str | Path, symbols: np.ndarray) -> None:
    """Write a (height, width) array of one-character symbols as a `.map` file (type octile)."""
    symbols = np.asarray(symbols)
    if symbols.ndim != 2 or symbols.size == 0:
        raise SemcovError(f"movingai: expected a non-empty 2-D symbol array, got shape {symbols.shape}")
    height, width = symbols.shape
    rows = ["".join(row) for row in symbols.tolist()]
    Path(path).write_text(f"type octile\nheight {height}\nwidth {width}\nmap\n" + "\n".join(rows) + "\n", encoding="ascii")
