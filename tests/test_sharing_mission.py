"""Issue 28: mission identity, snapshot authority, a checked state file, one server per file.

Replays of one mission's messages into the next mission on the same state file, snapshots and
acknowledgements forged by a robot that holds the broadcast key, damaged state files (a flipped bit
in a logged class or cell, a truncated or deleted WAL file, a lost head file) and a second server
on the same state file (docs/wire_format.md "Mission identity", "Durable server state")."""

import os
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from semcov.sharing import wire
from semcov.sharing.auth import bcast_key, seal
from semcov.sharing.simnet import SecureNet
from semcov.sharing.store import DamagedStateError, ServerStore, StateBusyError, StateError, state_key


def _run(net, t0, t1, rate=0.0):
    for t in net.ticks(t0, t1):
        if rate:
            net.random_corrections(t, rate)


def _spy_uplink(net):
    """Every message the robots put on their up keys, as (robot, bytes), in order (a tap on the
    real network, as an attacker on the router's port would see them)."""
    seen = []
    send = net._send

    def tap(src, dst, route, data, now):
        if route[0] == "up":
            seen.append((route[1], bytes(data)))
        send(src, dst, route, data, now)

    net._send = tap
    return seen


def _mission_to_completion(net, t_end=12.0):
    """Corrections until t = 5, then each robot announces DONE every second until the server has
    flagged every robot done; the store marks the mission complete (what the server process does
    when it exits converged)."""
    for t in net.ticks(0.0, t_end):
        if t < 5.0:
            net.random_corrections(t, 0.4)
        elif abs(t - round(t)) < 1e-9:
            for i, ep in enumerate(net.robots):
                net._send(net.names[i], "server", ("up", i), ep.done_message(), t)
        if t > 6.0 and net.server.all_done and net.converged():
            break
    assert net.server.all_done and net.converged()
    net.server.store.mark_complete()


def test_replayed_corrections_and_dones_of_mission_1_are_rejected_in_mission_2(tmp_path):
    """Issue: a second mission on the same state file accepted 56 of 56 replayed corrections, and
    replayed DONEs made the server exit "converged" before any robot started. Now mission 2 has
    another mission id, so none of mission 1's tags verifies."""
    net = SecureNet((8, 8), 2, tmp_path / "s.sqlite", seed=11)
    captured = _spy_uplink(net)
    _mission_to_completion(net)
    first = net.server.mission_id
    kinds = [d[0] >> 4 for _, d in captured]
    assert kinds.count(wire.DONE) >= 2 and sum(k in wire.DELTA_TYPES for k in kinds) >= 5
    net.kill_server()
    for i in range(len(net.robots)):
        net.kill_robot(i)  # mission 2 starts; no robot of it has started yet
    s2 = net.start_server()
    assert not s2.resumed and s2.mission_id != first and s2.log == []
    for k, (robot, data) in enumerate(captured):
        net.inject(("up", robot), data, 20.0 + 0.01 * k)
    _run(net, 20.0, 20.0 + 0.01 * len(captured) + 1.0)
    rej = s2.stats.rejections
    handshakes = kinds.count(wire.HELLO)
    assert s2.stats.accepted == 0 and s2.log == [] and (s2.map == 6).all()
    assert rej["bad_tag"] == len(captured) - handshakes  # every correction, DONE and RESYNC of mission 1
    assert not s2.all_done and all(s2.done_seq[r] is None for r in s2.expected)
    # the real robots of mission 2 then run their mission normally
    for i in range(len(net.robots)):
        net.start_robot(i, epoch=1)
    _run(net, 30.0, 35.0, rate=0.3)
    _run(net, 35.0, 45.0)
    assert net.converged() and net.every_correction_accepted() and s2.stats.accepted > 0


def test_a_replayed_mission_answer_does_not_bind_a_robot(tmp_path):
    """The MISSION answer must echo the nonce of one of the robot's outstanding HELLOs: one
    captured in mission 1 and replayed to a robot of mission 2 is rejected (`stale_mission`)."""
    net = SecureNet((6, 6), 1, tmp_path / "s.sqlite", seed=2)
    ep = net.robots[0]
    old_hello = ep.hello_message(0.0)
    answer = [d for _, d in net.server.handle(old_hello, None, origin=0)]
    assert len(answer) == 1 and answer[0][0] >> 4 == wire.MISSION
    net.kill_server()
    net.start_server(fresh=True)  # another mission
    net.kill_robot(0)
    r = net.start_robot(0, epoch=5)
    r.hello_message(1.0)  # a fresh HELLO is outstanding, with another nonce
    r.receive(answer[0], 1.0, broadcast=False)
    assert r.stats.rejections["stale_mission"] == 1 and r.mission_id is None
    _run(net, 1.0, 4.0)
    assert r.mission_id == net.server.mission_id and net.converged()


def test_robot_forged_snapshot_under_the_broadcast_key_is_rejected(tmp_path):
    """Issue: a robot holds the broadcast key, and robots accepted a SNAPSHOT under it: one forged
    snapshot made 3,687 corrections and a final map 40 cells wrong. Now (edition 3) nothing on the
    broadcast key verifies without the server's Ed25519 signature, and a snapshot verifies only
    under the recipient's own key, which only the server and that robot hold."""
    net = SecureNet((8, 8), 3, tmp_path / "s.sqlite", seed=4)
    _run(net, 0.0, 2.0)
    assert net.converged()
    insider = net.mission_security  # what every robot held in edition 2: the mission's broadcast key
    epoch = net.server.epoch
    for seq in (net.server.seq, net.server.seq + 1, 30000):
        forged = wire.encode_snapshot(255, seq, np.full((8, 8), 4, np.int16), version=2, epoch=epoch)
        net.inject(("bcast", None), seal(insider.keyring.server, bcast_key("sim"), forged), 2.0)
    _run(net, 2.0, 3.0)
    for ep in net.robots:
        assert ep.stats.rejections["bad_tag"] == 3 and (ep.view == 6).all() and (ep.local == 6).all()
    _run(net, 3.0, 12.0, rate=0.2)
    assert net.converged() and net.every_correction_accepted()
    assert net.server.stats.accepted == len(net.server.log) == len(net.sent)  # no correction made from a forged map


def test_robot_forged_heartbeat_cannot_acknowledge_another_robots_correction(tmp_path):
    """A heartbeat under the broadcast key saying "r1's corrections are accepted" must not make r1
    drop them: a robot's own acknowledgements count only when they come under its own key."""
    net = SecureNet((8, 8), 2, tmp_path / "s.sqlite", seed=6)
    _run(net, 0.0, 2.0)
    r1 = net.robots[1]
    insider = net.mission_security
    net.kill_server()  # nothing real acknowledges r1's next correction
    net.correct(1, [9], [3], 2.0)
    forged = wire.encode_ack(0, [(1, 1, r1.epoch, 1)], version=2, epoch=r1.server_epoch)
    net.inject(("bcast", None), seal(insider.keyring.server, bcast_key("sim"), forged), 2.1)
    _run(net, 2.0, 3.0)
    assert r1.acked == 0 and not r1.pending[1].acked  # still pending, still retransmitted
    net.start_server()
    _run(net, 3.0, 10.0)
    assert net.server.map.reshape(-1)[9] == 3 and net.converged() and net.every_correction_accepted()


# ---- the state file ------------------------------------------------------------------------------

FP = "test-fingerprint"
KEY = b"k" * 32


def _store(path, **kw):
    return ServerStore(path, FP, synchronous="NORMAL", mac_key=KEY, n_robots=2, classes=range(10), **kw)


def _write_entries(path, entries):
    """A new mission with `entries` (robot, cells, classes) accepted in robot epoch 7, committed
    one by one; returns the store's mission id."""
    st = _store(path)
    st.recover(100, epoch_floor=0)
    acc = {0: 0, 1: 0}
    for k, (robot, cells, classes) in enumerate(entries, start=1):
        acc[robot] += 1
        st.record_accept(k, robot, 7, acc[robot], np.array(cells), np.array(classes))
        st.record_robot(robot, 7, acc[robot], None)
        st.commit()
    mid = st.mission_id
    st.close()
    return mid


ENTRIES = [(0, [10, 11, 12, 13], [1, 2, 3, 4]), (1, [40, 41, 42, 43], [5, 6, 7, 8]), (0, [70, 71, 72, 73], [9, 8, 7, 6])]


def _flip(path, pattern: bytes, byte: int, bit: int):
    raw = bytearray(path.read_bytes())
    assert raw.count(pattern) == 1, "the blob must be found exactly once in the file"
    at = raw.index(pattern) + byte
    raw[at] ^= 1 << bit
    path.write_bytes(bytes(raw))


@pytest.mark.parametrize("what", ["class", "cell"])
def test_flipped_bit_in_a_logged_class_or_cell_is_named_and_recovery_resumes_before_it(tmp_path, what):
    """Issue: a flipped bit in a logged class crashed the server with a traceback; one in a cell was
    resumed silently. Now the entry's MAC names the entry, and --recover-to-last-good keeps the
    entries before it (and rebuilds the robot rows from them)."""
    p = tmp_path / "s.sqlite"
    _write_entries(p, ENTRIES)
    if what == "class":  # class 6 -> 7: still a valid class id, only the MAC can tell
        _flip(p, np.array(ENTRIES[1][2], "<i2").tobytes(), 2, 0)
    else:  # cell 40 -> 41: still on the grid
        _flip(p, np.array(ENTRIES[1][1], "<u4").tobytes(), 0, 0)
    with pytest.raises(DamagedStateError, match="log entry 2 .*MAC does not match.*1 entries before it are intact") as e:
        _store(p).recover(100, epoch_floor=0)
    assert e.value.entry == 2
    assert "--recover-to-last-good" in str(e.value)
    st = _store(p)  # the failed recovery released the lock
    r = st.recover(100, epoch_floor=0, repair=True)
    assert len(r.log) == 1 and r.log[0][3].tolist() == ENTRIES[0][1] and r.seq == 1
    assert r.robots == {0: (7, 1, None), 1: (7, 0, None)} and any("dropped 2" in n for n in r.repaired)
    st.close()
    st = _store(p)  # the repaired file passes every check
    r = st.recover(100, epoch_floor=0)
    assert len(r.log) == 1 and r.repaired == []
    st.close()


def test_entries_out_of_range_or_out_of_order_are_refused(tmp_path):
    """Entries whose MAC is right but whose content is impossible (written by a faulty server, or
    under the fixed checksum key) are refused too: a cell off the grid, a class outside the class
    table, a robot outside the team, a robot sequence that skips, a server sequence that jumps."""
    cases = [
        (dict(robot=0, cells=[100], classes=[1], server_seq=1, r_seq=1), "cell 100 outside the grid of 100 cells"),
        (dict(robot=0, cells=[5], classes=[12], server_seq=1, r_seq=1), r"class\(es\) \[12\] not in the class table"),
        (dict(robot=2, cells=[5], classes=[1], server_seq=1, r_seq=1), "robot 2 is not in the team of 2"),
        (dict(robot=0, cells=[5], classes=[1], server_seq=1, r_seq=2), "robot seq 2; expected 1"),
        (dict(robot=0, cells=[5], classes=[1], server_seq=2, r_seq=1), "server seq 2 after 0"),
    ]
    for k, (e, msg) in enumerate(cases):
        p = tmp_path / f"s{k}.sqlite"
        st = _store(p)
        st.recover(100, epoch_floor=0)
        st.record_accept(e["server_seq"], e["robot"], 7, e["r_seq"], np.array(e["cells"]), np.array(e["classes"]))
        st.commit()
        st.close()
        with pytest.raises(DamagedStateError, match=msg):
            _store(p).recover(100, epoch_floor=0)


_WRITER = textwrap.dedent("""
    import os, sys
    import numpy as np
    sys.path.insert(0, {root!r})
    from semcov.sharing.store import ServerStore
    st = ServerStore({path!r}, "test-fingerprint", synchronous="NORMAL", mac_key=b"k" * 32, n_robots=2, classes=range(10))
    st.recover(100, epoch_floor=0)
    for k in range(1, {n} + 1):
        st.record_accept(k, 0, 7, k, np.array([k]), np.array([k % 10]))
        st.record_robot(0, 7, k, None)
        st.commit()
    os._exit(0)  # like a SIGKILL: no close, no checkpoint, the WAL file stays
""")


def _killed_writer(path, n):
    subprocess.run([sys.executable, "-c", _WRITER.format(root=os.getcwd(), path=str(path), n=n)], check=True, timeout=60)
    wal = path.with_name(path.name + "-wal")
    assert wal.exists() and wal.stat().st_size > 0
    return wal


@pytest.mark.parametrize("how", ["deleted", "truncated"])
def test_lost_wal_is_detected_not_resumed_with_fewer_corrections(tmp_path, how):
    """Issue: a deleted or truncated WAL file started the server with fewer corrections. Now the
    head file, written after each commit, says how many entries were committed."""
    p = tmp_path / "s.sqlite"
    st = _store(p)  # the mission's start and two entries checkpointed into the main file
    st.recover(100, epoch_floor=0)
    for k in (1, 2):
        st.record_accept(k, 0, 7, k, np.array([k]), np.array([k]))
        st.record_robot(0, 7, k, None)
        st.commit()
    st.close()
    # a second life of the server commits 6 more and is killed: they live in the WAL only
    script = _WRITER.replace("range(1, {n} + 1)", "range(3, {n} + 1)")
    subprocess.run([sys.executable, "-c", script.format(root=os.getcwd(), path=str(p), n=8)], check=True, timeout=60)
    wal = p.with_name(p.name + "-wal")
    assert wal.stat().st_size > 0
    if how == "deleted":
        wal.unlink()
        p.with_name(p.name + "-shm").unlink(missing_ok=True)
    else:
        with open(wal, "r+b") as f:
            f.truncate(wal.stat().st_size // 2)
    with pytest.raises(DamagedStateError, match="head file records 8 committed entries, the log holds [0-7]"):
        _store(p).recover(100, epoch_floor=0)
    st = _store(p)
    r = st.recover(100, epoch_floor=0, repair=True)  # explicit: resume what is left
    assert 2 <= len(r.log) < 8 and r.resumed and r.robots[0] == (7, len(r.log), None)
    st.close()


def test_wal_deleted_right_after_the_mission_started_is_detected(tmp_path):
    """Everything of the mission, its start included, was in the deleted WAL: the file looks new,
    but the head file says a mission with committed entries existed."""
    p = tmp_path / "s.sqlite"
    wal = _killed_writer(p, 3)
    wal.unlink()
    p.with_name(p.name + "-shm").unlink(missing_ok=True)
    with pytest.raises(DamagedStateError, match="records 3 committed entries of mission .* which the file no longer holds"):
        _store(p).recover(100, epoch_floor=0)
    st = _store(p, fresh=True)  # --fresh: knowingly a new mission
    assert st.recover(100, epoch_floor=0).log == []
    st.close()


def test_missing_head_file_is_refused_unless_recovering(tmp_path):
    p = tmp_path / "s.sqlite"
    _write_entries(p, ENTRIES)
    p.with_name(p.name + ".head").unlink()
    with pytest.raises(DamagedStateError, match="head file .* is missing"):
        _store(p).recover(100, epoch_floor=0)
    st = _store(p)
    assert len(st.recover(100, epoch_floor=0, repair=True).log) == 3  # nothing dropped, head rewritten
    st.close()
    st = _store(p)
    assert len(st.recover(100, epoch_floor=0).log) == 3
    st.close()


def test_damaged_head_file_or_meta_is_refused_without_a_traceback(tmp_path):
    p = tmp_path / "s.sqlite"
    _write_entries(p, ENTRIES)
    head = p.with_name(p.name + ".head")
    raw = bytearray(head.read_bytes())
    raw[2] ^= 0x01  # '"format"' -> damaged JSON
    head.write_bytes(bytes(raw))
    with pytest.raises(DamagedStateError, match="head file .* is unreadable, so lost entries cannot be ruled out"):
        _store(p).recover(100, epoch_floor=0)
    st = _store(p)
    assert len(st.recover(100, epoch_floor=0, repair=True).log) == 3  # entries intact, head rewritten
    st.close()
    import sqlite3

    db = sqlite3.connect(p)
    db.execute("UPDATE meta SET v = 'x7' WHERE k = 'epoch'")
    db.commit()
    db.close()
    with pytest.raises(DamagedStateError, match="stored epoch 'x7' is not a number"):
        _store(p).recover(100, epoch_floor=0)


def test_the_state_key_makes_entries_unforgeable_without_the_team_keys(tmp_path):
    """A file written under one team's state key does not verify under another's."""
    from semcov.sharing.simnet import seeded_keyring

    a, b = state_key(seeded_keyring(["x", "y"], 1)), state_key(seeded_keyring(["x", "y"], 2))
    assert a != b and len(a) == 32
    p = tmp_path / "s.sqlite"
    st = ServerStore(p, FP, mac_key=a)
    st.recover(100, epoch_floor=0)
    st.record_accept(1, 0, 7, 1, np.array([3]), np.array([1]))
    st.record_robot(0, 7, 1, None)
    st.commit()
    st.close()
    with pytest.raises(DamagedStateError, match="log entry 1 .*MAC"):
        ServerStore(p, FP, mac_key=b).recover(100, epoch_floor=0)


# ---- one server per state file -----------------------------------------------------------------------


def test_second_store_on_the_same_file_is_refused_naming_the_holder(tmp_path):
    """Issue: a second server started on the same file and wrote 7 corrections into the first
    one's log. Now the lock file is held (flock) and its holder named."""
    p = tmp_path / "s.sqlite"
    st = _store(p)
    st.recover(100, epoch_floor=0)
    with pytest.raises(StateBusyError, match=f"in use by another server, pid {os.getpid()} on host {os.uname().nodename}"):
        _store(p)
    st.close()
    st2 = _store(p)  # free again once the holder closed it
    st2.recover(100, epoch_floor=0)
    st2.close()


def test_server_whose_file_was_taken_over_stops_before_writing(tmp_path):
    """The SQLite check behind the lock: with the lock file removed (or a file system without
    flock), a second server can open the file; the first one then finds another holder in the
    file at its next write transaction and stops instead of mixing logs."""
    p = tmp_path / "s.sqlite"
    st1 = _store(p)
    st1.recover(100, epoch_floor=0)
    st1.record_accept(1, 0, 7, 1, np.array([3]), np.array([1]))
    st1.record_robot(0, 7, 1, None)
    st1.commit()
    p.with_name(p.name + ".lock").unlink()
    st2 = _store(p)
    assert len(st2.recover(100, epoch_floor=0).log) == 1
    with pytest.raises(StateBusyError, match="another server took this state file over"):
        st1.record_accept(2, 0, 7, 2, np.array([4]), np.array([1]))
    st2.record_accept(2, 1, 7, 1, np.array([5]), np.array([2]))
    st2.record_robot(1, 7, 1, None)
    st2.commit()
    st2.close()
    st1.release()
    st = _store(p)
    r = st.recover(100, epoch_floor=0)
    assert [(e[1], e[2]) for e in r.log] == [(0, 1), (1, 1)]  # one history, no mixed entries
    st.close()


def test_state_errors_are_semcov_errors():
    assert issubclass(DamagedStateError, StateError) and issubclass(StateBusyError, StateError)
