"""Restarts (wire format v2, docs/wire_format.md "Epochs" and "Durable server state"): the server
killed at any point and restarted on its SQLite state keeps every acknowledged correction, its map,
its relay counter and per-robot counters, under a newer epoch; a restarted agent's corrections are
never taken for duplicates; lost state is detected, not ignored."""

import json
import shutil

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.mission.agent import next_epoch
from semcov.sharing.faults import FaultPlan, LinkFaults
from semcov.sharing.simnet import SecureNet
from semcov.sharing.store import DamagedStateError, ServerStore, StateError, fingerprint

FAULTS = LinkFaults(loss=0.3, delay_s=0.3, jitter_s=0.3, reorder=0.1, duplicate=0.1)


def _mission(net, t_end, corrections_until, events=(), rate=0.1):
    """Run `net`; events: {time: callable(net)}. Returns the acknowledged set at each event."""
    events = dict(events)
    seen = {}
    for t in net.ticks(0.0, t_end):
        if t < corrections_until:
            net.random_corrections(t, rate)
        for at in [a for a in events if abs(a - t) < 1e-9]:
            seen[at] = net.acknowledged()
            events.pop(at)(net)
    return seen


@pytest.mark.parametrize("seed", range(6))
def test_server_killed_at_a_random_point_keeps_every_acknowledged_correction(tmp_path, seed):
    rng = np.random.default_rng(seed)
    kill_at = round(float(rng.uniform(2.0, 25.0)), 1)
    down_s = round(float(rng.uniform(0.1, 3.0)), 1)
    mid = bool(rng.integers(2))
    net = SecureNet((10, 10), 3, tmp_path / "s.sqlite", seed=seed, faults=FaultPlan(FAULTS, until_s=40.0, seed=seed))
    before = {}

    def kill(n):
        before.update(map=n.server.map.copy(), seq=n.server.seq, epoch=n.server.epoch, log=len(n.server.log))
        n.kill_server(mid_batch=mid)

    seen = _mission(net, 90.0, 30.0, {kill_at: kill, round(kill_at + down_s, 1): lambda n: n.start_server()})
    s = net.server
    assert net.epochs_seen == [1, 2] and s.epoch > before["epoch"] and s.resumed
    assert net.converged(), "robots did not converge after the restart"
    assert seen[kill_at] <= net.accepted_keys(), "a correction acknowledged before the kill is missing"
    assert net.every_correction_accepted()  # exactly once, none taken for a duplicate
    assert s.seq >= before["seq"] - (1 if mid else 0) and len(s.log) >= before["log"] - (1 if mid else 0)
    assert all(ep.stats.server_epochs == 2 for ep in net.robots)  # every robot noticed the new epoch
    net.close()


def test_restart_resumes_the_same_map_and_counters(tmp_path):
    net = SecureNet((6, 6), 2, tmp_path / "s.sqlite", seed=3)
    _mission(net, 15.0, 10.0, rate=0.3)
    assert net.converged()
    s = net.server
    state = (s.map.copy(), s.seq, dict(s.expected), dict(s.robot_epoch), len(s.log))
    net.kill_server()
    s2 = net.start_server()
    assert np.array_equal(s2.map, state[0]) and (s2.seq, s2.expected, s2.robot_epoch, len(s2.log)) == state[1:]
    assert s2.epoch == s.epoch + 1
    # new corrections after the restart are accepted, relays continue the same counter
    before = s2.seq
    for t in net.ticks(15.0, 30.0):
        if t < 20.0:
            net.random_corrections(t, 0.3)
    assert net.converged() and net.every_correction_accepted() and net.server.seq > before
    net.close()


def test_uncommitted_batch_is_neither_acknowledged_nor_kept(tmp_path):
    net = SecureNet((4, 4), 1, tmp_path / "s.sqlite", seed=1)
    for _ in net.ticks(0.0, 2.0):
        pass
    net.correct(0, [3], [4], 2.0)
    net.kill_server(mid_batch=True)  # the server applies the delta, then dies before committing
    for _ in net.ticks(2.0, 3.0):
        pass
    assert net.robots[0].acked == 0
    s = net.start_server()
    assert s.accepted_through(0) == 0 and s.map.reshape(-1)[3] == 6  # rolled back with the transaction
    for _ in net.ticks(3.0, 12.0):
        pass
    assert net.converged() and net.server.map.reshape(-1)[3] == 4 and net.every_correction_accepted()
    net.close()


@pytest.mark.parametrize("how", ["state file", "no state file", "reused epoch"])
def test_agent_killed_and_restarted_is_never_taken_for_a_duplicate(tmp_path, how):
    """The issue's case: a restarted agent numbered from 1 had its corrections acknowledged as
    duplicates and dropped. Now: a new epoch from the state file, or asked of the server, or, with
    an epoch reused by mistake, detected from an ACK acknowledging more than it ever sent."""
    net = SecureNet((10, 10), 2, tmp_path / "s.sqlite", seed=5, faults=FaultPlan(FAULTS, until_s=25.0, seed=5))
    epoch = {"state file": 2, "no state file": None, "reused epoch": 1}[how]
    seen = _mission(net, 70.0, 30.0, {10.0: lambda n: n.kill_robot(1), 11.0: lambda n: n.start_robot(1, epoch=epoch)}, rate=0.2)
    r1 = net.robots[1]
    assert r1.epoch >= 2 and net.server.robot_epoch[1] == r1.epoch
    assert r1.next_seq > 1  # the new incarnation corrected cells...
    assert net.every_correction_accepted()  # ...and every one of them was accepted, none as a duplicate
    assert {k for k in seen[10.0] if k[0] == 0} <= net.accepted_keys()
    assert net.converged()
    net.close()


def test_stale_incarnation_is_told_the_current_epoch(tmp_path):
    net = SecureNet((5, 5), 1, tmp_path / "s.sqlite", seed=2)
    for t in net.ticks(0.0, 3.0):
        pass
    net.kill_robot(0)
    net.start_robot(0, epoch=7)
    for t in net.ticks(3.0, 6.0):
        if t == 3.0:
            net.correct(0, [1], [2], t)
    net.kill_robot(0)
    net.start_robot(0, epoch=3)  # a state file restored from an old copy: behind the server's 7
    for t in net.ticks(6.0, 15.0):
        if t == 6.0:
            net.correct(0, [2], [3], t)
    assert net.server.stats.rejections["stale_epoch"] >= 1
    assert net.robots[0].epoch == 8 and net.converged() and net.every_correction_accepted()
    assert net.server.map.reshape(-1)[[1, 2]].tolist() == [2, 3]
    net.close()


def test_server_that_lost_its_state_is_detected(tmp_path):
    net = SecureNet((5, 5), 2, tmp_path / "s.sqlite", seed=4)
    _mission(net, 10.0, 6.0, rate=0.5)
    assert net.converged() and net.robots[0].acked > 0
    net.kill_server()
    (tmp_path / "s.sqlite").unlink()
    for p in tmp_path.glob("s.sqlite-*"):
        p.unlink()
    with pytest.raises(DamagedStateError, match="records .* committed entries of mission"):
        net.start_server(epoch_floor=100)  # the head file beside it remembers the lost mission
    (tmp_path / "s.sqlite.head").unlink()  # the whole folder lost, head included
    old = net.robots[0].mission_id
    net.start_server(epoch_floor=100)  # a wiped state file: a new mission (new mission id), a newer epoch
    assert net.server.mission_id != old
    for _ in net.ticks(10.0, 25.0):
        pass
    # the robots hear nothing they can verify, ask HELLO again, learn of the other mission, report it
    assert all(any("now runs mission" in s for s in ep.state_lost) for ep in net.robots)
    # and resend every correction they hold into the new mission, which converges
    assert all(ep.mission_id == net.server.mission_id for ep in net.robots) and net.converged()
    net.close()


def test_state_file_checks(tmp_path):
    fp = fingerprint(np.zeros((2, 2), np.int16), {0, 1}, ["a"], "delta")
    st = ServerStore(tmp_path / "s.sqlite", fp)
    r = st.recover(4, epoch_floor=0)
    assert (r.epoch, r.seq, r.resumed) == (1, 0, False)
    st.record_accept(1, 0, 1, 1, np.array([3]), np.array([1]))
    st.record_robot(0, 1, 1, None)
    st.commit()
    st.close()
    # resumed, with the next epoch; a clock floor above the stored epoch wins
    st = ServerStore(tmp_path / "s.sqlite", fp)
    r = st.recover(4, epoch_floor=50)
    assert (r.epoch, r.seq, r.resumed, r.robots) == (50, 1, True, {0: (1, 1, None)}) and len(r.log) == 1
    st.close()
    # another world's state is refused
    other = fingerprint(np.ones((2, 2), np.int16), {0, 1}, ["a"], "delta")
    with pytest.raises(StateError, match="belongs to another mission"):
        ServerStore(tmp_path / "s.sqlite", other).recover(4)
    # a relay counter that disagrees with the log is refused
    copy = tmp_path / "c.sqlite"
    shutil.copy(tmp_path / "s.sqlite", copy)
    shutil.copy(tmp_path / "s.sqlite.head", tmp_path / "c.sqlite.head")
    st = ServerStore(copy, fp)
    st.db.execute("UPDATE meta SET v = '7' WHERE k = 'seq'")
    with pytest.raises(StateError, match="relay counter 7 disagrees"):
        st.recover(4)
    # a converged mission's file starts a new mission, with a still newer epoch
    st = ServerStore(tmp_path / "s.sqlite", fp)
    st.recover(4, epoch_floor=0)
    st.mark_complete()
    st.close()
    st = ServerStore(tmp_path / "s.sqlite", fp)
    r = st.recover(4, epoch_floor=0)
    assert (r.resumed, r.seq, r.log, r.epoch) == (False, 0, [], 52)
    st.close()


def test_agent_state_file(tmp_path):
    p = tmp_path / "a.json"
    e1 = next_epoch(p, "spot")
    e2 = next_epoch(p, "spot")
    assert e2 == e1 + 1 >= 2 and json.loads(p.read_text())["epoch"] == e2
    with pytest.raises(SemcovError, match="not the agent state of robot 'hawk'"):
        next_epoch(p, "hawk")
    p.write_text("{not json")
    with pytest.raises(SemcovError, match="unreadable agent state"):
        next_epoch(p, "spot")


from hypothesis import given, settings, strategies as st  # noqa: E402

_EVENT = st.tuples(st.floats(1.0, 28.0), st.sampled_from(["server", "server mid-batch", "robot state", "robot no state", "robot reused"]),
                   st.integers(0, 2), st.floats(0.1, 3.0))


@settings(max_examples=int(__import__("os").environ.get("SEMCOV_SCHEDULES", "10")), deadline=None)
@given(st.lists(_EVENT, min_size=1, max_size=4), st.floats(0.0, 0.4), st.integers(0, 10_000))
def test_any_schedule_of_kills_converges_with_every_acknowledged_correction(tmp_path_factory, events, loss, seed):
    """Any schedule of server and robot kills (each followed by a restart after a pause), under
    loss and delay until t = 35 s: every robot converges on the server's map, every correction
    acknowledged at any time is in the final log, and every correction of the live incarnations
    is accepted exactly once."""
    path = tmp_path_factory.mktemp("sched") / "s.sqlite"
    net = SecureNet((8, 8), 3, path, seed=seed, faults=FaultPlan(LinkFaults(loss=loss, delay_s=0.2, jitter_s=0.3, duplicate=0.1),
                                                                   until_s=35.0, seed=seed))
    plan = {}
    for at, what, robot, pause in events:
        at, back = round(at, 1), round(at + pause, 1)
        while at in plan or back in plan or back == at:
            at, back = round(at + 0.1, 1), round(back + 0.2, 1)
        if what.startswith("server"):
            plan[at] = lambda n, mid=what.endswith("batch"): n.server is not None and n.kill_server(mid_batch=mid)
            plan[back] = lambda n: n.server is None and n.start_server()
        else:
            epoch = {"robot state": "next", "robot no state": None, "robot reused": "same"}[what]
            plan[at] = lambda n, r=robot: n.kill_robot(r)

            def back_up(n, r=robot, e=epoch):
                if n.robots[r] is None:
                    last = max((s[1] for s in n.sent if s[0] == r), default=1)
                    n.start_robot(r, epoch={"next": last + 1, "same": last, None: None}[e])
            plan[back] = back_up
    acked = set()
    for t in net.ticks(0.0, 120.0):
        if t < 30.0:
            net.random_corrections(t, 0.1)
        if t in plan:
            plan.pop(t)(net)
        acked |= net.acknowledged()
    if net.server is None:
        net.start_server()
    for i, ep in enumerate(net.robots):
        if ep is None:
            net.start_robot(i, None)
    for _ in net.ticks(120.0, 160.0):
        pass
    assert net.converged()
    assert acked <= net.accepted_keys()
    assert net.every_correction_accepted()
    net.close()


def test_relays_overtaking_the_awaited_snapshot_are_not_taken_for_lost_state(tmp_path):
    """Agents started before their server: the first relays of the new server (seq 1, 2, ...) can
    arrive before the snapshot a robot asked for (taken at seq 0; another channel, a loaded host).
    They must wait for the snapshot rather than run ahead of it and make it look behind, which would
    read as a server that lost state (the agent would exit 4)."""
    net = SecureNet((5, 5), 2, tmp_path / "s.sqlite", seed=5)
    net.handshake(0)
    net.handshake(1)
    ep = net.robots[1]
    assert net.server.seq == 0 and ep.down == 0 and ep.mission_id == net.server.mission_id
    snap = net.server.snapshot(1)  # the answer to robot 1's request, taken at relay 0
    now = 0.5
    delta = net.correct(0, [3], [(int(net.server.map.reshape(-1)[3]) + 1) % 10], now)
    relays = [data for _, data in net.server.handle(delta, now, origin=0)]
    assert relays and net.server.seq == 1
    for data in relays:  # relay 1 overtakes the snapshot
        ep.receive(data, now)
    ep.receive(snap, now)
    assert ep.state_lost == []
    assert np.array_equal(ep.view, net.server.map)  # the snapshot, then the held relay on top
    net.close()
