"""Issue 28 item 2 in full (wire format v2 edition 3): the server signs what it broadcasts (relays and
heartbeats with their done flags) with Ed25519; robots verify with the server's public key and hold
no key that signs. A robot that holds the edition-2 broadcast key, its own key, or a signing key of
its own making can no longer forge a relay or a done flag; a genuine broadcast altered by one bit,
or replayed into another mission or onto a robot's own key, is rejected too."""

import json

import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.sharing import auth, wire
from semcov.sharing.auth import Keyring, Security, bcast_key, seal
from semcov.sharing.codec import Codec
from semcov.sharing.simnet import SecureNet


def _run(net, t0, t1, rate=0.0):
    for t in net.ticks(t0, t1):
        if rate:
            net.random_corrections(t, rate)


def _heartbeat_saying_everyone_is_done(net, epoch_of_server):
    """The ACK a robot would forge: every robot of the team done, its corrections accepted."""
    recs = [(i, 0, net.server.robot_epoch[i], wire.ACK_DONE) for i in range(len(net.names))]
    return wire.encode_ack(net.server.seq & 0xFFFF, recs, version=2, epoch=epoch_of_server)


def test_robots_hold_no_key_that_signs(tmp_path):
    """SecureNet's robots are built from their shares (own key + the server's public key): none of
    them holds the server key, and a share cannot seal a broadcast."""
    net = SecureNet((6, 6), 2, tmp_path / "s.sqlite", seed=3)
    _run(net, 0.0, 3.0, rate=0.3)
    _run(net, 3.0, 8.0)
    assert net.converged() and net.every_correction_accepted() and len(net.sent) > 0
    for i, ep in enumerate(net.robots):
        assert ep.base_security.base.server is None and set(ep.base_security.base.robots) == {net.names[i]}
        with pytest.raises(SemcovError, match="keys.server: missing"):
            ep.security.seal_down(None, wire.encode_ack(0, [], version=2, epoch=1))


def test_forged_relay_and_done_flags_are_rejected_whatever_key_the_robot_holds(tmp_path):
    """r0 turned attacker forges, on the broadcast key, a relay painting 10 cells class 4 and a
    heartbeat flagging every robot done, sealed with each key it might hold: the edition-2 broadcast
    key (every robot held it), its own key, and an Ed25519 key of its own. Every robot rejects all
    of them (bad_tag): no map changes, no robot believes the team done, and the mission then
    converges with every real correction accepted."""
    net = SecureNet((8, 8), 3, tmp_path / "s.sqlite", seed=4)
    _run(net, 0.0, 2.0)
    assert net.converged()
    server = net.server
    broadcast_key = net.mission_security.keyring.server  # the mission's HMAC broadcast key of edition 2
    own_key = net.robot_security(0).base.robot("r0")
    mine = Security(Keyring(bytes(range(32)), {}), "sim", net.names, server.mission_id)  # a signing key of its own
    relay = wire.encode_delta(255, server.seq + 1, list(range(10)), [4] * 10, 64, version=2, epoch=server.epoch)
    done = _heartbeat_saying_everyone_is_done(net, server.epoch)
    forgeries = []
    for m in (relay, done):
        forgeries += [seal(broadcast_key, bcast_key("sim"), m), seal(own_key, bcast_key("sim"), m),
                      mine.seal_down(None, m)]
    for f in forgeries:
        net.inject(("bcast", None), f, 2.0)
    _run(net, 2.0, 2.5)
    for ep in net.robots:
        assert ep.stats.rejections["bad_tag"] == len(forgeries) == 6
        assert (ep.view == 6).all() and (ep.local == 6).all()
        assert not any(ep.team_done.values())
    _run(net, 2.5, 12.0, rate=0.2)
    assert net.converged() and net.every_correction_accepted()
    assert not any(server.is_done(r) for r in range(3))  # nobody sent DONE: the server agrees


def test_genuine_heartbeat_with_one_bit_changed_is_rejected(tmp_path):
    """The server's real heartbeat, its done flag of r1 set (one bit): the signature no longer
    verifies; the unaltered heartbeat verifies and is taken."""
    net = SecureNet((6, 6), 2, tmp_path / "s.sqlite", seed=5)
    _run(net, 0.0, 2.0)
    hb = bytearray(net.server.heartbeat())
    assert len(hb) == wire.HEADER_V2 + 2 * wire.ACK_RECORD[2] + wire.SIGNATURE_BYTES  # a signature, not a tag
    flag_of_r1 = wire.HEADER_V2 + wire.ACK_RECORD[2] + 7
    assert hb[flag_of_r1] == 0
    hb[flag_of_r1] |= wire.ACK_DONE
    net.inject(("bcast", None), bytes(hb), 2.0)
    _run(net, 2.0, 2.1)
    for ep in net.robots:
        assert ep.stats.rejections["bad_tag"] == 1 and not ep.team_done.get(1, False)
    hb[flag_of_r1] &= ~wire.ACK_DONE & 0xFF
    before = [ep.stats.rejected for ep in net.robots]
    net.inject(("bcast", None), bytes(hb), 2.1)
    _run(net, 2.1, 2.2)
    assert [ep.stats.rejected for ep in net.robots] == before
    # a robot remembers broadcasts it verified, by their exact bytes: the altered one is still refused
    sec = net.robots[0].security
    assert sec.verify_down(0, bytes(hb), broadcast=True) and sec.verify_down(0, bytes(hb), broadcast=True)
    hb[flag_of_r1] |= wire.ACK_DONE
    with pytest.raises(SemcovError, match="not signed by the server"):
        sec.verify_down(0, bytes(hb), broadcast=True)


def test_genuine_relay_replayed_into_another_mission_or_onto_a_robots_key_is_rejected(tmp_path):
    """A relay the server signed in mission 1 does not verify in mission 2 (the signature covers the
    mission id), nor on a robot's own key (that needs the robot's tag)."""
    net = SecureNet((6, 6), 1, tmp_path / "s.sqlite", seed=6)
    _run(net, 0.0, 1.0)
    ep0 = net.robots[0]
    real = net.server.handle(ep0.correct(np.array([3]), np.array([2]), 1.0), 1.0, origin=0)
    relays = [data for to, data in real if to is None]
    assert len(relays) == 1 and len(relays[0]) == wire.HEADER_V2 + 3 + wire.SIGNATURE_BYTES
    other = Security(net.keyring, "sim", net.names, mission_id=bytes(16))
    assert other.mission_id != net.server.mission_id
    with pytest.raises(SemcovError, match="not signed by the server"):
        other.verify_down(0, relays[0], broadcast=True)
    assert net.server.security.verify_down(0, relays[0], broadcast=True) is True
    with pytest.raises(SemcovError, match="tag does not match"):
        net.server.security.verify_down(0, relays[0], broadcast=False)


def test_signed_broadcast_length_limits(tmp_path):
    """The longest valid signed relay on a grid is accepted by the decoder, one byte more is not;
    a signature on a type the server never broadcasts (SNAPSHOT) is refused; the codec's transport
    limit covers the longest signed broadcast."""
    codec = Codec((4, 4), 10, None, "delta", 2)
    cells = np.arange(16)
    longest = wire.encode_delta(255, 1, cells, np.full(16, 3), 16, version=2, epoch=1) + bytes(wire.SIGNATURE_BYTES)
    assert len(longest) == wire.max_message_bytes(wire.DELTA, (4, 4), 10, 2) - wire.TAG_BYTES + wire.SIGNATURE_BYTES
    assert wire.max_signed_bytes((4, 4), 10) == wire.max_message_bytes(wire.ACK, (4, 4), 10, 2) + 48  # a heartbeat of 255 records
    assert codec.decode(longest, signed=True).cells.tolist() == cells.tolist()
    with pytest.raises(SemcovError, match="longer than the longest valid one"):
        codec.decode(longest + b"\x00", signed=True)
    with pytest.raises(SemcovError, match="byte 0: SNAPSHOT version 2 is not a signed broadcast"):
        codec.decode(wire.encode_snapshot(255, 1, np.zeros((4, 4), np.int16), version=2, epoch=1) + bytes(64), signed=True)
    assert codec.max_bytes == max(wire.max_any_message_bytes((4, 4), 10, 2), wire.max_signed_bytes((4, 4), 10))
    with pytest.raises(SemcovError, match="truncated signature"):
        codec.decode(wire.encode_ack(1, [], version=2, epoch=1) + bytes(63), signed=True)


def test_robot_share_has_the_public_key_and_no_server_key(tmp_path):
    """`--only NAME` writes {"format", "verify", "robots": {NAME}}: the robot verifies broadcasts
    with it and cannot sign; a wrong or malformed "verify" is refused naming the field; a server
    started on a share is refused too (it needs the server key)."""
    names = ["a", "b"]
    full = auth.generate(names)
    (tmp_path / "w.yaml").write_text("robots:\n  - {name: a}\n  - {name: b}\n")
    auth.write_keys(full, tmp_path / "keys.json")
    assert auth.main([str(tmp_path / "w.yaml"), "--from", str(tmp_path / "keys.json"), "--only", "b", "--out", str(tmp_path / "b.json")]) == 0
    share = json.loads((tmp_path / "b.json").read_text())
    assert set(share) == {"format", "verify", "robots"} and set(share["robots"]) == {"b"}
    ring, whole = Keyring.load(tmp_path / "b.json"), Keyring.load(tmp_path / "keys.json")
    assert ring.server is None and ring.public_key() == whole.public_key() == auth.public_key_bytes(whole.server_key())
    mission = bytes(range(16))
    hb = Security(whole, "m", names, mission).seal_down(None, wire.encode_ack(0, [], version=2, epoch=1))
    assert Security(ring, "m", names, mission).verify_down(1, hb, broadcast=True) is True
    with pytest.raises(SemcovError, match="keys.server: missing"):
        Security(ring, "m", names, mission).seal_down(None, wire.encode_ack(0, [], version=2, epoch=1))
    with pytest.raises(SemcovError, match="keys.server: missing"):
        ring.server_key()
    other = auth.public_key_bytes(bytes(32)).hex()
    for doc, msg in (({**share, "verify": other, "server": full["server"]}, "verify: is not the public key of"),
                     ({**share, "verify": share["verify"][:-2]}, "verify: public key of 31 bytes; expected 32"),
                     ({**share, "verify": "zz" * 32}, "verify: not a hex string"),
                     ({"format": "semcov-keys/2", "robots": share["robots"]}, "server: missing"),
                     ({**share, "format": "semcov-keys/3"}, "format: expected one of")):
        with pytest.raises(SemcovError, match=msg):
            Keyring.from_doc(doc)
    assert Keyring.from_doc({**share, "verify": share["verify"], "server": full["server"]}).server_key() == bytes.fromhex(full["server"])


def test_server_started_on_robot_keys_exits_2_naming_the_server_key(tmp_path, capsys):
    """A file with every robot's key but no server key (what robots hold) cannot run the server: exit
    2 naming keys.server, and no state file is created."""
    from semcov.mission import server
    from semcov.sharing.auth import team_names

    world = "worlds/default_truth.yaml"
    full = auth.generate(team_names(world))
    shares = tmp_path / "robots.json"
    auth.write_keys({"format": "semcov-keys/2", "verify": auth.public_key_bytes(bytes.fromhex(full["server"])).hex(),
                     "robots": full["robots"]}, shares)
    code = server.main([world, "--keys", str(shares), "--state", str(tmp_path / "s.sqlite"), "--max-wall-s", "1"])
    assert code == server.EXIT_USAGE == 2
    assert "keys.server: missing" in capsys.readouterr().err
    assert not (tmp_path / "s.sqlite").exists()
