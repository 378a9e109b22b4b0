"""Protocol under faults: idempotent deltas, gaps resynced, no accepted correction lost, maps converge."""

import numpy as np
from hypothesis import given, settings, strategies as st

from semcov.sharing import wire
from semcov.sharing.faults import FaultPlan, LinkFaults
from semcov.sharing.sync import Codec, EndpointConfig, MapServer, RobotEndpoint
from semcov.sharing.transport import InProcessBus


def test_duplicates_and_reordering_apply_once_in_order():
    codec = Codec((4, 4))
    server = MapServer(np.full((4, 4), 6, np.int16), codec, [0, 1])
    m1 = codec.delta(0, 1, np.array([3]), np.array([4]))
    m2 = codec.delta(0, 2, np.array([3]), np.array([7]))
    server.handle(m2)  # early: held
    assert server.map.reshape(-1)[3] == 6
    server.handle(m1)
    server.handle(m1)  # duplicate
    assert server.map.reshape(-1)[3] == 7 and server.stats.accepted == 2 and server.stats.duplicates == 1


def _simulate(faults: FaultPlan, n_robots: int, seed: int, t_end: float = 120.0):
    rng = np.random.default_rng(seed)
    codec = Codec((10, 10))
    base = np.full((10, 10), 6, np.int16)
    bus = InProcessBus(faults)
    server = MapServer(base, codec, range(n_robots))
    eps = [RobotEndpoint(i, base, codec, EndpointConfig(rto_s=0.5, gap_timeout_s=0.3, resync_interval_s=1.0)) for i in range(n_robots)]
    names = [f"r{i}" for i in range(n_robots)]
    sent = []
    for k in range(int(t_end / 0.1)):
        t = k * 0.1
        for dst, data in bus.deliver(t):
            if dst == "server":
                for to, out in server.handle(data):
                    for j in (range(n_robots) if to is None else [to]):
                        bus.send("server", names[j], out, t)
            else:
                eps[names.index(dst)].receive(data, t)
        if k % 10 == 0:
            for n in names:
                bus.send("server", n, server.heartbeat(), t)
        for i, ep in enumerate(eps):
            for out in ep.due(t):
                bus.send(names[i], "server", out, t)
            if t < 30 and rng.random() < 0.1:
                cells = rng.choice(100, size=int(rng.integers(1, 4)), replace=False)
                cls = rng.integers(0, 10, size=cells.size)
                bus.send(names[i], "server", ep.correct(cells, cls, t), t)
                sent.append((i, ep.next_seq - 1))
    return server, eps, sent


@settings(max_examples=6, deadline=None)
@given(st.floats(0.0, 0.5), st.floats(0.0, 2.0), st.integers(0, 1000))
def test_converges_after_faults_stop(loss, delay, seed):
    faults = FaultPlan(LinkFaults(loss=loss, delay_s=delay, jitter_s=delay, reorder=0.2, duplicate=0.2), until_s=40.0, seed=seed)
    server, eps, sent = _simulate(faults, 3, seed)
    for i, ep in enumerate(eps):
        assert ep.settled and np.array_equal(ep.local, server.map), f"robot {i} diverged"
    # every correction a robot made was accepted exactly once, none lost
    for i in range(3):
        assert server.accepted_through(i) == sum(1 for r, _ in sent if r == i)
    assert len(server.log) == len(sent)


def test_gap_triggers_resync_with_snapshot():
    codec = Codec((3, 3))
    base = np.full((3, 3), 6, np.int16)
    ep = RobotEndpoint(0, base, codec, EndpointConfig(gap_timeout_s=0.5))
    ep.receive(codec.delta(wire.SERVER_ID, 2, np.array([1]), np.array([4])), 0.0)  # seq 1 missing
    assert ep.local.reshape(-1)[1] == 6 and ep.due(0.1) == []
    out = ep.due(0.6)
    assert len(out) == 1 and wire.decode(out[0]).kind == wire.RESYNC
    snap = base.copy()
    snap.reshape(-1)[[0, 1]] = [7, 4]
    ep.receive(wire.encode_snapshot(wire.SERVER_ID, 2, snap), 0.7)
    assert np.array_equal(ep.local, snap) and ep.settled
