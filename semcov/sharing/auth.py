"""Message authentication for wire format version 2 (edition 3): per-robot keys with
HMAC-SHA-256-128 tags, and the server's Ed25519 signature on what it broadcasts.

Every v2 message but a broadcast ends with a 16-byte tag

    tag = HMAC-SHA-256(key, b"semcov/2" 0x00 || key expression (UTF-8) || 0x00 || header || body)[:16]

so it binds the sender id, sequence number and epoch (all in the header) and the Zenoh key
expression the message travels on (a message cannot be replayed onto another robot's key). `key` is
the mission key `mission_key(long-term key, mission id)`, so no message verifies in another mission
than its own; only HELLO and MISSION, the handshake by which a robot learns the mission id, are
tagged under the long-term keys (tag domain "semcov/2 hello"). What the server broadcasts (relays
and heartbeats, on semcov/K/bcast) ends instead with a 64-byte Ed25519 signature

    signature = Ed25519-Sign(server signing key, "semcov/2 signed" 0x00 || mission id || key expression || 0x00 || header || body)

made with a key derived from the server's secret key (`signing_key`); robots verify it with the
server's public key and cannot make one. Keys:

    robot -> server   semcov/K/up/<robot>    the robot's own key            (server and that robot hold it)
    server -> robot   semcov/K/to/<robot>    the same per-robot key
    server -> all     semcov/K/bcast         the server's signature         (only the server can sign; robots verify)

A key file (JSON or YAML) holds {"format": "semcov-keys/2", "server": HEX, "robots": {NAME: HEX}}
("semcov-keys/1" files are read too); each key is 16..64 random bytes (32 by default). The server
needs every robot's key and its own; a robot needs its own key and the server's public key: its
share (`--only NAME`) is {"format", "verify": the server's 32-byte public key (HEX), "robots":
{NAME: HEX}}, with no server key. `python -m semcov.sharing.auth WORLD --out keys.json` writes
fresh keys (`secrets.token_bytes`) for a world's team; it never replaces an existing file without
`--force` (exit 2), and writes mode 0600.

A robot therefore cannot forge another robot's uplink, the server's messages to another robot
(under that robot's key), nor a relay or heartbeat (done flags included) for the others.
"""

from __future__ import annotations

import argparse
import hmac
import json
import os
import secrets
import sys
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Mapping, Sequence

from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from semcov.core.errors import SemcovError

TAG_BYTES = 16
SIGNATURE_BYTES = 64  # Ed25519, on the server's broadcasts (edition 3)
PUBLIC_KEY_BYTES = 32
VERIFIED_KEPT = 16  # broadcasts whose signature a robot remembers having verified (identical bytes are not checked again)
KEY_MIN, KEY_MAX, KEY_DEFAULT = 16, 64, 32  # bytes
FORMAT = "semcov-keys/2"  # what is written; "semcov-keys/1" (no "verify") is read too
FORMATS = ("semcov-keys/1", FORMAT)
_DOMAIN = b"semcov/2\x00"
_SIGN_SEED = b"semcov broadcast signing key\x00"
_SIG_DOMAIN = b"semcov/2 signed\x00"


def up_key(mission: str, robot: str) -> str:
    """Key expression of robot -> server messages."""
    return f"semcov/{mission}/up/{robot}"


def to_key(mission: str, robot: str) -> str:
    """Key expression of server -> one robot messages."""
    return f"semcov/{mission}/to/{robot}"


def bcast_key(mission: str) -> str:
    """Key expression of server -> every robot messages."""
    return f"semcov/{mission}/bcast"


@lru_cache(maxsize=1024)
def _prefix(context: str) -> bytes:
    return _DOMAIN + context.encode("utf-8") + b"\x00"


def tag(key: bytes, context: str, msg: bytes | memoryview) -> bytes:
    """The 16-byte tag of `msg` (header + body) sent on key expression `context`:
    HMAC-SHA-256(key, "semcov/2" 0x00 || context || 0x00 || msg), first 16 bytes."""
    return hmac.digest(key, _prefix(context) + bytes(msg), "sha256")[:TAG_BYTES]


def seal(key: bytes, context: str, msg: bytes) -> bytes:
    """`msg` followed by its tag."""
    return bytes(msg) + tag(key, context, msg)


def verify(key: bytes, context: str, data: bytes) -> None:
    """Raise SemcovError unless the last 16 bytes of `data` are the tag of the rest on `context`."""
    if len(data) < TAG_BYTES + 1:
        raise SemcovError(f"auth: byte 0: message of {len(data)} bytes cannot hold a {TAG_BYTES}-byte tag")
    view = memoryview(data)
    want = tag(key, context, view[: len(data) - TAG_BYTES])
    if not hmac.compare_digest(want, bytes(view[len(data) - TAG_BYTES :])):
        raise SemcovError(f"auth: byte {len(data) - TAG_BYTES}: tag does not match the key of {context}")


def _hex_bytes(value: object, where: str, expected: str) -> bytes:
    """`value` read as a hex string (the error names `where` and the `expected` size)."""
    if not isinstance(value, str):
        raise SemcovError(f"{where}: expected a hex string of {expected}, got {type(value).__name__}")
    try:
        return bytes.fromhex(value)
    except ValueError:
        raise SemcovError(f"{where}: not a hex string") from None


def _key(value, where: str) -> bytes:
    raw = _hex_bytes(value, where, f"{KEY_MIN}..{KEY_MAX} bytes")
    if not KEY_MIN <= len(raw) <= KEY_MAX:
        raise SemcovError(f"{where}: key of {len(raw)} bytes; expected {KEY_MIN}..{KEY_MAX} random bytes")
    return raw


def signing_key(server_key: bytes) -> Ed25519PrivateKey:
    """The server's Ed25519 key for its broadcasts, derived from its long-term secret key:
    seed = HMAC-SHA-256(server key, "semcov broadcast signing key" 0x00) (32 bytes)."""
    return Ed25519PrivateKey.from_private_bytes(hmac.digest(server_key, _SIGN_SEED, "sha256"))


def public_key_bytes(server_key: bytes) -> bytes:
    """The 32-byte Ed25519 public key of `signing_key(server_key)` (what robots verify with)."""
    from cryptography.hazmat.primitives.serialization import Encoding, PublicFormat

    return signing_key(server_key).public_key().public_bytes(Encoding.Raw, PublicFormat.Raw)


def _public_key(value: object, where: str) -> bytes:
    raw = _hex_bytes(value, where, f"{PUBLIC_KEY_BYTES} bytes")
    if len(raw) != PUBLIC_KEY_BYTES:
        raise SemcovError(f"{where}: public key of {len(raw)} bytes; expected {PUBLIC_KEY_BYTES} (Ed25519)")
    try:
        Ed25519PublicKey.from_public_bytes(raw)
    except ValueError:
        raise SemcovError(f"{where}: not an Ed25519 public key") from None
    return raw


@dataclass(frozen=True)
class Keyring:
    """Keys a node holds: the server's secret key (None on a robot: its share holds only the
    server's public key), per-robot keys by robot name, and the server's Ed25519 public key
    (`verify`; None: derived from `server`)."""

    server: bytes | None
    robots: Mapping[str, bytes] = field(default_factory=dict)
    verify: bytes | None = None

    @classmethod
    def from_doc(cls, doc: object, where: str = "keys") -> "Keyring":
        """From a parsed key document {"format", "server", "verify", "robots"} (a robot's share:
        "verify" without "server"); SemcovError names the field."""
        if not isinstance(doc, Mapping):
            raise SemcovError(f"{where}: expected a mapping with server (or verify) and robots keys")
        extra = set(doc) - {"format", "server", "verify", "robots"}
        if extra:
            raise SemcovError(f"{where}: unknown field(s) {sorted(extra)}")
        if doc.get("format", FORMAT) not in FORMATS:
            raise SemcovError(f"{where}.format: expected one of {list(FORMATS)}, got {doc.get('format')!r}")
        if "server" not in doc and "verify" not in doc:
            raise SemcovError(f"{where}.server: missing (the server's key; a robot's share holds the server's public key, verify, instead)")
        robots = doc.get("robots") or {}
        if not isinstance(robots, Mapping):
            raise SemcovError(f"{where}.robots: expected a mapping of robot name to hex key")
        server = _key(doc["server"], f"{where}.server") if "server" in doc else None
        verify = _public_key(doc["verify"], f"{where}.verify") if "verify" in doc else None
        if server is not None and verify is not None and public_key_bytes(server) != verify:
            raise SemcovError(f"{where}.verify: is not the public key of {where}.server")
        ring = cls(server, {str(k): _key(v, f"{where}.robots.{k}") for k, v in robots.items()}, verify)
        everything = [*([server] if server is not None else []), *ring.robots.values()]
        if len(set(everything)) != len(everything):
            raise SemcovError(f"{where}: every key must be distinct (a robot key equal to another key would let one impersonate the other)")
        return ring

    def server_key(self) -> bytes:
        """The server's secret key (SemcovError on a robot's share, which lacks it)."""
        if self.server is None:
            raise SemcovError("keys.server: missing: the server needs the team's full key file "
                              "(a robot's share holds only its own key and the server's public key)")
        return self.server

    def public_key(self) -> bytes:
        """The server's 32-byte Ed25519 public key: `verify`, or derived from `server`."""
        if self.verify is not None:
            return self.verify
        return public_key_bytes(self.server_key())

    @classmethod
    def load(cls, path: str | Path) -> "Keyring":
        """Read a key file (JSON or YAML)."""
        from semcov.config.loading import load_yaml_file

        path = Path(path)
        doc = load_yaml_file(path, str(path), what="key file")  # a regular file of bounded size, strict YAML
        return cls.from_doc(doc, str(path))

    def robot(self, name: str) -> bytes:
        """Robot `name`'s key (SemcovError if this keyring lacks it)."""
        if name not in self.robots:
            raise SemcovError(f"keys.robots: no key for robot {name!r}")
        return self.robots[name]

    def require(self, names: Sequence[str]) -> None:
        """SemcovError unless the keyring holds a key for every name."""
        missing = [n for n in names if n not in self.robots]
        if missing:
            raise SemcovError(f"keys.robots: no key for robot(s) {missing}")


def generate(names: Sequence[str], nbytes: int = KEY_DEFAULT) -> dict:
    """A fresh key document for robots `names` (keys from `secrets.token_bytes`; the server's
    public key is derived from its key, so the full document does not repeat it)."""
    if not KEY_MIN <= nbytes <= KEY_MAX:
        raise SemcovError(f"keys: key length {nbytes} bytes; expected {KEY_MIN}..{KEY_MAX}")
    return {"format": FORMAT, "server": secrets.token_bytes(nbytes).hex(),
            "robots": {str(n): secrets.token_bytes(nbytes).hex() for n in names}}


def write_keys(doc: dict, path: str | Path, force: bool = False) -> None:
    """Write a key document readable and writable by its owner only (mode 0600, whatever the umask).

    An existing file at `path` is never replaced unless `force` (SemcovError naming it): replacing a
    team's keys locks out every process still holding the old file. With `force` the new keys go to
    a fresh 0600 file in the same folder that then replaces `path` atomically, so a reader sees the
    old keys or the new ones, and an old file's looser mode is not inherited.
    """
    path = Path(path)
    text = json.dumps(doc, indent=1)
    if path.is_dir():
        raise SemcovError(f"{path}: is a folder, not a key file")
    if not path.parent.is_dir():
        raise SemcovError(f"{path}: folder {path.parent} does not exist")
    target = path.with_name(f".{path.name}.{secrets.token_hex(4)}.tmp") if force else path
    try:
        fd = os.open(target, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except FileExistsError:
        raise SemcovError(f"{path}: key file exists; pass --force to replace it (processes holding the old keys stop working)") from None
    except OSError as e:
        raise SemcovError(f"{path}: cannot write key file: {e.strerror}") from None
    try:
        os.fchmod(fd, 0o600)
        with os.fdopen(fd, "w") as f:
            f.write(text + "\n")
            f.flush()
            os.fsync(f.fileno())
        if force:
            os.replace(target, path)
    except OSError as e:
        if force:
            target.unlink(missing_ok=True)
        raise SemcovError(f"{path}: cannot write key file: {e.strerror}") from None


_MISSION_KDF = b"semcov mission key\x00"
_HELLO_DOMAIN = b"semcov/2 hello\x00"


def mission_key(key: bytes, mission_id: bytes) -> bytes:
    """The key of one mission derived from a long-term key: HMAC-SHA-256(key, "semcov mission key"
    0x00 || mission id), 32 bytes. Every tag of a mission's messages (except HELLO and MISSION) is
    made under such keys, so no message of another mission verifies."""
    if not isinstance(mission_id, (bytes, bytearray)) or len(mission_id) != 16:
        raise SemcovError(f"auth: mission id must be 16 bytes, got {mission_id!r}")
    return hmac.digest(key, _MISSION_KDF + bytes(mission_id), "sha256")


def mission_keyring(ring: Keyring, mission_id: bytes) -> Keyring:
    """`ring` with every secret key replaced by its `mission_key` for `mission_id` (the server's
    public key stays: signatures bind the mission id in what they sign)."""
    server = None if ring.server is None else mission_key(ring.server, mission_id)
    return Keyring(server, {n: mission_key(k, mission_id) for n, k in ring.robots.items()}, ring.public_key())


def _hello_tag(key: bytes, context: str, msg) -> bytes:
    return hmac.digest(key, _HELLO_DOMAIN + context.encode("utf-8") + b"\x00" + bytes(msg), "sha256")[:TAG_BYTES]


class Security:
    """Seals and checks the v2 messages of one mission (key prefix `mission`, team `names`).

    Robots are addressed by their index in `names`; the key expression of each link is bound into
    every tag (`up_key`, `to_key`, `bcast_key`). With `mission_id` (16 bytes) every tag is made
    under the mission's derived keys (`mission_keyring`); without one only the handshake
    (`seal_hello` .. `verify_mission`, under the long-term per-robot keys, tag domain
    "semcov/2 hello") is available, and `for_mission` gives the mission-bound copy.
    """

    def __init__(self, keyring: Keyring, mission: str, names: Sequence[str], mission_id: bytes | None = None):
        self.base, self.mission, self.names = keyring, str(mission), list(names)
        self.mission_id = None if mission_id is None else bytes(mission_id)
        self.keyring = None if mission_id is None else mission_keyring(keyring, mission_id)
        self._signer: Ed25519PrivateKey | None = None
        self._verifier: Ed25519PublicKey | None = None
        self._verified: dict[bytes, None] = {}  # the last VERIFIED_KEPT broadcasts that verified, oldest first

    def for_mission(self, mission_id: bytes) -> "Security":
        """The same team and keys, bound to mission `mission_id` (16 bytes)."""
        return Security(self.base, self.mission, self.names, mission_id)

    def _robot(self, robot: int, base: bool = False) -> tuple[str, bytes]:
        if not 0 <= robot < len(self.names):
            raise SemcovError(f"auth: no robot with index {robot}")
        name = self.names[robot]
        return name, (self.base if base else self._ring()).robot(name)

    def _ring(self) -> Keyring:
        if self.keyring is None:
            raise SemcovError("auth: no mission id yet (a robot learns it with HELLO); only the handshake can be sealed")
        return self.keyring

    def seal_up(self, robot: int, msg: bytes) -> bytes:
        """Seal a message of robot `robot` to the server."""
        name, key = self._robot(robot)
        return seal(key, up_key(self.mission, name), msg)

    def verify_up(self, robot: int, data: bytes) -> None:
        """Check a message that arrived on robot `robot`'s uplink key."""
        name, key = self._robot(robot)
        verify(key, up_key(self.mission, name), data)

    def _signed(self, msg: bytes | memoryview) -> bytes:
        """What a broadcast signature covers: "semcov/2 signed" 0x00 || mission id || the broadcast
        key expression || 0x00 || header || body."""
        self._ring()
        return _SIG_DOMAIN + bytes(self.mission_id or b"") + bcast_key(self.mission).encode("utf-8") + b"\x00" + bytes(msg)

    def seal_down(self, robot: int | None, msg: bytes) -> bytes:
        """Seal a server message to robot `robot`: its tag under that robot's key, or (None, the
        broadcast key expression) the server's 64-byte Ed25519 signature, which no robot can make."""
        if robot is None:
            if self._signer is None:
                self._signer = signing_key(self.base.server_key())
            return bytes(msg) + self._signer.sign(self._signed(msg))
        name, key = self._robot(robot)
        return seal(key, to_key(self.mission, name), msg)

    def verify_down(self, robot: int, data: bytes, broadcast: bool | None = None) -> bool:
        """Check a server message received by robot `robot` on its own key (broadcast False: its
        tag under this robot's key), the broadcast key (True: the server's signature) or either
        (None); returns True if it carries the server's signature, False if it verified under the
        robot's own key (SemcovError if neither)."""
        if broadcast is not True:
            name, key = self._robot(robot)
            try:
                verify(key, to_key(self.mission, name), data)
                return False
            except SemcovError:
                if broadcast is False:
                    raise
        if len(data) < SIGNATURE_BYTES + 1:
            raise SemcovError(f"auth: byte 0: message of {len(data)} bytes cannot hold a {SIGNATURE_BYTES}-byte signature")
        raw = bytes(data)
        if raw in self._verified:  # the same bytes verified a moment ago (an unchanged heartbeat): no new check needed
            return True
        if self._verifier is None:
            self._verifier = Ed25519PublicKey.from_public_bytes(self.base.public_key())
        cut = len(raw) - SIGNATURE_BYTES
        try:
            self._verifier.verify(raw[cut:], self._signed(raw[:cut]))
        except InvalidSignature:
            raise SemcovError(f"auth: byte {cut}: not signed by the server for {bcast_key(self.mission)}") from None
        self._verified[raw] = None
        if len(self._verified) > VERIFIED_KEPT:
            del self._verified[next(iter(self._verified))]
        return True

    # ---- handshake: the long-term per-robot key, its own tag domain --------------------------------
    def seal_hello(self, robot: int, msg: bytes) -> bytes:
        """Seal robot `robot`'s HELLO (on its up key, under its long-term key)."""
        name, key = self._robot(robot, base=True)
        return bytes(msg) + _hello_tag(key, up_key(self.mission, name), msg)

    def seal_mission(self, robot: int, msg: bytes) -> bytes:
        """Seal the server's MISSION answer to robot `robot` (on its to key, under its long-term key)."""
        name, key = self._robot(robot, base=True)
        return bytes(msg) + _hello_tag(key, to_key(self.mission, name), msg)

    def _verify_hs(self, robot: int, data: bytes, context) -> None:
        name, key = self._robot(robot, base=True)
        if len(data) < TAG_BYTES + 1:
            raise SemcovError(f"auth: byte 0: message of {len(data)} bytes cannot hold a {TAG_BYTES}-byte tag")
        view = memoryview(data)
        ctx = context(self.mission, name)
        if not hmac.compare_digest(_hello_tag(key, ctx, view[: len(data) - TAG_BYTES]), bytes(view[len(data) - TAG_BYTES :])):
            raise SemcovError(f"auth: byte {len(data) - TAG_BYTES}: handshake tag does not match the key of {ctx}")

    def verify_hello(self, robot: int, data: bytes) -> None:
        """Check a HELLO that arrived on robot `robot`'s up key."""
        self._verify_hs(robot, data, up_key)

    def verify_mission(self, robot: int, data: bytes) -> None:
        """Check a MISSION answer received by robot `robot` on its own to key."""
        self._verify_hs(robot, data, to_key)


def team_names(world_path: str | Path) -> list[str]:
    """The robots' names of a world file (its `robots[*].name`, in order), read without building
    the world: only that field is checked (a non-empty string, each name once)."""
    from semcov.config.loading import load_yaml_file

    doc = load_yaml_file(world_path, str(world_path), what="world file")
    robots = doc.get("robots") if isinstance(doc, Mapping) else None
    if not isinstance(robots, list) or not robots:
        raise SemcovError(f"{world_path}: robots: expected a non-empty list of robots with a name each")
    names: list[str] = []
    for k, r in enumerate(robots):
        name = r.get("name") if isinstance(r, Mapping) else None
        if not isinstance(name, str) or not name:
            raise SemcovError(f"{world_path}: robots[{k}].name: expected a non-empty string, got {name!r}")
        if name in names:
            raise SemcovError(f"{world_path}: robots[{k}].name: {name!r} names two robots; expected each name once")
        names.append(name)
    return names


def key_document(names: Sequence[str], source: str | Path | None = None, only: str | None = None,
                 nbytes: int = KEY_DEFAULT) -> dict:
    """The key document the key CLI writes for robots `names`: fresh keys, or those of the key
    file `source` (which must hold every name); `only`: the server's key and that robot's alone."""
    if source is None:
        doc = generate(names, nbytes)
    else:
        ring = Keyring.load(source)
        ring.require(names)
        doc = {"format": FORMAT, "server": ring.server_key().hex(), "robots": {n: ring.robot(n).hex() for n in names}}
    if only is not None:
        if only not in names:
            raise SemcovError(f"--only: {only!r} is not in the world's team {list(names)}")
        verify = public_key_bytes(bytes.fromhex(doc["server"])).hex()
        doc = {"format": FORMAT, "verify": verify, "robots": {only: doc["robots"][only]}}  # no server key: it signs
    return doc


def main(argv: list[str] | None = None) -> int:
    """`python -m semcov.sharing.auth WORLD --out FILE`: exit 0 written, 2 bad input (nothing written)."""
    p = argparse.ArgumentParser(prog="python -m semcov.sharing.auth", description="Write fresh per-robot keys for a world's team.")
    p.add_argument("world", type=Path)
    p.add_argument("--out", type=Path, required=True, help="key file to write (mode 0600)")
    p.add_argument("--from", dest="source", type=Path, help="split this existing key file instead of generating one")
    p.add_argument("--only", help="write only this robot's key and the server's public key (the share to install on that robot)")
    p.add_argument("--bytes", type=int, default=KEY_DEFAULT)
    p.add_argument("--force", action="store_true", help="replace an existing --out file (its keys stop working)")
    a = p.parse_args(argv)
    try:
        doc = key_document(team_names(a.world), a.source, a.only, a.bytes)
        write_keys(doc, a.out, force=a.force)
    except SemcovError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    what = "server key, its public key" if "server" in doc else "the server's public key"
    print(f"wrote {a.out}: {what} and {len(doc['robots'])} robot key(s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
