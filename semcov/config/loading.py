"""The one loading path for files a world names: limits, file checks, a strict YAML loader.

Every file a world file points at (the world file itself, `.npy` arrays, label masks, aerial
images, MovingAI `.map` files, weights, key files) is checked here before it is read: a plain
regular file (not a FIFO, a device such as /dev/zero, a directory), no NUL byte in its path, and no
larger than a documented limit. Text is decoded as UTF-8 with an error naming the byte offset.

YAML is read by `safe_yaml`: PyYAML's safe loader with

- duplicate mapping keys refused (the second `robots:` would otherwise replace the first),
- at most `Limits.yaml_aliases` alias uses and `Limits.yaml_nodes` nodes once aliases are
  expanded (an alias bomb expands exponentially),
- nesting at most `Limits.yaml_depth` collections deep (PyYAML's composer recurses),
- only the tags of plain data: str, int, float, bool, null, seq, map (no `!!binary`, `!!set`,
  `!!omap`, `!!timestamp`, python tags); dates stay strings,
- integers within int64 (a 5,000-digit literal is refused before Python parses it).

Size budgets (`Limits`) bound what a world may make the process allocate: grid cells, image pixels
(read from the PNG/TIFF/BMP header, not the pixels), `.npy` headers (shape and dtype, before the
array is read). `python -m semcov.run --max-cells N --max-pixels N --max-file-mb N` overrides them
for a machine that has the memory. Limits travel as a value (`Limits`), never as global state.
"""

from __future__ import annotations

import contextlib
import math
import os
import stat
import struct
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from semcov.core.errors import SemcovError

__all__ = ["Limits", "DEFAULT_LIMITS", "check_file", "read_bytes", "read_text", "safe_yaml", "load_yaml_file",
           "image_size", "shorten", "check_image", "npy_header", "load_npy", "abbreviate", "native_stderr", "NativeOutput"]

INT64_MAX = 2**63 - 1


@dataclass(frozen=True)
class Limits:
    """Size budgets of one run (defaults: `DEFAULT_LIMITS`; `semcov.run` flags override them).

    Attributes:
        world_bytes: largest world file (or key file) read, bytes.
        file_bytes: largest data file (`.npy`, mask, image, `.map`, weights) read, bytes.
        cells: most grid cells (rows x cols) of any map source.
        pixels: most pixels of a label mask, aerial image or generated scene (rows x cols x ppc^2).
        pixels_per_cell: largest `map.scene.pixels_per_cell`.
        yaml_depth: deepest nesting of YAML collections.
        yaml_aliases: most alias uses (`*name`) in one YAML document.
        yaml_nodes: most YAML nodes once aliases are expanded (16 characters of text count as one).
        mission_ticks: most observation periods (ticks of 1 / sharing.f_hz) a closed-loop
            mission may run: its longest possible simulated time (the loop's cap: three times
            the cells at sharing.speed_cells_per_s plus the last truth event, faults.until_s and
            60 s, or sharing.max_time_s) times f_hz.
    """

    world_bytes: int = 4 << 20
    file_bytes: int = 512 << 20
    cells: int = 250_000
    pixels: int = 16_000_000
    pixels_per_cell: int = 64
    yaml_depth: int = 64
    yaml_aliases: int = 100
    yaml_nodes: int = 1_000_000
    mission_ticks: int = 30_000


DEFAULT_LIMITS = Limits()


def abbreviate(value: Any, width: int = 80) -> str:
    """A repr of `value` of at most about `width` characters (containers and strings cut with ...)."""
    import reprlib

    r = reprlib.Repr()
    r.maxstring = r.maxother = max(12, width // 2)
    r.maxlist = r.maxtuple = r.maxdict = r.maxset = 6
    r.maxlevel = 3
    r.maxlong = 40
    try:
        text = r.repr(value)
    except Exception:  # a value whose repr fails
        text = f"<{type(value).__name__}>"
    return text if len(text) <= width else text[: width - 3] + "..."


def shorten(text: str, width: int = 200) -> str:
    """Plain `text` cut to at most `width` characters (the cut marked with ...)."""
    return text if len(text) <= width else text[: width - 3] + "..."


def _path_text(path: str | Path) -> str:
    return shorten(os.fspath(path), 160)


def check_file(path: str | Path, where: str, max_bytes: int, what: str = "file") -> int:
    """Check that `path` names a regular file of at most `max_bytes` bytes; return its size.

    Raises SemcovError naming `where` for a NUL byte in the path, a missing file, a directory, a
    FIFO, a device (e.g. /dev/zero) or another special file, and a file over the limit. Symbolic
    links are followed (their target is checked)."""
    text = os.fspath(path)
    if "\x00" in text:
        raise SemcovError(f"{where}: the path {abbreviate(text)} contains a NUL byte")
    shown = _path_text(text)
    at = f"{where}: {what}" if where in (text, shown) else f"{where}: {shown}: {what}"
    try:
        st = os.stat(text)
    except FileNotFoundError:
        raise SemcovError(f"{at} not found") from None
    except (OSError, ValueError) as e:
        raise SemcovError(f"{at} cannot be read ({getattr(e, 'strerror', None) or e})") from None
    if stat.S_ISDIR(st.st_mode):
        raise SemcovError(f"{at} is a directory; expected a regular file")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(
            st.st_mode) else "a socket" if stat.S_ISSOCK(st.st_mode) else "a special file"
        raise SemcovError(f"{at} is {kind}; expected a regular file")
    if st.st_size > max_bytes:
        raise SemcovError(f"{at} has {st.st_size} bytes, over the limit of {max_bytes} "
                          "(raise it with --max-file-mb if this machine has the memory)")
    return int(st.st_size)


def read_bytes(path: str | Path, where: str, max_bytes: int, what: str = "file") -> bytes:
    """The bytes of a regular file of at most `max_bytes` bytes (`check_file`), read with a bound
    (a file that grows between the check and the read is refused, not read without end)."""
    check_file(path, where, max_bytes, what)
    try:
        with open(os.fspath(path), "rb") as f:
            data = f.read(max_bytes + 1)
    except OSError as e:
        raise SemcovError(f"{where}: cannot read {what} {_path_text(path)} ({e.strerror})") from None
    if len(data) > max_bytes:
        raise SemcovError(f"{where}: {what} {_path_text(path)} is over the limit of {max_bytes} bytes")
    return data


def decode_utf8(data: bytes, where: str, what: str = "file") -> str:
    """`data` decoded as UTF-8 (a leading BOM dropped); SemcovError naming the first bad byte, and
    recognising gzip, UTF-16 and UTF-32 files for what they are."""
    if data[:2] == b"\x1f\x8b":
        raise SemcovError(f"{where}: the {what} is gzip-compressed; expected UTF-8 text (decompress it first)")
    if data[:4] in (b"\xff\xfe\x00\x00", b"\x00\x00\xfe\xff"):
        raise SemcovError(f"{where}: the {what} is UTF-32 text; expected UTF-8 (re-save it as UTF-8)")
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):
        raise SemcovError(f"{where}: the {what} is UTF-16 text; expected UTF-8 (re-save it as UTF-8)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as e:
        line = data[: e.start].count(b"\n") + 1
        raise SemcovError(f"{where}: the {what} is not UTF-8 text: byte 0x{data[e.start]:02x} at offset {e.start} "
                          f"(line {line}) ({e.reason})") from None
    return text[1:] if text.startswith("\ufeff") else text


def read_text(path: str | Path, where: str, max_bytes: int, what: str = "file") -> str:
    """A regular file of at most `max_bytes` bytes read as UTF-8 text (`read_bytes`, `decode_utf8`)."""
    return decode_utf8(read_bytes(path, where, max_bytes, what), where, what)


# ---------------------------------------------------------------------------------------------- YAML

_PLAIN_TAGS = frozenset({"tag:yaml.org,2002:" + t for t in ("str", "int", "float", "bool", "null", "seq", "map")})
_MERGE = "tag:yaml.org,2002:merge"


def _mark(node_or_mark: Any) -> str:
    mark = getattr(node_or_mark, "start_mark", node_or_mark)
    return f"line {mark.line + 1}, column {mark.column + 1}" if mark is not None else "somewhere"


class _Refused(Exception):
    """A limit of the strict loader, raised from inside PyYAML and turned into SemcovError."""


def _short_tag(tag: str) -> str:
    return "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag


def _base_loader() -> type:
    """PyYAML's Python composer, safe constructor and resolver over libyaml's event parser where
    PyYAML has it (about 8x faster than the pure-Python parser), else the pure-Python SafeLoader."""
    try:
        from yaml._yaml import CParser
    except ImportError:  # PyYAML built without libyaml
        return yaml.SafeLoader
    from yaml.composer import Composer
    from yaml.constructor import SafeConstructor
    from yaml.resolver import Resolver

    class EventLoader(Composer, CParser, SafeConstructor, Resolver):  # type: ignore[misc]
        def __init__(self, stream: str):
            CParser.__init__(self, stream)
            SafeConstructor.__init__(self)
            Resolver.__init__(self)
            Composer.__init__(self)

    return EventLoader


_BASE = _base_loader()


def _strict_loader(limits: Limits) -> type:
    """A loader class with `limits` (a class per call: the counters live on the instance)."""

    class StrictLoader(_BASE):  # type: ignore[valid-type, misc]
        yaml_implicit_resolvers = {
            first: [(tag, rx) for tag, rx in resolvers if tag != "tag:yaml.org,2002:timestamp"]
            for first, resolvers in yaml.resolver.Resolver.yaml_implicit_resolvers.items()
        }

        def __init__(self, stream: str):
            super().__init__(stream)
            self._depth = 0
            self._aliases = 0

        def compose_node(self, parent: Any, index: Any) -> Any:  # type: ignore[override]
            if self.check_event(yaml.AliasEvent):
                self._aliases += 1
                if self._aliases > limits.yaml_aliases:
                    raise _Refused(f"more than {limits.yaml_aliases} aliases (*name) at {_mark(self.peek_event())}; "
                                   "write the values out")
                return super().compose_node(parent, index)
            collection = self.check_event(yaml.SequenceStartEvent) or self.check_event(yaml.MappingStartEvent)
            if collection:
                self._depth += 1
                if self._depth > limits.yaml_depth:
                    raise _Refused(f"nesting deeper than {limits.yaml_depth} levels at {_mark(self.peek_event())}")
            try:
                node = super().compose_node(parent, index)
            finally:
                if collection:
                    self._depth -= 1
            if node.tag not in _PLAIN_TAGS and not (node.tag == _MERGE and isinstance(node, yaml.ScalarNode)):
                raise _Refused(f"unexpected tag {_short_tag(node.tag)} at {_mark(node)}; a world file holds plain "
                               "data only (strings, numbers, booleans, null, lists, mappings)")
            return node

        def construct_mapping(self, node: Any, deep: bool = False) -> Any:  # type: ignore[override]
            seen: dict[Any, Any] = {}
            for key_node, _ in node.value:
                if key_node.tag == _MERGE:
                    continue
                key = self.construct_object(key_node, deep=True)
                try:
                    hash(key)
                except TypeError:
                    raise _Refused(f"a mapping key at {_mark(key_node)} is a list or mapping; expected a scalar") from None
                if key in seen:
                    raise _Refused(f"duplicate key {abbreviate(key, 60)} at {_mark(key_node)} (first at "
                                   f"{_mark(seen[key])}); the second would silently replace the first")
                seen[key] = key_node
            return super().construct_mapping(node, deep=deep)

        def construct_yaml_int(self, node: Any) -> int:
            text = str(node.value).replace("_", "").strip().lstrip("+-")
            if len(text) > 40:
                raise _Refused(f"integer literal of {len(text)} digits at {_mark(node)}; expected an integer within int64")
            value = super().construct_yaml_int(node)
            if not -INT64_MAX - 1 <= value <= INT64_MAX:
                raise _Refused(f"integer {abbreviate(value, 40)} at {_mark(node)} is outside int64 (|value| < 2**63)")
            return value

    StrictLoader.add_constructor("tag:yaml.org,2002:int", StrictLoader.construct_yaml_int)
    return StrictLoader


def _expanded_nodes(root: Any, limit: int) -> int:
    """Size of the document with every alias expanded (shared subtrees counted once per use), in
    nodes plus one per 16 characters of scalar text (a long string aliased many times is as large
    as many values), saturating past `limit`; iterative, memoised on node identity."""
    size: dict[int, int] = {}
    stack: list[tuple[Any, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        if id(node) in size:
            continue
        children = ([] if isinstance(node, yaml.ScalarNode) else
                    [c for kv in node.value for c in kv] if isinstance(node, yaml.MappingNode) else list(node.value))
        if done:
            own = 1 + (len(node.value) // 16 if isinstance(node, yaml.ScalarNode) else 0)
            total = own + sum(size[id(c)] for c in children)
            size[id(node)] = min(total, limit + 1)
            continue
        stack.append((node, True))
        stack.extend((c, False) for c in children if id(c) not in size)
    return size[id(root)]


class _NotPlain(Exception):
    """The fast path met something only the full strict loader decides (see `_plain_document`)."""


_SCALAR_TAGS = frozenset({"tag:yaml.org,2002:" + t for t in ("str", "int", "float", "bool", "null")})


def _plain_document(loader: Any, limits: Limits) -> Any:
    """The document of `loader`'s stream built straight from its parser events, for the common
    case the strict loader would accept without a word: one document of plain data with no anchor,
    alias, explicit tag or merge key, no duplicate or collection key, within the node and depth
    limits. Anything else raises `_NotPlain` (the caller then runs the full strict loader on the
    same text, which gives the same value or the error with its line). Scalars resolve and
    construct through `loader` itself (the strict loader's resolvers and constructors), each
    distinct (tag, text) once, so the value equals the strict loader's.

    Iterative: one Python step per event, no node tree, no second pass to count expanded nodes
    (without aliases every node counts once)."""
    get, check = loader.get_event, loader.check_event
    get()  # StreamStartEvent
    if check(yaml.StreamEndEvent):
        return None
    if get().tags:  # DocumentStartEvent with %TAG directives
        raise _NotPlain
    memo: dict[tuple[str, str], Any] = {}
    tags: dict[tuple[str, Any], str] = {}
    # stack entries: [container, pending key (mappings), whether a key is pending]
    stack: list[list[Any]] = []
    size = 0
    root: Any = None
    while True:
        event = get()
        kind = type(event)
        if kind is yaml.ScalarEvent:
            if event.anchor is not None or (event.tag is not None and event.tag != "!"):
                raise _NotPlain
            value = event.value
            if event.tag is None:
                rkey = (value, event.implicit)
                tag = tags.get(rkey)
                if tag is None:
                    tag = tags[rkey] = loader.resolve(yaml.ScalarNode, value, event.implicit)
            else:
                tag = "tag:yaml.org,2002:str"
            if tag not in _SCALAR_TAGS:
                raise _NotPlain  # a merge key, or a tag only the full loader refuses with its message
            size += 1 + len(value) // 16
            if tag == "tag:yaml.org,2002:str":
                obj: Any = value
            else:
                key = (tag, value)
                if key in memo:
                    obj = memo[key]
                else:
                    try:
                        obj = loader.construct_object(yaml.ScalarNode(tag, value, event.start_mark, event.end_mark))
                    except _Refused:
                        raise _NotPlain from None
                    memo[key] = obj
        elif kind is yaml.SequenceStartEvent or kind is yaml.MappingStartEvent:
            if event.anchor is not None or (event.tag is not None and event.tag != "!"):
                raise _NotPlain
            size += 1
            if len(stack) + 1 > limits.yaml_depth:
                raise _NotPlain
            stack.append([[] if kind is yaml.SequenceStartEvent else {}, None, False])
            continue
        elif kind is yaml.SequenceEndEvent or kind is yaml.MappingEndEvent:
            top = stack.pop()
            obj = top[0]
        else:  # an alias, or anything unexpected
            raise _NotPlain
        if size > limits.yaml_nodes:
            raise _NotPlain
        if not stack:
            root = obj
            break
        parent = stack[-1]
        container = parent[0]
        if type(container) is list:
            container.append(obj)
        elif not parent[2]:
            if isinstance(obj, (list, dict)) or obj in container:
                raise _NotPlain
            parent[1] = obj
            parent[2] = True
        else:
            container[parent[1]] = obj
            parent[2] = False
    get()  # DocumentEndEvent
    if not check(yaml.StreamEndEvent):
        raise _NotPlain  # a second document: the full loader names it
    return root


def safe_yaml(text: str, where: str, limits: Limits = DEFAULT_LIMITS) -> Any:
    """Parse one YAML document with the strict loader (module docstring); SemcovError naming
    `where` and the line for a syntax error or a refused construct. An empty document is None.

    Plain documents (no anchors, aliases, tags or merge keys: every world file the project ships)
    take a fast path built from the parser's events (`_plain_document`); whatever it does not
    decide goes through the full strict loader, so values and messages are the same either way."""
    loader = _strict_loader(limits)(text)
    try:
        return _plain_document(loader, limits)
    except (_NotPlain, yaml.YAMLError, RecursionError, MemoryError, OverflowError, ValueError):
        pass  # the full loader decides, with its own message
    finally:
        loader.dispose()
    return strict_yaml(text, where, limits)


def strict_yaml(text: str, where: str, limits: Limits = DEFAULT_LIMITS) -> Any:
    """`safe_yaml` without its fast path: the full strict loader (node tree, alias expansion
    count, then construction). The reference the fast path is tested against."""
    loader = _strict_loader(limits)(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        n = _expanded_nodes(node, limits.yaml_nodes)
        if n > limits.yaml_nodes:
            raise _Refused(f"more than {limits.yaml_nodes} values (16 characters of text count as one) once aliases "
                           "are expanded (an alias bomb?)")
        return loader.construct_document(node)
    except _Refused as e:
        raise SemcovError(f"{where}: not accepted as YAML: {e}") from None
    except yaml.YAMLError as e:
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        mark = getattr(e, "problem_mark", None)
        raise SemcovError(f"{where}: not valid YAML: {shorten(str(problem), 200)}"
                          + (f" at {_mark(mark)}" if mark is not None else "")) from None
    except (RecursionError, MemoryError, OverflowError, ValueError) as e:
        raise SemcovError(f"{where}: not accepted as YAML ({type(e).__name__})") from None
    finally:
        loader.dispose()


def load_yaml_file(path: str | Path, where: str, limits: Limits = DEFAULT_LIMITS, what: str = "file") -> Any:
    """A YAML file read through the one loading path: `check_file`, UTF-8, `safe_yaml`."""
    return safe_yaml(read_text(path, where, limits.world_bytes, what), where, limits)


# -------------------------------------------------------------------------------------- image headers


def image_size(path: str | Path, where: str) -> tuple[int, int] | None:
    """(height, width) in pixels from the header of a PNG, TIFF, BMP or JPEG file (the pixels are
    not read), or None for a format whose header is not parsed here (left to the decoder).
    SemcovError for a truncated or malformed header."""
    try:
        with open(os.fspath(path), "rb") as f:
            head = f.read(64)
            if head[:8] == b"\x89PNG\r\n\x1a\n":
                if len(head) < 24 or head[12:16] != b"IHDR":
                    raise SemcovError(f"{where}: {_path_text(path)} is a PNG without a valid IHDR header")
                w, h = struct.unpack(">II", head[16:24])
                return int(h), int(w)
            if head[:2] == b"BM" and len(head) >= 26:
                w, h = struct.unpack("<ii", head[18:26])
                return abs(int(h)), abs(int(w))
            if head[:4] in (b"II*\x00", b"MM\x00*"):
                return _tiff_size(f, head[:2] == b"II", where, path)
            if head[:4] in (b"II+\x00", b"MM\x00+"):
                raise SemcovError(f"{where}: {_path_text(path)} is a BigTIFF; expected PNG, TIFF or BMP")
            if head[:2] == b"\xff\xd8":
                return _jpeg_size(f, where, path)
    except OSError as e:
        raise SemcovError(f"{where}: cannot read image file {_path_text(path)} ({e.strerror})") from None
    except struct.error:
        raise SemcovError(f"{where}: {_path_text(path)} has a truncated image header") from None
    return None


def _jpeg_size(f: Any, where: str, path: str | Path) -> tuple[int, int] | None:
    """(height, width) from a JPEG's start-of-frame segment (walking at most 256 segments)."""
    f.seek(2)
    for _ in range(256):
        byte = f.read(1)
        while byte == b"\xff":  # fill bytes before a marker
            byte = f.read(1)
        if not byte:
            return None
        marker = byte[0]
        if marker in (0xD8, 0x01) or 0xD0 <= marker <= 0xD7:  # markers without a length
            continue
        (length,) = struct.unpack(">H", f.read(2))
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            _precision, h, w = struct.unpack(">BHH", f.read(5))
            return int(h), int(w)
        if marker == 0xDA or length < 2:  # scan data before any frame header: leave it to the decoder
            return None
        f.seek(length - 2, os.SEEK_CUR)
    return None


def _tiff_size(f: Any, little: bool, where: str, path: str | Path) -> tuple[int, int]:
    end = "<" if little else ">"
    f.seek(4)
    (ifd,) = struct.unpack(end + "I", f.read(4))
    f.seek(ifd)
    (n,) = struct.unpack(end + "H", f.read(2))
    if n > 4096:
        raise SemcovError(f"{where}: {_path_text(path)} has a malformed TIFF directory ({n} entries)")
    dims: dict[int, int] = {}
    for _ in range(n):
        tag, typ, _count, value = struct.unpack(end + "HHI4s", f.read(12))
        if tag in (256, 257):
            dims[tag] = struct.unpack(end + ("H" if typ == 3 else "I"), value[: 2 if typ == 3 else 4])[0]
    if 256 not in dims or 257 not in dims:
        raise SemcovError(f"{where}: {_path_text(path)} is a TIFF without image width and length")
    return int(dims[257]), int(dims[256])


def check_image(path: str | Path, where: str, limits: Limits = DEFAULT_LIMITS, what: str = "image file") -> None:
    """Check an image file before it is decoded: a regular file within `limits.file_bytes` whose
    header (PNG, TIFF, BMP, JPEG) declares at most `limits.pixels` pixels, none of its sides zero."""
    check_file(path, where, limits.file_bytes, what)
    hw = image_size(path, where)
    if hw is None:
        return
    h, w = hw
    if h == 0 or w == 0:
        raise SemcovError(f"{where}: {_path_text(path)} declares an empty {w}x{h} image")
    if h * w > limits.pixels:
        raise SemcovError(f"{where}: {_path_text(path)} declares {w}x{h} = {h * w} pixels, over the limit of "
                          f"{limits.pixels} (raise it with --max-pixels if this machine has the memory)")


# ------------------------------------------------------------------------------------------ .npy files


def npy_header(path: str | Path, where: str, limits: Limits = DEFAULT_LIMITS) -> tuple[tuple[int, ...], np.dtype]:
    """(shape, dtype) from a `.npy` file's header (`numpy.lib.format`), the array not read.

    SemcovError for a file that is not `.npy` (an `.npz` archive, a pickle, an empty file), a
    Fortran-ordered or object array, or a header that is malformed."""
    check_file(path, where, limits.file_bytes, ".npy file")
    from numpy.lib import format as npformat

    try:
        with open(os.fspath(path), "rb") as f:
            magic = f.read(6)
            if magic[:2] == b"PK":
                raise SemcovError(f"{where}: {_path_text(path)} is a zip archive (.npz?); expected one .npy array")
            if magic != b"\x93NUMPY":
                raise SemcovError(f"{where}: {_path_text(path)} is not a .npy file (no NumPy magic"
                                  + (", it is empty)" if not magic else ")"))
            f.seek(0)
            version = npformat.read_magic(f)
            if version == (1, 0):
                shape, fortran, dtype = npformat.read_array_header_1_0(f)
            elif version in ((2, 0), (3, 0)):
                shape, fortran, dtype = npformat.read_array_header_2_0(f)
            else:
                raise SemcovError(f"{where}: {_path_text(path)} has unsupported .npy version {version}")
    except SemcovError:
        raise
    except (OSError, ValueError, SyntaxError, TypeError, OverflowError) as e:
        raise SemcovError(f"{where}: {_path_text(path)} has a malformed .npy header ({type(e).__name__})") from None
    if dtype.hasobject:
        raise SemcovError(f"{where}: {_path_text(path)} holds Python objects; expected an integer array")
    return tuple(int(s) for s in shape), dtype


def load_npy(path: str | Path, where: str, limits: Limits = DEFAULT_LIMITS) -> np.ndarray:
    """A 2-D integer `.npy` array of at most `limits.cells` elements, its header checked first."""
    shape, dtype = npy_header(path, where, limits)
    if len(shape) != 2 or not np.issubdtype(dtype, np.integer):
        raise SemcovError(f"{where}: expected a 2-D integer array, got shape {abbreviate(shape)} dtype {dtype}")
    cells = math.prod(shape)
    if cells == 0:
        raise SemcovError(f"{where}: the array is empty (shape {shape}); expected at least one cell")
    if cells > limits.cells:
        raise SemcovError(f"{where}: the array has {shape[0]}x{shape[1]} = {cells} cells, over the limit of "
                          f"{limits.cells} (raise it with --max-cells if this machine has the memory)")
    try:
        return np.load(os.fspath(path), allow_pickle=False)
    except (OSError, ValueError, EOFError) as e:
        raise SemcovError(f"{where}: cannot load {_path_text(path)} ({shorten(str(e), 120)})") from None


# ------------------------------------------------------------------------- native libraries' stderr

NATIVE_NOISE = ("libpng warning", "libpng error", "[ WARN:", "[ERROR:", "TIFFReadDirectory", "TIFFFetch")
"""Line prefixes of what OpenCV, libpng and libtiff print on their own (not through Python)."""


class NativeOutput:
    """What native code wrote to file descriptor 2 inside a `native_stderr` block."""

    def __init__(self) -> None:
        self.text = ""

    def note(self) -> str:
        """' (the library said: ...)', abbreviated, or "" when nothing was written."""
        said = " ".join(self.text.split())
        return f" (the library said: {shorten(said, 300)})" if said else ""

    def other_lines(self) -> str:
        """The captured lines that are not native image-library noise (`NATIVE_NOISE`)."""
        keep = [ln for ln in self.text.splitlines(keepends=True) if not ln.lstrip().startswith(NATIVE_NOISE)]
        return "".join(keep)


@contextlib.contextmanager
def native_stderr() -> Iterator[NativeOutput]:
    """Capture what is written to file descriptor 2 (OpenCV's and libpng's own warnings, which
    bypass Python) for the duration of the block; the text is on the yielded `NativeOutput`
    afterwards (at most 64 kB kept). Where fd 2 cannot be duplicated, nothing is captured."""
    out = NativeOutput()
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError, AttributeError):
        yield out
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield out
        finally:
            try:
                sys.stderr.flush()
            except (OSError, ValueError):
                pass
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            out.text = tmp.read(1 << 16).decode("utf-8", errors="replace")
