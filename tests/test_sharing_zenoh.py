"""Edge server and robot agents as processes talking Zenoh over loopback (wire format v2): an
honest mission, the server SIGKILLed at a random point and restarted, an agent SIGKILLed and
restarted, a late joiner, forged messages of every type, and exit statuses that say whether the
mission converged (expected outcomes from docs/wire_format.md)."""

import json
from pathlib import Path
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("zenoh")

from semcov.sharing import auth, wire  # noqa: E402

WORLD = "worlds/default_truth.yaml"
FAULTY = "worlds/default_truth_faults.yaml"  # lossy, delayed, reordering, duplicating links until t = 200 s
NAMES = ("spot", "hawk")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Node:
    """A server or agent process whose output is collected by a thread."""

    def __init__(self, module: str, world: str, *args: str):
        self.p = subprocess.Popen([sys.executable, "-m", f"semcov.mission.{module}", world, *args],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        self.lines: list[str] = []
        self._t = threading.Thread(target=self._read, daemon=True)
        self._t.start()

    def _read(self) -> None:
        assert self.p.stdout is not None
        for line in self.p.stdout:
            self.lines.append(line)

    def wait_for(self, text: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while not any(text in line for line in self.lines):
            assert time.monotonic() < deadline and self.p.poll() is None, f"no {text!r} in {self.lines}"
            time.sleep(0.05)

    def wait(self, timeout: float = 300.0) -> int:
        try:
            return self.p.wait(timeout=timeout)
        finally:
            if self.p.poll() is None:
                self.p.kill()
                self.p.wait()
            self._t.join(timeout=5)

    @property
    def log(self) -> str:
        return "".join(self.lines)


class Mission:
    """Keys, state files and command lines of one loopback mission."""

    def __init__(self, tmp_path, world=WORLD, key="t", zenoh_auth=True):
        self.tmp, self.world, self.key = tmp_path, world, key
        self.ep = f"tcp/127.0.0.1:{_free_port()}"
        self.keys = tmp_path / "keys.json"
        auth.write_keys(auth.generate(NAMES), self.keys)
        self.ring = auth.Keyring.load(self.keys)
        self.common = ["--endpoint", self.ep, "--speedup", "60", "--key", key, "--keys", str(self.keys)]
        if not zenoh_auth:
            self.common.append("--no-zenoh-auth")
        self.nodes: list[Node] = []

    def server(self, tag="s", max_wall=240, *extra) -> Node:
        n = Node("server", self.world, *self.common, "--state", str(self.tmp / "s.sqlite"), "--idle-s", "3",
                 "--max-wall-s", str(max_wall), "--out", str(self.tmp / f"{tag}.json"), *extra)
        self.nodes.append(n)
        return n

    def agent(self, name, tag=None, max_wall=180, *extra) -> Node:
        n = Node("agent", self.world, "--robot", name, *self.common, "--no-dynamics", "--state", str(self.tmp / f"{name}.state"),
                 "--max-wall-s", str(max_wall), "--out", str(self.tmp / f"{tag or name}.json"), *extra)
        self.nodes.append(n)
        return n

    def out(self, tag):
        return json.loads((self.tmp / f"{tag}.json").read_text())

    def close(self):
        for n in self.nodes:
            if n.p.poll() is None:
                n.p.kill()
                n.p.wait()


def missions(tmp_path):
    """Yields a maker of `Mission`s in tmp_path; every process they started is killed after."""
    made = []

    def make(**kw):
        made.append(Mission(tmp_path, **kw))
        return made[-1]

    yield make
    for m in made:
        m.close()


@pytest.fixture
def mission(tmp_path):
    yield from missions(tmp_path)


def _converged(m, server_tag, agent_tags, nodes):
    codes = [n.wait() for n in nodes]
    logs = [n.log for n in nodes]
    assert codes == [0] * len(nodes), logs
    s = m.out(server_tag)
    agents = [m.out(t) for t in agent_tags]
    assert all(a["map"] == s["map"] for a in agents), logs
    assert s["exit_code"] == 0 and all(a["exit_code"] == 0 for a in agents)
    return s, agents


def test_server_and_two_agents_over_loopback_with_faults(tmp_path):
    """The original honest mission (motion grounding on), now authenticated: every correction
    accepted, retransmissions under faults, bytes per message as the spec gives them."""
    m = Mission(tmp_path, world=FAULTY)
    try:
        server = m.server()
        nodes = [server] + [Node("agent", FAULTY, "--robot", n, *m.common, "--state", str(tmp_path / f"{n}.state"),
                                 "--max-wall-s", "180", "--out", str(tmp_path / f"{n}.json"), "--wire-log", str(tmp_path / f"{n}.csv"))
                            for n in NAMES]
        s, agents = _converged(m, "s", NAMES, nodes)
    finally:
        m.close()
    assert s["accepted"] == sum(a["corrections"] for a in agents) > 0
    assert all(a["violations"] == 0 for a in agents) and s["rejected"] == s["rejections"].get("rate_limited", 0)
    rows = [r.split(",") for r in (tmp_path / "spot.csv").read_text().splitlines()[1:]]
    assert rows and all(int(r[4]) == len(bytes.fromhex(r[6])) for r in rows)
    assert s["messages_dropped_by_faults"] > 0 and sum(a["retransmissions"] for a in agents) > 0
    # v2 on the wire: every DELTA record is 3 bytes between an 8-byte header and a 16-byte tag
    assert all((a["bytes_sent_by_type"]["DELTA"] - 24 * (a["corrections"] + a["retransmissions"])) % 3 == 0 for a in agents)


def test_closed_loop_over_zenoh_matches_in_process_bus():
    import yaml

    from semcov.pipeline.api import plan
    from semcov.mission.loop import run_world_mission
    from semcov.sharing.faults import FaultPlan, LinkFaults
    from semcov.maps.sources import world_from_dict

    doc = yaml.safe_load(open(WORLD))
    doc["sharing"] = {**doc["sharing"], "sensor_error": 0.05, "sensor_confirmations": 2}  # seeded misreadings too
    inproc = world_from_dict(doc, base_dir=Path(WORLD).parent)
    doc["sharing"] = {**doc["sharing"], "transport": "zenoh", "endpoint": f"tcp/127.0.0.1:{_free_port()}"}
    over_zenoh = world_from_dict(doc, base_dir=Path(WORLD).parent)
    p = plan(inproc)
    faults = FaultPlan(LinkFaults(loss=0.2, delay_s=0.5, duplicate=0.1, reorder=0.1), until_s=100, seed=2)
    a = run_world_mission(inproc, p, faults=faults, use_dynamics=False).summary()
    b = run_world_mission(over_zenoh, p, faults=faults, use_dynamics=False).summary()
    timing = {"replan_ms_median", "replan_ms_max", "replan_ms_total"}
    assert {k: v for k, v in a.items() if k not in timing} == {k: v for k, v in b.items() if k not in timing}
    assert b["end"]["status"] != "out of time" and b["messages_on_wire"] > 0 and b["sensor"]["misreadings"] > 0


def test_agents_started_before_their_server_wait_for_it(mission):
    m = mission(key="late")
    agents = [m.agent(n) for n in NAMES]
    time.sleep(2.0)  # the server comes up after its agents
    server = m.server()
    s, _ = _converged(m, "s", NAMES, [server, *agents])
    assert s["accepted"] > 0


def test_example_world_runs_on_its_own_demo_key_file(mission):
    """README: the example world names its demo key file (`sharing.auth.key_file`), so the server
    and both agents run with no --keys at all (Zenoh authentication on, passwords derived from
    those keys) and converge with every correction accepted."""
    m = mission()
    i = m.common.index("--keys")
    del m.common[i : i + 2]  # no key file on the command line: the world's own
    assert "--keys" not in m.common
    server = m.server()
    agents = [m.agent(n) for n in NAMES]
    s, ags = _converged(m, "s", NAMES, [server, *agents])
    assert s["accepted"] == sum(a["corrections"] for a in ags) > 0
    assert s["rejected"] == s["rejections"].get("rate_limited", 0)  # no tag failed under the world's keys


@pytest.mark.parametrize("seed", [0, 1])
def test_server_sigkilled_at_a_random_point_and_restarted(mission, seed):
    """Issue: the restarted server started from sequence 1 and the initial map; 0 of 38 later
    corrections were accepted. Now it resumes its state file under a newer epoch, the robots
    resync, and every correction of the mission is accepted exactly once."""
    rng = np.random.default_rng(seed)
    m = mission(world=FAULTY)
    first = m.server("s1")
    agents = [m.agent(n) for n in NAMES]
    for a in agents:
        a.wait_for("connected")
    time.sleep(float(rng.uniform(0.3, 3.0)))
    first.p.send_signal(signal.SIGKILL)
    assert first.wait() == -signal.SIGKILL
    epoch1 = int(first.log.split(", epoch ")[1].split(",")[0])
    time.sleep(float(rng.uniform(0.1, 1.5)))
    second = m.server("s2")
    s, ags = _converged(m, "s2", NAMES, [second, *agents])
    assert s["resumed"] and s["epoch"] > epoch1
    for a, name in zip(ags, NAMES):
        assert s["accepted_through"][name] == a["corrections"] and a["server_epoch"] == s["epoch"]
    assert s["accepted_log"] == sum(a["corrections"] for a in ags)  # kept, none twice


def test_agent_sigkilled_and_restarted(mission):
    """Issue: the restarted agent numbered from 1 and the server dropped its corrections as
    duplicates. Now its state file gives it a newer epoch: all its new corrections are accepted."""
    rng = np.random.default_rng(3)
    m = mission(world=FAULTY)
    origin = f"{time.time():.3f}"
    server = m.server()
    hawk = m.agent("hawk")
    # killed mid-route, whatever the load: a kill after a wall-clock pause (the earlier version of
    # this test) came after spot's route and DONE on a loaded machine in 6 of 43 runs, the server
    # then ended the mission and the restarted agent found no server (exit 2)
    spot = m.agent("spot", "spot1", 180, "--clock-origin", origin, "--crash-after-moves", str(int(rng.integers(5, 40))))
    assert spot.wait() == -signal.SIGKILL
    assert "crashing after move" in spot.log and "route finished" not in spot.log, spot.log
    epoch1 = int(spot.log.split("epoch ")[1].split(",")[0])
    spot2 = m.agent("spot", "spot2", 180, "--clock-origin", origin)
    s, (h, sp) = _converged(m, "s", ["hawk", "spot2"], [server, hawk, spot2])
    assert sp["epoch"] > epoch1 and s["robot_epochs"]["spot"] == sp["epoch"]
    assert s["accepted_through"]["spot"] == sp["corrections"] and s["accepted_through"]["hawk"] == h["corrections"]
    assert s["accepted_log"] >= sp["corrections"] + h["corrections"]


def test_agent_restarted_without_state_file_asks_the_server(mission):
    m = mission()
    server = m.server()
    hawk = m.agent("hawk")
    spot = m.agent("spot", "spot1", 180, "--crash-after-moves", "10")  # mid-route, whatever the load
    assert spot.wait() == -signal.SIGKILL and "route finished" not in spot.log
    spot2 = m.agent("spot", "spot2", 180, "--no-state")
    s, (_, sp) = _converged(m, "s", ["hawk", "spot2"], [server, hawk, spot2])
    assert s["robot_epochs"]["spot"] == sp["epoch"] and s["accepted_through"]["spot"] == sp["corrections"]


def test_late_joiner_converges(mission):
    m = mission()
    server = m.server()
    hawk = m.agent("hawk")
    hawk.wait_for("connected")
    time.sleep(4.0)  # hawk has finished its route and waits for spot
    spot = m.agent("spot")
    s, (h, sp) = _converged(m, "s", NAMES[::-1], [server, hawk, spot])
    assert sp["resyncs"] >= 1 and s["accepted"] == h["corrections"] + sp["corrections"]


def _attack(m, stop, counts, replays):
    """An outsider without keys (Zenoh authentication off): forges every message type, captures
    and replays spot's real messages, sends oversized ones."""
    from semcov.sharing.zenoh_transport import open_session

    sess = open_session("client", connect=[m.ep], wait_s=30)
    up = {n: auth.up_key(m.key, n) for n in NAMES}
    bcast, to_spot = auth.bcast_key(m.key), auth.to_key(m.key, "spot")
    sess.declare_subscriber(up["spot"], lambda s: replays.append(bytes(s.payload.to_bytes())))
    rng = np.random.default_rng(7)
    fake = lambda m_: m_ + rng.bytes(16)  # noqa: E731
    big_epoch = 0xFFFFFF00
    k = 0
    while not stop.is_set():
        k += 1
        puts = [
            (up["hawk"], fake(wire.encode_delta(1, k, [k % 400], [4], 400, version=2, epoch=big_epoch))),
            (up["hawk"], wire.encode_delta(1, k, [k % 400], [4], 400)),  # the v1 forgery
            (bcast, fake(wire.encode_snapshot(255, 30000, np.full((20, 20), 4), version=2, epoch=big_epoch))),
            (bcast, wire.encode_snapshot(255, 30000, np.full((20, 20), 4))),  # the 408-byte snapshot
            (to_spot, fake(wire.encode_ack(1, [(0, 60000, big_epoch, 1), (1, 60000, big_epoch, 1)], version=2, epoch=big_epoch))),
            (up["spot"], fake(wire.encode_done(0, 0, epoch=big_epoch))),
            (up["hawk"], fake(wire.encode_done(1, 0, epoch=big_epoch))),
            (up["spot"], fake(wire.encode_resync(0, 0, version=2, epoch=big_epoch))),
            (up["spot"], bytes(wire.max_any_message_bytes((20, 20), 10, 2) + 100)),
        ]
        if replays:  # spot's own messages again, on its key and on hawk's
            old = replays[int(rng.integers(len(replays)))]
            puts += [(up["spot"], old), (up["hawk"], old)]
        for key, data in puts:
            sess.put(key, data)
            counts[key] = counts.get(key, 0) + 1
        time.sleep(0.05)
    sess.put(up["spot"], bytes(10_000_000))  # beyond Zenoh's configured limit
    sess.close()


def test_forged_messages_of_every_type_are_rejected(mission):
    """Issue: forged DELTAs as robot 1 were accepted, a forged SNAPSHOT replaced every map, a
    forged done stopped the server. Now each is rejected by its tag, the mission converges with
    every real correction accepted, and the rejections are counted."""
    m = mission(zenoh_auth=False)
    server = m.server()
    stop, counts, replays = threading.Event(), {}, []
    attacker = threading.Thread(target=_attack, args=(m, stop, counts, replays), daemon=True)
    attacker.start()
    agents = [m.agent(n) for n in NAMES]
    for a in agents:
        a.wait_for("exit", timeout=150)
    stop.set()
    attacker.join(timeout=30)
    s, ags = _converged(m, "s", NAMES, [server, *agents])
    assert s["accepted"] == sum(a["corrections"] for a in ags) and all(s["done"].values())
    rej = s["rejections"]
    assert rej["bad_tag"] > counts[auth.up_key(m.key, "hawk")] // 2 and "sender_mismatch" not in rej
    assert s["oversize_dropped"] > 0 and s["duplicates"] > 0 and replays
    for a in ags:
        assert a["rejections"]["bad_tag"] > 0 and a["server_epoch"] == s["epoch"]


def test_zenoh_authentication_and_access_control(mission):
    """With Zenoh authentication on (the default), an outsider cannot even connect, and a robot's
    credentials cannot publish on another robot's key or the broadcast key: the router drops those
    messages before the server sees them."""
    from semcov.sharing.zenoh_transport import open_session, zenoh_password

    m = mission()
    server = m.server()
    agents = [m.agent(n) for n in NAMES]
    agents[0].wait_for("connected")
    with pytest.raises(Exception, match="Unable to connect"):  # zenoh's ZError: credentials refused
        open_session("client", connect=[m.ep], wait_s=1.0)
    insider = open_session("client", connect=[m.ep], user=("hawk", zenoh_password(m.ring.robot("hawk"))))
    e = 0xFFFFFF00
    for k in range(1, 31):
        d = wire.encode_delta(0, k, [k], [4], 400, version=2, epoch=e)
        insider.put(auth.up_key(m.key, "spot"), auth.seal(m.ring.robot("hawk"), auth.up_key(m.key, "spot"), d))
        insider.put(auth.bcast_key(m.key), auth.seal(m.ring.robot("hawk"), auth.bcast_key(m.key),
                                                     wire.encode_snapshot(255, 30000, np.full((20, 20), 4), version=2, epoch=e)))
        insider.put(auth.to_key(m.key, "spot"), bytes(40))
    insider.close()
    s, ags = _converged(m, "s", NAMES, [server, *agents])
    assert "bad_tag" not in s["rejections"] and all("bad_tag" not in a["rejections"] for a in ags)
    assert s["accepted"] == sum(a["corrections"] for a in ags)


def test_unconverged_mission_exits_non_zero_and_says_why(mission):
    """Issue: every process exited 0 even when the mission did not converge."""
    m = mission()
    server = m.server("s", 12)
    hawk = m.agent("hawk", "hawk", 8)  # spot never starts
    codes = [server.wait(), hawk.wait()]
    assert codes == [3, 3], (server.log, hawk.log)
    s, h = m.out("s"), m.out("hawk")
    assert "not done" in s["exit_reason"] and "spot" in s["exit_reason"] and not s["done"]["spot"]
    assert "robots not flagged done ['spot']" in h["exit_reason"]
    assert "exit 3" in server.log and "exit 3" in hawk.log
