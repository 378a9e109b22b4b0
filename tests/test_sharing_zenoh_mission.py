"""Issue 28 over Zenoh on loopback, as processes: mission 1's messages replayed into mission 2 on the
same state file, snapshots forged by a robot (Zenoh login on and off), a second server on the same
state file, a damaged state file (exit statuses and messages from docs/wire_format.md)."""

import json
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

pytest.importorskip("zenoh")

from semcov.sharing import auth, wire  # noqa: E402
from test_sharing_zenoh import NAMES, WORLD, _converged, missions  # noqa: E402


@pytest.fixture
def mission(tmp_path):
    yield from missions(tmp_path)


def _logged(path):
    """(robot name, bytes) of every message an agent's --wire-log says it put on the wire."""
    rows = [r.split(",") for r in path.read_text().splitlines()[1:]]
    return [(r[1], bytes.fromhex(r[6])) for r in rows if int(r[5]) > 0]


def test_mission_1_replayed_into_mission_2_over_zenoh_is_rejected(mission, tmp_path):
    """Issue: replayed into a second mission on the same state file, mission 1's corrections were
    all accepted and its DONEs made the server exit 0 "converged" 3 s in, before any robot started."""
    m = mission(zenoh_auth=False)  # the attacker needs no credentials to put on the up keys
    server = m.server("s1")
    agents = [m.agent(n, n, 180, "--wire-log", str(tmp_path / f"{n}.csv")) for n in NAMES]
    s1, _ = _converged(m, "s1", NAMES, [server, *agents])
    replay = _logged(tmp_path / "spot.csv") + _logged(tmp_path / "hawk.csv")
    kinds = [d[0] >> 4 for _, d in replay]
    assert kinds.count(wire.DONE) >= 2 and sum(k in wire.DELTA_TYPES for k in kinds) >= s1["accepted"] > 0  # with retransmissions
    second = m.server("s2", 12)  # mission 2 on the same state file; no robot of it starts
    second.wait_for("new mission")
    from semcov.sharing.zenoh_transport import open_session

    sess = open_session("client", connect=[m.ep], wait_s=10)
    time.sleep(1.0)
    for _ in range(2):  # twice, in the order they were sent
        for name, data in replay:
            sess.put(auth.up_key(m.key, name), data)
            time.sleep(0.002)
    sess.close()
    assert second.wait() == 3, second.log  # not "converged": nobody of mission 2 is done
    s2 = m.out("s2")
    assert s2["mission"] != s1["mission"] and not s2["resumed"]
    assert s2["accepted"] == 0 and s2["accepted_log"] == 0 and not any(s2["done"].values())
    assert s2["rejections"].get("bad_tag", 0) == 2 * (len(replay) - kinds.count(wire.HELLO))


def _forger(m, stop, counts, login: bool):
    """Robot hawk turned attacker: learns the mission id with its own HELLO, derives the mission's
    broadcast key (which every robot held in edition 2) and puts on the broadcast key, sealed with
    it, forged snapshots, relays (20 cells of class 4) and heartbeats flagging both robots done."""
    from semcov.sharing.zenoh_transport import open_session, zenoh_password

    user = ("hawk", zenoh_password(m.ring.robot("hawk"))) if login else None
    sess = open_session("client", connect=[m.ep], wait_s=60, user=user)
    sec = auth.Security(m.ring, m.key, list(NAMES))
    got = []
    sess.declare_subscriber(auth.to_key(m.key, "hawk"), lambda s: got.append(bytes(s.payload.to_bytes())))
    nonce = np.random.default_rng(5).bytes(16)
    mission_id = None
    while mission_id is None and not stop.is_set():
        sess.put(auth.up_key(m.key, "hawk"), sec.seal_hello(1, wire.encode_hello(1, nonce, epoch=0)))
        time.sleep(0.2)
        for d in list(got):
            if d[0] >> 4 == wire.MISSION and wire.decode(d).nonce == nonce:
                mission_id = wire.decode(d).mission
    assert mission_id is not None, "the server never answered HELLO with its mission"
    ring = auth.mission_keyring(m.ring, mission_id)
    k = 0
    while not stop.is_set():
        k += 1
        for epoch in (1, 0xFFFFFF00):
            for seq in (k, 30000):
                forged = {"snapshots": wire.encode_snapshot(255, seq, np.full((20, 20), 4), version=2, epoch=epoch),
                          "relays": wire.encode_delta(255, seq, list(range(20)), [4] * 20, 400, version=2, epoch=epoch),
                          "heartbeats": wire.encode_ack(seq, [(0, 0, epoch, wire.ACK_DONE), (1, 0, epoch, wire.ACK_DONE)],
                                                        version=2, epoch=epoch)}
                for what, msg in forged.items():
                    sess.put(auth.bcast_key(m.key), auth.seal(ring.server_key(), auth.bcast_key(m.key), msg))
                    counts[what] = counts.get(what, 0) + 1
        time.sleep(0.05)
    counts["mission_id"] = mission_id
    sess.close()


@pytest.mark.parametrize("login", [False, True])
def test_robot_forged_broadcasts_are_rejected_with_login_on_and_off(mission, login):
    """Issue: without login, one snapshot forged by a robot under the broadcast key led to 3,687
    corrections, a mission that never converged and a final map 40 cells wrong; relays and done
    flags could be forged the same way. Now (edition 3) a broadcast verifies only under the
    server's Ed25519 signature, which no robot can make: without login spot rejects every forged
    snapshot, relay and heartbeat (bad_tag), with login the router's access rules drop them first;
    the mission converges on the true map either way, no robot stopping early."""
    m = mission(zenoh_auth=login)
    server = m.server()
    server.wait_for("listening", timeout=120)
    stop, counts = threading.Event(), {}
    forger = threading.Thread(target=_forger, args=(m, stop, counts, login), daemon=True)
    forger.start()
    shares = {n: m.tmp / f"{n}.keys.json" for n in NAMES}  # each agent holds only its share: no server key
    for n, path in shares.items():
        auth.write_keys(auth.key_document(list(NAMES), m.keys, only=n), path)
    agents = [m.agent(n, n, 180, "--keys", str(shares[n])) for n in NAMES]
    for a in agents:
        a.wait_for("exit", timeout=170)
    stop.set()
    forger.join(timeout=30)
    s, (spot, hawk) = _converged(m, "s", NAMES, [server, *agents])
    assert min(counts["snapshots"], counts["relays"], counts["heartbeats"]) > 20 and counts["mission_id"].hex() == s["mission"]
    assert s["accepted"] == spot["corrections"] + hawk["corrections"] < 200  # no flood of corrections from a forged map
    forged_seen = spot["rejections"].get("bad_tag", 0)
    if login:
        assert forged_seen == 0  # the router never let hawk's credentials put on the broadcast key
    else:
        assert forged_seen > 30  # snapshots, relays and heartbeats: none verified
    assert all(s["done"].values())
    truth = _truth_map()
    assert s["map"] == spot["map"] == hawk["map"]
    assert int((np.array(s["map"]) != truth).sum()) <= int((np.array(_initial_map()) != truth).sum())


def _initial_map():
    from semcov.pipeline import load_world

    return load_world(WORLD).grid.classes


def _truth_map():
    from semcov.mission.truth import world_truth
    from semcov.pipeline import load_world

    truth = world_truth(load_world(WORLD))
    truth.advance(1e9)
    return truth.classes


def _cli(*args, timeout=60):
    return subprocess.run([sys.executable, "-m", "semcov.mission.server", WORLD, *args], capture_output=True, text=True, timeout=timeout)


def test_second_server_on_the_same_state_file_exits_5_naming_the_first(mission, tmp_path):
    """Issue: a second server started on the same state file and wrote into its log."""
    m = mission()
    first = m.server()
    first.wait_for("listening")
    other = _cli("--keys", str(m.keys), "--state", str(tmp_path / "s.sqlite"), "--endpoint", f"tcp/127.0.0.1:{_free_port()}",
                 "--max-wall-s", "5")
    assert other.returncode == 5, other.stderr
    assert f"in use by another server, pid {first.p.pid} on host" in other.stderr and "Traceback" not in other.stderr
    assert first.p.poll() is None  # the first one runs on undisturbed


def test_damaged_state_file_exits_4_without_traceback_and_recovers_on_request(tmp_path):
    """Issue: a flipped bit in a logged class crashed the server with a traceback (exit 1). Now:
    exit 4 naming the entry, and --recover-to-last-good resumes from the entries before it."""
    from semcov.pipeline import load_world
    from semcov.sharing.store import ServerStore, fingerprint, state_key
    from semcov.pipeline.sharing import keyring_for_world, world_codec

    world = load_world(WORLD)
    names = [r.name for r in world.team]
    ring = keyring_for_world(world)
    fp = fingerprint(world.grid.classes, world.taxonomy.ids, names, world_codec(world, 2).encoding)
    path = tmp_path / "s.sqlite"
    st = ServerStore(path, fp, mac_key=state_key(ring), n_robots=2, classes=world.taxonomy.ids)
    st.recover(400, epoch_floor=0)
    for k, (cells, classes) in enumerate([([1, 2, 3], [4, 4, 4]), ([50, 51, 52], [2, 3, 2]), ([90, 91], [6, 1])], start=1):
        st.record_accept(k, 0, 9, k, np.array(cells), np.array(classes))
        st.record_robot(0, 9, k, None)
        st.commit()
    st.close()
    raw = bytearray(path.read_bytes())
    at = raw.index(np.array([2, 3, 2], "<i2").tobytes())
    raw[at + 2] ^= 0x40  # class 3 -> 67, not in the class table
    path.write_bytes(bytes(raw))
    port = str(_free_port())
    bad = _cli("--state", str(path), "--endpoint", f"tcp/127.0.0.1:{port}", "--max-wall-s", "2")
    assert bad.returncode == 4, bad.stderr
    assert "log entry 2" in bad.stderr and "--recover-to-last-good" in bad.stderr and "Traceback" not in bad.stderr
    good = _cli("--state", str(path), "--endpoint", f"tcp/127.0.0.1:{port}", "--max-wall-s", "2", "--recover-to-last-good",
                "--out", str(tmp_path / "s.json"))
    assert good.returncode == 3, good.stderr  # resumed, then ended by --max-wall-s: nobody came
    assert "--recover-to-last-good: log entry 2" in good.stdout and "resumed 1 accepted corrections" in good.stdout
    doc = json.loads((tmp_path / "s.json").read_text())
    assert doc["accepted_log"] == 1 and doc["accepted_through"]["spot"] == 1 and doc["repaired"]


def _free_port():
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]

