"""Authentication (docs/wire_format.md "Tag", "Epochs", "Threat model"): forged, altered,
redirected and replayed messages of every type are rejected with their reason counted, and the
honest mission still converges with every correction accepted."""

import json
import os

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.sharing import auth, wire
from semcov.sharing.auth import Keyring, Security, bcast_key, seal, to_key, up_key
from semcov.sharing.simnet import SecureNet, seeded_keyring
from semcov.pipeline.sharing import keyring_for_world

ATTACKER = np.random.default_rng(99).bytes(32)  # a key the attacker made up


def _net(tmp_path, n=2, seed=0):
    net = SecureNet((8, 8), n, tmp_path / "s.sqlite", seed=seed)
    for _ in net.ticks(0.0, 2.0):  # every robot has the server's epoch and the first snapshot
        pass
    assert net.converged()
    return net


def _run(net, t0, t1):
    for _ in net.ticks(t0, t1):
        pass


def test_tag_binds_key_message_and_key_expression():
    k = bytes(range(32))
    m = wire.encode_delta(0, 258, [5, 399], [4, -1], 400, version=2, epoch=7)
    sealed = seal(k, "semcov/mission/up/spot", m)
    assert sealed.hex(" ") == ("12 00 01 02 00 00 00 07 00 05 04 01 8f ff 9b 43 16 09 3d 9e 10 52 0c d5 ef 1b ea 91 4e c3")
    auth.verify(k, "semcov/mission/up/spot", sealed)
    for key, ctx, data in [
        (ATTACKER, "semcov/mission/up/spot", sealed),  # another key
        (k, "semcov/mission/up/hawk", sealed),  # another key expression
        (k, "semcov/mission/up/spot", sealed[:9] + b"\x06" + sealed[10:]),  # one body byte changed
        (k, "semcov/mission/up/spot", sealed[:-1]),  # truncated tag
        (k, "semcov/mission/up/spot", b"\x12"),
    ]:
        with pytest.raises(SemcovError, match="auth: byte"):
            auth.verify(key, ctx, data)


def test_forged_deltas_as_another_robot_are_rejected_and_its_real_ones_accepted(tmp_path):
    """Issue: 30 forged DELTAs as robot 1 were accepted, and robot 1's real corrections then
    dropped as duplicates."""
    net = _net(tmp_path)
    for s in range(1, 31):  # header says robot 1, its uplink key, a made-up key
        m = wire.encode_delta(1, s, [s % 64], [4], 64, version=2, epoch=net.robots[1].epoch)
        net.inject(("up", 1), seal(ATTACKER, up_key("sim", "r1"), m), 2.0)
    for s in range(1, 31):  # robot 0 (holds only its own key) forges robot 1's header on its own key
        m = wire.encode_delta(1, s, [s % 64], [4], 64, version=2, epoch=net.robots[1].epoch)
        net.inject(("up", 0), net.mission_security.seal_up(0, m), 2.0)
    _run(net, 2.0, 3.0)
    rej = net.server.stats.rejections
    assert rej["bad_tag"] == 30 and rej["sender_mismatch"] == 30 and net.server.stats.accepted == 0
    assert (net.server.map == 6).all()
    for t in net.ticks(3.0, 10.0):
        if t < 5.0:
            net.random_corrections(t, 0.5)
    assert net.server.accepted_through(1) == net.robots[1].next_seq - 1 > 0  # robot 1's real ones, all
    assert net.converged() and net.every_correction_accepted()


def test_forged_snapshot_on_the_broadcast_key_is_rejected(tmp_path):
    """Issue: one 408-byte SNAPSHOT with sender 255 and a far sequence number on the broadcast key
    replaced every robot's map and made them ignore all real relays."""
    net = _net(tmp_path)
    epoch = net.server.epoch
    forged = wire.encode_snapshot(255, 30000, np.full((8, 8), 4, np.int16), version=2, epoch=epoch + 5)
    net.inject(("bcast", None), seal(ATTACKER, bcast_key("sim"), forged), 2.0)
    # the same with a copy of a robot's own key (an insider) on the broadcast key: wrong key too
    net.inject(("bcast", None), seal(net.mission_security.keyring.robot("r0"), bcast_key("sim"), forged), 2.0)
    _run(net, 2.0, 3.0)
    for ep in net.robots:
        assert ep.stats.rejections["bad_tag"] == 2 and ep.server_epoch == epoch and (ep.view == 6).all()
    for t in net.ticks(3.0, 10.0):
        if t < 5.0:
            net.random_corrections(t, 0.5)
    assert net.converged() and all(ep.stats.relays_applied > 0 for ep in net.robots)


def test_insider_cannot_forge_unicast_snapshot_or_ack_for_another_robot(tmp_path):
    """Robot r0 holds the broadcast key, but the server's messages to r1 use r1's own key."""
    net = _net(tmp_path)
    e = net.server.epoch
    snap = wire.encode_snapshot(255, 500, np.full((8, 8), 4, np.int16), version=2, epoch=e)
    ack = wire.encode_ack(0, [(1, 40, net.robots[1].epoch, 1)], version=2, epoch=e)
    for m in (snap, ack):
        net.inject(("to", 1), seal(net.mission_security.keyring.server, to_key("sim", "r1"), m), 2.0)  # broadcast key on r1's key
        net.inject(("to", 1), seal(net.mission_security.keyring.robot("r0"), to_key("sim", "r1"), m), 2.0)  # r0's key
    net.correct(1, [9], [3], 2.0)
    _run(net, 2.0, 2.1)
    r1 = net.robots[1]
    assert r1.stats.rejections["bad_tag"] == 4 and (r1.view == 6).all() and not r1.team_done.get(1, False)
    _run(net, 2.1, 6.0)
    assert net.converged() and net.server.map.reshape(-1)[9] == 3


def test_forged_ack_done_and_resync_are_rejected(tmp_path):
    net = _net(tmp_path)
    e, r0 = net.server.epoch, net.robots[0]
    net.correct(0, [5], [2], 2.0)
    net.kill_server()  # nothing reaches the robot but the forgeries
    net.start_server()
    for _ in net.ticks(2.0, 2.05):
        pass
    forged_ack = wire.encode_ack(9, [(0, 1, r0.epoch, 1), (1, 0, 1, 1)], version=2, epoch=e + 1)
    net.inject(("to", 0), seal(ATTACKER, to_key("sim", "r0"), forged_ack), 2.1)
    net.inject(("bcast", None), seal(ATTACKER, bcast_key("sim"), forged_ack), 2.1)
    forged_done = wire.encode_done(1, 0, epoch=net.robots[1].epoch)  # "r1 is done" (it is not)
    net.inject(("up", 1), seal(ATTACKER, up_key("sim", "r1"), forged_done), 2.1)
    forged_resync = wire.encode_resync(1, 0, version=2, epoch=net.robots[1].epoch)
    for _ in range(5):
        net.inject(("up", 1), seal(ATTACKER, up_key("sim", "r1"), forged_resync), 2.1)
    snaps = net.server.stats.snapshots
    net.step(2.1)
    assert r0.stats.rejections["bad_tag"] == 2 and r0.pending and not any(p.acked for p in r0.pending.values())
    assert not net.server.is_done(1) and net.server.stats.snapshots == snaps
    assert net.server.stats.rejections["bad_tag"] == 6
    _run(net, 2.2, 8.0)
    assert net.converged() and net.every_correction_accepted()


def test_replays_are_duplicates_or_stale(tmp_path):
    net = _net(tmp_path)
    first = net.correct(0, [3], [4], 2.0)
    _run(net, 2.0, 3.0)
    net.correct(1, [3], [7], 3.0)  # robot 1 overwrites cell 3 afterwards
    _run(net, 3.0, 4.0)
    assert net.server.map.reshape(-1)[3] == 7
    # same epoch: a duplicate, acknowledged, not applied again
    dup = net.server.stats.duplicates
    net.inject(("up", 0), first, 4.0)
    _run(net, 4.0, 5.0)
    assert net.server.stats.duplicates == dup + 1 and net.server.map.reshape(-1)[3] == 7
    # on another robot's key: its tag fails
    net.inject(("up", 1), first, 5.0)
    # after robot 0 restarts (new epoch), its old message is stale
    net.kill_robot(0)
    net.start_robot(0, epoch=2)
    _run(net, 5.0, 6.0)
    net.correct(0, [4], [5], 6.0)
    _run(net, 6.0, 7.0)
    net.inject(("up", 0), first, 7.0)
    old_relay_from_epoch_1 = net.server.snapshot(0)
    net.kill_server()
    net.start_server()
    _run(net, 7.0, 9.0)
    net.inject(("to", 0), old_relay_from_epoch_1, 9.0)  # a snapshot of the server's previous epoch
    _run(net, 9.0, 10.0)
    rej = net.server.stats.rejections
    assert rej["stale_epoch"] == 0  # the stale replay went to the server that was then killed
    assert net.robots[0].stats.rejections["stale_epoch"] == 1
    assert net.server.map.reshape(-1)[3] == 7 and net.converged()


def test_stale_epoch_replay_is_rejected_by_the_server(tmp_path):
    net = _net(tmp_path)
    first = net.correct(0, [3], [4], 2.0)
    _run(net, 2.0, 3.0)
    net.kill_robot(0)
    net.start_robot(0, epoch=2)
    net.correct(0, [4], [5], 3.0)
    _run(net, 3.0, 4.0)
    net.correct(1, [3], [7], 4.0)
    _run(net, 4.0, 5.0)
    net.inject(("up", 0), first, 5.0)
    _run(net, 5.0, 6.0)
    assert net.server.stats.rejections["stale_epoch"] == 1 and net.server.map.reshape(-1)[3] == 7


def test_v1_downgrade_and_oversize_are_rejected(tmp_path):
    net = _net(tmp_path)
    v1 = wire.encode_delta(0, 1, [3], [4], 64)
    net.inject(("up", 0), v1, 2.0)
    v1_signed = seal(net.mission_security.keyring.robot("r0"), up_key("sim", "r0"), v1)  # a v1 body under a valid tag
    net.inject(("up", 0), v1_signed, 2.0)
    net.inject(("up", 0), bytes(net.codec.max_bytes + 1), 2.0)
    _run(net, 2.0, 3.0)
    rej = net.server.stats.rejections
    assert rej["bad_tag"] == 1 and rej["malformed"] == 1 and rej["too_long"] == 1 and (net.server.map == 6).all()


def test_keyring_validation(tmp_path):
    ring = seeded_keyring(["a", "b"], 0)
    doc = {"format": "semcov-keys/1", "server": ring.server.hex(), "robots": {"a": ring.robot("a").hex()}}
    assert Keyring.from_doc(doc).robot("a") == ring.robot("a")
    with pytest.raises(SemcovError, match="keys.robots: no key for robot 'b'"):
        Keyring.from_doc(doc).robot("b")
    for bad, msg in [
        ({**doc, "server": "00" * 8}, "key of 8 bytes"),
        ({**doc, "server": "zz"}, "not a hex string"),
        ({**doc, "robots": {"a": ring.server.hex()}}, "every key must be distinct"),
        ({"robots": {}}, "server: missing"),
        ({**doc, "extra": 1}, "unknown field"),
        ({**doc, "format": "x"}, "format"),
    ]:
        with pytest.raises(SemcovError, match=msg):
            Keyring.from_doc(bad)
    p = tmp_path / "k.json"
    auth.write_keys(auth.generate(["a", "b"]), p)
    assert (p.stat().st_mode & 0o777) == 0o600 and set(Keyring.load(p).robots) == {"a", "b"}
    assert Keyring.load(p).server != Keyring.load(p).robot("a")
    with pytest.raises(SemcovError, match="key file not found"):
        Keyring.load(tmp_path / "missing.json")


def test_keys_from_the_world_file(tmp_path):
    import yaml

    from semcov.maps.sources import load_world

    doc = yaml.safe_load(open("worlds/default_truth.yaml"))
    names = [r["name"] for r in doc["robots"]]
    keys = auth.generate(names)
    auth.write_keys(keys, tmp_path / "keys.json")
    doc["sharing"] = {**doc["sharing"], "auth": {"key_file": "keys.json"}}
    (tmp_path / "w.yaml").write_text(yaml.safe_dump(doc))
    ring = keyring_for_world(load_world(tmp_path / "w.yaml"))
    assert ring.robot("spot") == bytes.fromhex(keys["robots"]["spot"])
    doc["sharing"]["auth"] = {"keys": keys}  # inline: demo worlds only
    (tmp_path / "w2.yaml").write_text(yaml.safe_dump(doc))
    assert keyring_for_world(load_world(tmp_path / "w2.yaml")).server == bytes.fromhex(keys["server"])
    del doc["sharing"]["auth"]
    (tmp_path / "w0.yaml").write_text(yaml.safe_dump(doc))
    assert keyring_for_world(load_world(tmp_path / "w0.yaml")) is None
    doc["sharing"]["auth"] = {"key_file": "k", "keys": keys}
    (tmp_path / "w3.yaml").write_text(yaml.safe_dump(doc))
    with pytest.raises(SemcovError, match="exactly one of key_file, keys"):
        load_world(tmp_path / "w3.yaml")


def test_processes_refuse_to_run_without_keys(tmp_path, capsys):
    import yaml

    from semcov.mission import agent, server

    doc = yaml.safe_load(open("worlds/default_truth.yaml"))
    del doc["sharing"]["auth"]  # the shipped world names demo keys; this copy names none
    world = tmp_path / "nokeys.yaml"
    world.write_text(yaml.safe_dump(doc))
    assert server.main([str(world), "--state", "/nonexistent/never-written.sqlite"]) == 2
    assert agent.main([str(world), "--robot", "spot", "--no-state"]) == 2
    assert capsys.readouterr().err.count("no keys") == 2


@pytest.mark.parametrize("world", ["worlds/default_truth.yaml", "worlds/default_truth_faults.yaml"])
def test_example_worlds_name_demo_keys_for_their_team(world):
    """The shipped closed-loop worlds name their own (public, demo) key file: the server and every
    robot of the team find a distinct key there, so the processes start without --keys."""
    from semcov.maps.sources import load_world

    w = load_world(world)
    assert w.sharing.auth is not None and w.sharing.auth.key_file.endswith(".keys.json")
    ring = keyring_for_world(w)
    names = [r.name for r in w.team]
    ring.require(names)
    assert set(ring.robots) == set(names) and len({ring.server, *ring.robots.values()}) == len(names) + 1
    assert "DEMO keys" in open(world).read()  # says so where a user copies the world from


def test_auth_cli_refuses_to_overwrite_keys_without_force(tmp_path, capsys):
    """`python -m semcov.sharing.auth` never silently replaces a team's keys: an existing --out is
    refused (exit 2, file untouched) unless --force, which writes new keys with mode 0600 even over
    a world-readable file; fresh files are 0600 under a permissive umask too."""
    world = "worlds/default_truth.yaml"
    out = tmp_path / "keys.json"
    old = os.umask(0)  # the most permissive umask: the mode must still be 0600
    try:
        assert auth.main([world, "--out", str(out)]) == 0
    finally:
        os.umask(old)
    assert (out.stat().st_mode & 0o777) == 0o600
    first = out.read_bytes()
    Keyring.load(out).require(["spot", "hawk"])
    capsys.readouterr()
    assert auth.main([world, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "key file exists" in err and "--force" in err and str(out) in err
    assert out.read_bytes() == first
    assert auth.main([world, "--from", str(out), "--only", "spot", "--out", str(out)]) == 2  # a share over its source too
    assert out.read_bytes() == first
    out.chmod(0o644)
    assert auth.main([world, "--out", str(out), "--force"]) == 0
    assert (out.stat().st_mode & 0o777) == 0o600 and out.read_bytes() != first
    assert Keyring.load(out).server != Keyring.from_doc(json.loads(first)).server
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keys.json"]  # no temporary file left behind
    with pytest.raises(SemcovError, match="key file exists"):
        auth.write_keys(auth.generate(["a"]), out)
    with pytest.raises(SemcovError, match="does not exist"):
        auth.write_keys(auth.generate(["a"]), tmp_path / "no" / "keys.json")
    with pytest.raises(SemcovError, match="is a folder"):
        auth.write_keys(auth.generate(["a"]), tmp_path, force=True)


def test_security_requires_known_robots():
    sec = Security(seeded_keyring(["a"], 1), "m", ["a"])
    with pytest.raises(SemcovError, match="no robot with index 3"):
        sec.seal_up(3, b"\x12")
