"""Edge server and two robot agents as processes talking Zenoh over loopback."""

import json
import socket
import subprocess
import sys
import time

import pytest

pytest.importorskip("zenoh")

WORLD = "worlds/default_truth.yaml"
FAULTY = "worlds/default_truth_faults.yaml"  # lossy, delayed, reordering, duplicating links until t = 200 s


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _node(module: str, world: str, *args: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", f"semcov.sharing.{module}", world, *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _run_nodes(start) -> list[str]:
    """Start processes with `start(procs)` (it appends them), wait for all, kill leftovers;
    returns their output after asserting that every one exited 0."""
    procs: list[subprocess.Popen] = []
    try:
        start(procs)
        for p in procs:
            p.wait(timeout=90)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
                p.wait()
    logs = [p.stdout.read() for p in procs]
    assert all(p.returncode == 0 for p in procs), logs
    return logs


def test_server_and_two_agents_over_loopback_with_faults(tmp_path):
    ep = f"tcp/127.0.0.1:{_free_port()}"
    common = ["--endpoint", ep, "--speedup", "60", "--max-wall-s", "60", "--key", "t"]

    def start(procs):
        procs.append(_node("server", FAULTY, *common, "--out", str(tmp_path / "s.json"), "--idle-s", "4"))
        for name in ("spot", "hawk"):
            procs.append(_node("agent", FAULTY, "--robot", name, *common, "--out", str(tmp_path / f"{name}.json"),
                               "--wire-log", str(tmp_path / f"{name}.csv")))

    logs = _run_nodes(start)
    s = json.loads((tmp_path / "s.json").read_text())
    agents = [json.loads((tmp_path / f"{n}.json").read_text()) for n in ("spot", "hawk")]
    brief = [{k: v for k, v in d.items() if k != "map"} for d in (s, *agents)]
    assert all(a["map"] == s["map"] for a in agents), (brief, logs)
    assert s["accepted"] == sum(a["corrections"] for a in agents) > 0
    assert all(a["violations"] == 0 for a in agents)
    rows = [r.split(",") for r in (tmp_path / "spot.csv").read_text().splitlines()[1:]]
    assert rows and all(int(r[4]) == len(bytes.fromhex(r[6])) for r in rows)
    assert s["messages_dropped_by_faults"] > 0 and sum(a["retransmissions"] for a in agents) > 0
    # bytes on the wire: every DELTA record is 3 bytes after a 4-byte header
    assert all((a["bytes_sent_by_type"]["DELTA"] - 4 * (a["corrections"] + a["retransmissions"])) % 3 == 0 for a in agents)


def test_closed_loop_over_zenoh_matches_in_process_bus():
    import yaml

    from semcov.api import plan
    from semcov.mission.loop import run_world_mission
    from semcov.sharing.faults import FaultPlan, LinkFaults
    from semcov.world import world_from_dict

    doc = yaml.safe_load(open(WORLD))
    inproc = world_from_dict(doc)
    doc["sharing"] = {**doc["sharing"], "transport": "zenoh", "endpoint": f"tcp/127.0.0.1:{_free_port()}"}
    over_zenoh = world_from_dict(doc)
    p = plan(inproc)
    faults = FaultPlan(LinkFaults(loss=0.2, delay_s=0.5, duplicate=0.1, reorder=0.1), until_s=100, seed=2)
    a = run_world_mission(inproc, p, faults=faults, use_dynamics=False).summary()
    b = run_world_mission(over_zenoh, p, faults=faults, use_dynamics=False).summary()
    timing = {"replan_ms_median", "replan_ms_max", "replan_ms_total"}
    assert {k: v for k, v in a.items() if k not in timing} == {k: v for k, v in b.items() if k not in timing}
    assert b["converged"] and b["messages_on_wire"] > 0


def test_agents_started_before_their_server_wait_for_it(tmp_path):
    ep = f"tcp/127.0.0.1:{_free_port()}"
    common = ["--endpoint", ep, "--speedup", "60", "--max-wall-s", "60", "--key", "late"]

    def start(procs):
        for name in ("spot", "hawk"):
            procs.append(_node("agent", WORLD, "--robot", name, *common, "--out", str(tmp_path / f"{name}.json")))
        time.sleep(2.0)  # the server comes up after its agents
        procs.append(_node("server", WORLD, *common, "--out", str(tmp_path / "s.json"), "--idle-s", "4"))

    _run_nodes(start)
    s = json.loads((tmp_path / "s.json").read_text())
    assert s["accepted"] > 0 and all(json.loads((tmp_path / f"{n}.json").read_text())["map"] == s["map"] for n in ("spot", "hawk"))
