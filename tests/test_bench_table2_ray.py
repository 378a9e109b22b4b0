"""`table2 --executor ray --address ADDR` against a real Ray cluster that this test starts.

Two nodes on this machine, as `ray start` makes them for a user: a head node (`ray start --head`,
node address 127.0.0.1, a free port) and a worker node joining it (`ray start --address`), one CPU
each, so tasks run on both. The sweep and a `--worlds` run through the cluster must give records
identical (measured runtimes aside) to the local process pool.

Teardown stops exactly the processes this fixture started: each `ray start --block` runs in its own
session, and its process group, then any descendant still alive, is ended by id. (`ray stop` is
not used: it ends every Ray process on the machine, other users' clusters included.)
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

from semcov.bench import table2

ray = pytest.importorskip("ray")
psutil = pytest.importorskip("psutil")

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = ROOT / "tests" / "data" / "table2_worlds"
RAY = str(Path(sys.executable).with_name("ray"))


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _node_ports() -> list[str]:
    """Free ports for one node's services (two nodes share this machine)."""
    argv = []
    for flag in ("--node-manager-port", "--object-manager-port", "--dashboard-agent-listen-port",
                 "--dashboard-agent-grpc-port", "--runtime-env-agent-port", "--metrics-export-port"):
        argv += [flag, str(_free_port())]
    return argv


def _start(argv: list[str], log: Path) -> subprocess.Popen:
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    with log.open("w") as fh:
        return subprocess.Popen([RAY, "start", "--block", "--num-cpus", "1", "--node-ip-address", "127.0.0.1",
                                 "--disable-usage-stats", *_node_ports(), *argv],
                                stdout=fh, stderr=subprocess.STDOUT, start_new_session=True, env=env)


def _start_node(argv: list[str], log: Path, procs: list[subprocess.Popen], tries: int = 3) -> subprocess.Popen:
    """Start one node (`ray start --block ARGV`) and wait until it reports itself started.

    `ray start` gives up when its raylet has not registered within 30 s (a limit fixed in Ray's
    code); on a loaded two-core machine that happens now and then, so a node that gave up is
    started again, up to `tries` times. Returns the running `ray start` process. Each process
    started is appended to `procs` at once, so the fixture's teardown stops it whatever happens.
    """
    logs = []
    for attempt in range(tries):
        path = log.with_suffix(f".{attempt}.log")
        logs.append(path)
        proc = _start(argv, path)
        procs.append(proc)
        deadline = time.monotonic() + 180
        while proc.poll() is None and time.monotonic() < deadline:
            if "Ray runtime started" in path.read_text():
                return proc
            time.sleep(0.5)
        _stop(proc)
    raise AssertionError("".join(p.read_text() for p in logs))


def _stop(proc: subprocess.Popen) -> None:
    """End `proc` (a `ray start --block`), its process group and every descendant, by id."""
    try:
        family = psutil.Process(proc.pid).children(recursive=True)
    except psutil.NoSuchProcess:
        family = []
    try:
        os.killpg(proc.pid, signal.SIGTERM)
    except ProcessLookupError:
        pass
    try:
        proc.wait(timeout=5)  # a head node takes 30 s and more to end gracefully: no need here
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    # descendants outside the group (Ray's raylet and workers start their own) are asked by id too
    # and killed if they have not gone within 5 s (waiting longer only idles the test run)
    for p in family:
        try:
            p.terminate()
        except psutil.NoSuchProcess:
            pass
    _, alive = psutil.wait_procs(family, timeout=5)
    for p in alive:
        try:
            p.kill()
        except psutil.NoSuchProcess:
            pass
    psutil.wait_procs(alive, timeout=10)


@pytest.fixture(scope="module")
def cluster():
    """Address of a running two-node Ray cluster (head + one worker node, 1 CPU each)."""
    tmp = Path(tempfile.mkdtemp(prefix="semcov-ray-", dir="/tmp"))  # short: Ray's socket paths live under it
    port = _free_port()
    address = f"127.0.0.1:{port}"
    procs = []
    try:
        # the worker node joins once the head is up: started together, the two compete for the
        # machine's cores while the head's GCS must answer the worker's registration
        nodes = [_start_node(["--head", "--port", str(port), "--include-dashboard", "false", "--temp-dir", str(tmp)],
                             tmp / "head.log", procs)]
        nodes.append(_start_node(["--address", address], tmp / "worker.log", procs))
        ray.init(address=address, log_to_driver=False)
        try:
            deadline = time.monotonic() + 180
            while True:
                alive = [n for n in ray.nodes() if n["Alive"]]
                if len(alive) == 2 or time.monotonic() > deadline:
                    break
                assert all(p.poll() is None for p in nodes), "".join(p.read_text() for p in sorted(tmp.glob("*.log")))
                time.sleep(1)
            assert len(alive) == 2, f"{len(alive)} Ray nodes alive after 180 s"
            assert sorted(n["Resources"].get("CPU") for n in alive) == [1.0, 1.0]
        finally:
            ray.shutdown()
        yield address
    finally:
        for proc in reversed(procs):
            _stop(proc)
        shutil.rmtree(tmp, ignore_errors=True)


def _args(out: Path, *argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    table2.add_arguments(parser)
    return parser.parse_args(["--out", str(out), "--no-progress", "--lsmcpp-iterations", "200", *argv])


def _records(out: Path) -> list[dict]:
    """The results file's records, sorted by key, without the measured runtimes."""
    lines = (out / table2.RESULTS).read_text().splitlines()
    recs = [json.loads(line) for line in lines[1:]]
    for rec in recs:
        for row in rec["rows"]:
            row.pop("runtime_s", None)
    return sorted(recs, key=lambda r: str(table2._record_key(r)))


def test_sweep_on_a_ray_cluster_matches_the_local_pool(cluster, tmp_path):
    # the local pool forks: run it before this process has connected to Ray for the sweep
    assert table2.main(_args(tmp_path / "local", "--configs", "4", "--workers", "2")) == 0
    assert not ray.is_initialized()
    assert table2.main(_args(tmp_path / "ray", "--configs", "4", "--executor", "ray", "--address", cluster)) == 0
    assert not ray.is_initialized()  # table2 disconnects from the cluster it did not start
    on_ray, local = _records(tmp_path / "ray"), _records(tmp_path / "local")
    assert [r["config"] for r in local] == [0, 1, 2, 3]
    assert sum(row["ok"] for r in local for row in r.get("rows", [])) > 0
    assert on_ray == local
    machine = json.loads((tmp_path / "ray" / "results.json").read_text())["summary"]["machine"]
    assert "executor ray" in machine


def test_worlds_on_a_ray_cluster_match_the_local_pool(cluster, tmp_path):
    argv = ("--worlds", str(SHIPPED), "--planners", "proposed,balanced,darp,mfc")
    assert table2.main(_args(tmp_path / "local", *argv, "--workers", "2")) == 0
    assert table2.main(_args(tmp_path / "ray", *argv, "--executor", "ray", "--address", cluster)) == 0
    on_ray, local = _records(tmp_path / "ray"), _records(tmp_path / "local")
    assert [r["world"] for r in local] == ["maze.yaml", "rooms.yaml"]
    assert on_ray == local
