"""Seeded fuzzing of world files as a careless or hostile user writes them (issue 31).

Mutants of the example worlds in worlds/ (wrong types, out-of-range and non-finite numbers,
missing and unknown keys, bad encodings, YAML bombs, huge declared sizes, special files as paths)
run in-process through `semcov.run.main` with --no-dynamics --no-figures. The contract: exit 2 with
one message of at most 2 kB and an untouched output directory, or a run that ends normally (0, or
3 / 4: the planner cannot plan, the closed loop did not converge); never an escaping exception
(exit 1), and each run within a time budget.

The generator is also a benchmark that runs each mutant in its own process (memory measured):

    python tests/test_world_fuzz.py --mutants 60 --seed 1000                 # a process per mutant
    python tests/test_world_fuzz.py --mutants 600 --seed 1000 --in-process   # faster, no memory figure
"""

from __future__ import annotations

import contextlib
import copy
import gzip
import io
import json
import os
import random
import shutil
import struct
import sys
import time
import zlib
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
WORLDS = ROOT / "worlds"
# the closed-loop and data worlds; the aerial ones need a U-Net segmentation per success (seconds)
BASE_WORLDS = ("default.yaml", "default_truth.yaml", "default_truth_faults.yaml", "river_crossing.yaml",
               "dynamics_rubble_gap.yaml")
ALL_WORLDS = BASE_WORLDS + ("aerial_block.yaml", "aerial_block_mission.yaml")

ODD_VALUES: list[Any] = [True, False, None, -1, 0, 1, 2**63, -(2**63) - 1, 10**30, 1e308, float("inf"),
                         float("-inf"), float("nan"), -0.5, 0.5, 1e-9, 3000, 100000, "", "x" * 5000, "cuda",
                         [], {}, [1, 2], [[1]], {"a": 1}, "../../etc/passwd", "\x00", "2024-01-01"]


def _leaf_paths(doc: Any, prefix: tuple = ()) -> list[tuple]:
    """Every path (tuple of keys and indices) into `doc`, containers included."""
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _leaf_paths(v, prefix + (k,))
    elif isinstance(doc, list) and len(doc) <= 50:
        for i, v in enumerate(doc):
            out += _leaf_paths(v, prefix + (i,))
    return out


def _set(doc: Any, path: tuple, value: Any) -> None:
    for p in path[:-1]:
        doc = doc[p]
    doc[path[-1]] = value


def _delete(doc: Any, path: tuple) -> None:
    for p in path[:-1]:
        doc = doc[p]
    del doc[path[-1]]


def _png_header(width: int, height: int) -> bytes:
    """A PNG whose IHDR declares width x height (8-bit grey) followed by a tiny IDAT and IEND:
    a decoder that trusts the header allocates width x height bytes."""
    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF)
    ihdr = struct.pack(">IIBBBBB", width, height, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\x00" * 64)) + chunk(b"IEND", b"")


def _special_path(rng: random.Random, d: Path) -> str:
    """A path a hostile user gives instead of a data file: a device, a FIFO, a directory, a
    missing file, a NUL byte, an empty or foreign file, an image declaring huge sizes."""
    kind = rng.choice(["dev_zero", "fifo", "dir", "missing", "nul", "empty", "npz", "bigpng", "text", "emptynpy"])
    if kind == "dev_zero":
        return "/dev/zero"
    if kind == "fifo":
        p = d / "pipe"
        if not p.exists():
            os.mkfifo(p)
        return str(p)
    if kind == "dir":
        return str(d)
    if kind == "missing":
        return "no/such/file.png"
    if kind == "nul":
        return "a\x00b.png"
    if kind == "empty":
        (d / "empty.bin").write_bytes(b"")
        return "empty.bin"
    if kind == "npz":
        np.savez(d / "arr.npz", a=np.zeros((2, 2), dtype=np.int64))
        return "arr.npz"
    if kind == "emptynpy":
        np.save(d / "empty.npy", np.zeros((0, 0), dtype=np.int64))
        return "empty.npy"
    if kind == "bigpng":
        (d / "big.png").write_bytes(_png_header(100_000, 100_000))
        return "big.png"
    (d / "notes.txt").write_text("hello\n")
    return "notes.txt"


def _alias_bomb(levels: int) -> str:
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for i in range(1, levels):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 10) + "]")
    return "\n".join(lines) + "\n"


def text_mutation(rng: random.Random, text: str, doc: dict) -> tuple[str, bytes]:
    """A mutation of the world's text (encoding, YAML-level attacks); (label, file bytes)."""
    kind = rng.choice(["dup_key", "bad_byte", "utf16", "gzip", "deep", "alias_bomb", "binary", "set", "python",
                       "bigint", "longint", "truncate", "tab", "bom", "timestamp", "empty", "list_top"])
    data = text.encode()
    if kind == "dup_key":
        key = rng.choice(list(doc))
        return kind, data + f"\n{key}: {json.dumps(doc[key])}\n".encode()
    if kind == "bad_byte":
        i = rng.randrange(len(data))
        return kind, data[:i] + bytes([rng.choice([0x80, 0xC3, 0xFF, 0xFE])]) + data[i:]
    if kind == "utf16":
        return kind, text.encode("utf-16")
    if kind == "gzip":
        return kind, gzip.compress(data, mtime=0)
    if kind == "deep":
        depth = rng.choice([100, 1000, 5000])
        return kind, data + b"\nextra: " + b"[" * depth + b"]" * depth + b"\n"
    if kind == "alias_bomb":
        return kind, data + b"\n" + _alias_bomb(rng.choice([4, 6, 9])).encode()
    if kind == "binary":
        return kind, data.replace(b"name: ", b"name: !!binary ", 1) if b"name: " in data else data + b"\nname: !!binary aGk=\n"
    if kind == "set":
        return kind, data + b"\nprofiles: !!set {a, b}\n"
    if kind == "python":
        return kind, data + b"\nname: !!python/object/apply:os.getcwd []\n"
    if kind == "bigint":
        return kind, data + b"\nseed: 99999999999999999999999\n"
    if kind == "longint":
        return kind, data + b"\nseed: " + b"9" * 5000 + b"\n"
    if kind == "truncate":
        return kind, data[: rng.randrange(1, len(data))]
    if kind == "tab":
        return kind, data.replace(b"\n  ", b"\n\t", 1)
    if kind == "bom":
        return kind, b"\xef\xbb\xbf" + data  # a UTF-8 BOM is fine
    if kind == "timestamp":
        return kind, data + b"\nname: 2024-01-01\n"  # a date-like name stays a string
    if kind == "empty":
        return kind, b""
    return kind, b"- just\n- a list\n"


def doc_mutation(rng: random.Random, doc: dict, d: Path) -> str:
    """Mutate the parsed world `doc` in place (values, keys, sizes, paths); returns a label."""
    kind = rng.choice(["value", "value", "value", "delete", "unknown_key", "size", "path", "planner", "scene_param",
                       "mission_time", "bool_number"])
    paths = _leaf_paths(doc)
    if kind == "value" and paths:
        path = rng.choice(paths)
        value = copy.deepcopy(rng.choice(ODD_VALUES))
        _set(doc, path, value)
        return f"value {path}={value!r:.40}"
    if kind == "delete" and paths:
        path = rng.choice(paths)
        _delete(doc, path)
        return f"delete {path}"
    if kind == "unknown_key":
        dicts = [p for p in paths if isinstance(_get(doc, p), dict)] + [()]
        p = rng.choice(dicts)
        target = _get(doc, p)
        target["bogus_" + str(rng.randrange(100))] = 1
        return f"unknown key in {p}"
    if kind == "size":
        rows, cols = rng.choice([(100000, 100000), (3000, 3000), (1, 1), (0, 5), (2, 2), (1000, 1000)])
        doc["map"] = {"scene": {"rows": rows, "cols": cols, "seed": 3,
                                "pixels_per_cell": rng.choice([1, 8, 1000, 0])}}
        return f"scene {rows}x{cols}"
    if kind == "path":
        target = rng.choice(["npy", "mask", "movingai", "image", "weights", "key_file", "world_dir"])
        value = _special_path(rng, d)
        if target == "npy":
            doc["map"] = {"npy": value}
        elif target == "mask":
            doc["map"] = {"mask": {"path": value, "rows": 20, "cols": 20}}
        elif target == "movingai":
            doc["map"] = {"movingai": {"path": value}}
        elif target == "image":
            doc["map"] = {"image": {"path": value, "rows": 20, "cols": 20}}
        elif target == "weights":
            doc["map"] = {"image": {"path": str(WORLDS / "assets/aerial_block.png"), "rows": 20, "cols": 20,
                                    "weights": value}}
        elif target == "key_file":
            doc.setdefault("sharing", {})["auth"] = {"key_file": value}
        else:
            doc.setdefault("output", {})["dir"] = value
        return f"path {target}={value!r:.40}"
    if kind == "planner":
        name = rng.choice(["proposed", "balanced", "darp", "mfc", "lsmcpp", "nope", 3])
        params = rng.choice([{}, {"bogus": 1}, {"max_rounds": -1}, {"max_rounds": True}, {"iterations": 1e9},
                             {"mapping": "weird"}, {"objective": "steps"}, {"portions": [float("nan")]}])
        doc["planner"] = {"name": name, "params": params}
        return f"planner {name} {params}"
    if kind == "scene_param":
        key = rng.choice(["road_spacing", "road_width", "flood_share", "unknown_share", "damage_weights",
                          "tree_radius", "building_fill", "nope"])
        value = rng.choice([0, -6, float("nan"), float("inf"), True, "x", 1e9, [0, 0, 0, 0], 0.5])
        doc["map"] = {"scene": {"rows": 20, "cols": 20, "params": {key: value}}}
        return f"scene param {key}={value!r}"
    if kind == "mission_time":
        doc.setdefault("truth", {"cells": []})
        field, value = rng.choice([("event_t", float("inf")), ("event_t", 1e308), ("until_s", float("inf")),
                                   ("until_s", 1e12), ("speed", 1e-9), ("speed", 0.01), ("f_hz", 1000.0),
                                   ("max_time_s", float("nan"))])
        if field == "event_t":
            doc["truth"]["events"] = [{"t": value, "cells": [[0, 0]], "class": 6}]
        elif field == "until_s":
            doc["faults"] = {"until_s": value}
        elif field == "speed":
            doc.setdefault("sharing", {})["speed_cells_per_s"] = value
        elif field == "f_hz":
            doc.setdefault("sharing", {})["f_hz"] = value
        else:
            doc.setdefault("sharing", {})["max_time_s"] = value
        return f"mission {field}={value}"
    # booleans where numbers are meant
    robot = rng.randrange(len(doc.get("robots") or [0]))
    choice = rng.choice(["start", "cell_size_m", "seed", "classes"])
    if choice == "start" and doc.get("robots"):
        doc["robots"][robot]["start"] = [True, False]
    elif choice == "cell_size_m":
        doc["cell_size_m"] = True
    elif choice == "seed":
        doc["seed"] = -1
    else:
        doc["classes"] = []
    return f"bool/range {choice}"


def benign_mutation(rng: random.Random, text: str, doc: dict) -> tuple[str, bytes]:
    """A change a user expects to be accepted (the run must succeed): another seed, a Unicode name,
    a date-like name, figures off, CRLF line ends, a BOM, comments; (label, file bytes)."""
    kind = rng.choice(["seed", "name", "date_name", "figures", "crlf", "bom", "comment", "cell_size"])
    if kind in ("crlf", "bom", "comment"):
        data = text.encode()
        if kind == "crlf":
            return "benign crlf", data.replace(b"\n", b"\r\n")
        if kind == "bom":
            return "benign bom", b"\xef\xbb\xbf" + data
        return "benign comment", b"# \xc3\xbcber: a comment\n" + data + b"\n# trailing comment\n"
    if kind == "seed":
        doc["seed"] = rng.randrange(2**63)
    elif kind == "name":
        doc["name"] = "\u00dcberschwemmung \u6d2a\u6c34 " + str(rng.randrange(1000))
    elif kind == "date_name":
        doc["name"] = "2024-01-01"
    elif kind == "figures":
        doc.setdefault("output", {})["figures"] = False
    else:
        doc["cell_size_m"] = rng.choice([0.5, 2, 3.25, 10])
    return f"benign {kind}", yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode()


def _get(doc: Any, path: tuple) -> Any:
    for p in path:
        doc = doc[p]
    return doc


def make_mutant(seed: int, d: Path, worlds: tuple[str, ...] = BASE_WORLDS) -> tuple[str, Path]:
    """Write mutant `seed` of one example world into directory `d` (with the files the worlds
    name copied beside it); returns (a label, the world file)."""
    rng = random.Random(seed)
    name = rng.choice(worlds)
    for f in WORLDS.iterdir():
        if f.is_file() and f.suffix in (".json", ".map"):
            shutil.copy(f, d / f.name)
    if not (d / "assets").exists():
        shutil.copytree(WORLDS / "assets", d / "assets")
    text = (WORLDS / name).read_text()
    doc = yaml.safe_load(text)
    world = d / "world.yaml"
    draw = rng.random()
    if draw < 0.15:
        label, data = benign_mutation(rng, text, doc)
    elif draw < 0.4:
        label, data = text_mutation(rng, text, doc)
    else:
        label = doc_mutation(rng, doc, d)
        if rng.random() < 0.2:
            label += "; " + doc_mutation(rng, doc, d)
        try:
            data = yaml.safe_dump(doc, sort_keys=False, allow_unicode=True).encode()
        except (yaml.YAMLError, UnicodeEncodeError):
            data = json.dumps(doc, allow_nan=True).encode(errors="surrogatepass")
    world.write_bytes(data)
    return f"{name}: {label}", world


def run_in_process(world: Path, out: Path) -> tuple[int, str, float]:
    """(exit status, stderr, seconds) of `python -m semcov.run world --no-dynamics --no-figures
    --out out`, in this process; an escaping exception is re-raised."""
    from semcov.run import main

    err, sink = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(sink):
        try:
            rc = main([str(world), "--no-dynamics", "--no-figures", "--out", str(out)])
        except SystemExit as e:  # argparse
            rc = int(e.code or 0)
    return rc, err.getvalue(), time.perf_counter() - t0


def check_outcome(label: str, rc: int, stderr: str, seconds: float, out: Path, budget_s: float) -> None:
    """The contract of one mutant's run (module docstring), and success for a benign mutant;
    AssertionError naming the mutant."""
    assert rc in (0, 2, 3, 4), f"{label}: exit {rc}\n{stderr[-2000:]}"
    if "benign" in label:
        assert rc in (0, 4), f"{label}: a change a user expects accepted was refused: exit {rc}\n{stderr[-2000:]}"
    assert seconds < budget_s, f"{label}: {seconds:.1f} s"
    assert "Traceback" not in stderr, f"{label}: traceback\n{stderr[-2000:]}"
    if rc == 2:
        assert stderr.startswith("error: ") and stderr.count("error: ") == 1, f"{label}: {stderr[:500]!r}"
        assert len(stderr.encode()) <= 2048, f"{label}: message of {len(stderr.encode())} bytes"
        assert not out.exists(), f"{label}: a failed run touched its output directory"


@pytest.mark.parametrize("block", range(4))
def test_mutants_exit_2_with_one_short_message_or_succeed(tmp_path, block):
    """60 seeded mutants per block (240 in all) of the example worlds: never a traceback, each
    run within 30 s, every refusal one message of at most 2 kB with no output written."""
    statuses = []
    for seed in range(block * 60, (block + 1) * 60):
        d = tmp_path / f"m{seed}"
        d.mkdir()
        label, world = make_mutant(seed, d)
        out = d / "out"
        rc, stderr, seconds = run_in_process(world, out)
        check_outcome(f"mutant {seed} ({label})", rc, stderr, seconds, out, budget_s=30.0)
        statuses.append(rc)
    # the generator produces both refusals and runs that succeed (a fuzzer that never passes
    # validation tests nothing beyond it)
    assert statuses.count(2) > 20 and statuses.count(0) + statuses.count(4) >= 5


def test_generator_is_seeded(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    for seed in (0, 7, 123):
        la, wa = make_mutant(seed, a)
        lb, wb = make_mutant(seed, b)
        assert la == lb and wa.read_bytes().replace(str(a).encode(), b"") == wb.read_bytes().replace(str(b).encode(), b"")


# ----------------------------------------------------------------------------------- the benchmark


def _bench_in_process(n: int, seed0: int, worlds: tuple[str, ...], budget_s: float) -> dict:
    """Run `n` mutants (seeds seed0..) in this process (`run_in_process`); tally exit statuses
    (an escaping exception counts as "1"), the slowest run and the longest message."""
    import tempfile

    tally: dict[str, int] = {}
    worst = {"seconds": 0.0, "message_bytes": 0}
    failures: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(seed0, seed0 + n):
            d = Path(tmp) / f"m{seed}"
            d.mkdir()
            label, world = make_mutant(seed, d, worlds)
            t0 = time.perf_counter()
            try:
                rc, err, seconds = run_in_process(world, d / "out")
            except Exception as e:  # noqa: BLE001 - an escaping exception is what the benchmark counts
                rc, err, seconds = 1, f"{type(e).__name__}: {e}", time.perf_counter() - t0
            tally[str(rc)] = tally.get(str(rc), 0) + 1
            worst["seconds"] = max(worst["seconds"], seconds)
            if rc == 2:
                worst["message_bytes"] = max(worst["message_bytes"], len(err.encode()))
            try:
                check_outcome(f"mutant {seed} ({label})", rc, err, seconds, d / "out", budget_s)
            except AssertionError as e:
                failures.append(str(e)[:400])
            shutil.rmtree(d, ignore_errors=True)
    return {"mutants": n, "seed0": seed0, "mode": "in-process", "exit": tally, "worst": worst, "failures": failures}


def _bench(n: int, seed0: int, worlds: tuple[str, ...], budget_s: float) -> dict:
    """Run `n` mutants (seeds seed0..seed0+n-1), each in its own process with an address-space cap
    of 4 GB; tally exit statuses, the slowest run, the largest peak RSS and the longest message."""
    import resource
    import subprocess
    import tempfile

    def cap() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (4 << 30, 4 << 30))

    tally: dict[str, int] = {}
    worst = {"seconds": 0.0, "rss_mb": 0.0, "message_bytes": 0}
    failures: list[str] = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(seed0, seed0 + n):
            d = Path(tmp) / f"m{seed}"
            d.mkdir()
            label, world = make_mutant(seed, d, worlds)
            out = d / "out"
            cmd = [sys.executable, "-m", "semcov.run", str(world), "--no-dynamics", "--no-figures", "--out", str(out)]
            t0 = time.perf_counter()
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, preexec_fn=cap, cwd=ROOT)
            try:
                _, err_b = proc.communicate(timeout=budget_s * 2)
                timed_out = False
            except subprocess.TimeoutExpired:
                proc.kill()
                _, err_b = proc.communicate()
                timed_out = True
            seconds = time.perf_counter() - t0
            ru = resource.getrusage(resource.RUSAGE_CHILDREN)
            err = err_b.decode(errors="replace")
            rc = "timeout" if timed_out else str(proc.returncode)
            tally[rc] = tally.get(rc, 0) + 1
            worst["seconds"] = max(worst["seconds"], seconds)
            worst["rss_mb"] = max(worst["rss_mb"], ru.ru_maxrss / 1024)  # max over children so far
            if rc == "2":
                worst["message_bytes"] = max(worst["message_bytes"], len(err_b))
            try:
                check_outcome(f"mutant {seed} ({label})", -1 if timed_out else proc.returncode, err, seconds, out, budget_s)
            except AssertionError as e:
                failures.append(str(e)[:400])
            shutil.rmtree(d, ignore_errors=True)
    return {"mutants": n, "seed0": seed0, "exit": tally, "worst": worst, "failures": failures}


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="seeded world-file fuzz benchmark (each mutant in its own process)")
    parser.add_argument("--mutants", type=int, default=400)
    parser.add_argument("--seed", type=int, default=31, help="first mutant seed")
    parser.add_argument("--all-worlds", action="store_true", help="include the aerial-image worlds (segmentation)")
    parser.add_argument("--budget-s", type=float, default=30.0)
    parser.add_argument("--in-process", action="store_true", help="run every mutant in this process (no memory figure)")
    a = parser.parse_args()
    bench = _bench_in_process if a.in_process else _bench
    result = bench(a.mutants, a.seed, ALL_WORLDS if a.all_worlds else BASE_WORLDS, a.budget_s)
    print(json.dumps(result, indent=1))
