"""Durable state of the edge map server: SQLite (standard library) in WAL mode, checked and held.

One file holds

    meta    format, world fingerprint, mission id, server epoch, relay counter (server seq),
            complete flag, holder (the server process that owns the file now)
    robots  per robot: its current epoch, highest in-order accepted seq in that epoch, DONE seq, MAC
    log     every accepted correction: entry number, server seq, robot, robot epoch, robot seq,
            cells, classes, MAC

Integrity: every log entry carries a 16-byte MAC (HMAC-SHA-256 under the state key, see
`state_key`) over the mission id, the previous entry's MAC and its own fields, so a changed bit,
a removed or reordered entry breaks the chain; each robot row carries a MAC too. Beside the file,
`<file>.head` records, after each commit that added entries, the number of entries and the last
MAC (written without fsync: it may lag the file, never lead it), so a file that lost committed
entries (a deleted or truncated WAL, an older copy) is detected. On start every entry is checked:
MAC, entry numbers 1, 2, 3, ..., cells in range and distinct, classes in the class table, robots of
the team, server seq rising by 0 or 1, robot seq 1, 2, 3 ... within each robot epoch, epochs never
decreasing, robot rows agreeing with the log, the head file agreeing with the log. A failed check
raises `DamagedStateError` naming the entry; `recover(..., repair=True)` instead keeps the entries
before the first bad one, rebuilds the robot rows from them and rewrites the head.

Exclusivity: `<file>.lock` is held with `fcntl.flock` (exclusive, non-blocking) for the store's
lifetime and names its holder (pid, host, start time); a second store on the same file raises
`StateBusyError` naming the holder. Inside SQLite, `meta.holder` is set to this store's token when
it recovers and checked at the start of every write transaction, so a server that lost its file to
another (a lock file removed, a file system without flock) stops at its next batch instead of
writing into the other's log.

The server writes a batch of messages' effects in one transaction and sends the batch's ACKs and
relays only after the commit returns, so an acknowledged correction is on disk (synchronous=FULL:
through a power cut; NORMAL: through a crash of the process).
"""

from __future__ import annotations

import fcntl
import hashlib
import hmac
import json
import os
import secrets
import socket
import sqlite3
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, NamedTuple

import numpy as np

from semcov.core.errors import SemcovError
from semcov.sharing.auth import Keyring

FORMAT = "semcov-server-state/2"
MAC_BYTES = 16
HEAD_BYTES = 256
_CHECKSUM_KEY = b"semcov state checksum"  # without a key: a checksum against damage, not a MAC against forgery


class StateError(SemcovError):
    """The state file is unreadable, inconsistent or belongs to another mission."""


class DamagedStateError(StateError):
    """A check of the state file failed on resume (`entry`: the first bad log entry number, or
    None when the damage is not in one entry)."""

    def __init__(self, message: str, entry: int | None = None):
        super().__init__(message)
        self.entry = entry


class StateBusyError(StateError):
    """Another server holds the state file."""


def fingerprint(classes: np.ndarray, class_ids, names, encoding: str) -> str:
    """Hex SHA-256 of what a mission's state depends on: the initial map (shape and classes), the
    class table, the team's names and the delta encoding."""
    h = hashlib.sha256()
    arr = np.ascontiguousarray(np.asarray(classes, dtype=np.int16))
    h.update(repr((arr.shape, sorted(int(c) for c in class_ids), [str(n) for n in names], encoding)).encode())
    h.update(arr.tobytes())
    return h.hexdigest()


def state_key(keyring: Keyring) -> bytes:
    """The key of the state file's MACs, from a `semcov.sharing.auth.Keyring`: SHA-256 over the
    server key and every robot key (by name), which together only the server holds."""
    h = hashlib.sha256(b"semcov state mac\x00" + keyring.server_key())
    for name in sorted(keyring.robots):
        h.update(name.encode() + b"\x00" + keyring.robots[name])
    return h.digest()


@dataclass
class RecoveredState:
    """What a restarted server resumes from."""

    epoch: int  # the new epoch (stored epoch + 1)
    seq: int  # relay counter
    robots: dict[int, tuple[int, int, int | None]] = field(default_factory=dict)  # robot -> (epoch, accepted, done seq)
    log: list[tuple[int, int, int, np.ndarray, np.ndarray, int]] = field(default_factory=list)
    resumed: bool = False  # False: a new mission (no state, or the previous one had completed)
    mission_id: bytes = b""  # 16 random bytes chosen when the mission started
    repaired: list[str] = field(default_factory=list)  # what `repair` dropped or rebuilt


def _holder_text(path: Path) -> str:
    try:
        text = path.read_text().strip()
    except OSError:
        return "unknown holder"
    try:
        doc = json.loads(text)
        return f"pid {doc['pid']} on host {doc['host']} (since {doc['since']})"
    except (ValueError, KeyError, TypeError):
        return f"unknown holder ({text[:80]!r})"


class _LogRow(NamedTuple):
    """One row of the log table as read (before it is checked)."""

    server_seq: int
    robot: int
    robot_epoch: int
    robot_seq: int
    cells: bytes
    classes: bytes


class ServerStore:
    """The server's state file.

    Args:
        path: SQLite file (created with its directory).
        fingerprint: `fingerprint(...)` of this mission; a state file of another mission raises
            StateError instead of being resumed.
        fresh: start a new mission even if the file holds an unfinished one.
        synchronous: "FULL" (fsync at every commit) or "NORMAL" (WAL survives a process crash).
        mac_key: key of the entry MACs (`state_key(keyring)`); None: a fixed key, which makes them
            checksums (damage is detected, deliberate edits by someone who reads this code are not).
        n_robots: team size (log entries of other robots are damage); None: not checked.
        classes: class ids a logged class may take (besides -1, unknown); None: not checked.
        repair: the default of `recover`'s `repair` (the server's --recover-to-last-good).

    Raises StateBusyError if another store holds the file.
    """

    def __init__(self, path: str | Path, fingerprint: str, fresh: bool = False, synchronous: str = "FULL",
                 mac_key: bytes | None = None, n_robots: int | None = None, classes: Iterable[int] | None = None,
                 repair: bool = False):
        if synchronous not in ("FULL", "NORMAL"):
            raise SemcovError(f"state: synchronous must be FULL or NORMAL, got {synchronous!r}")
        self.path = Path(path)
        self.fingerprint = fingerprint
        self.mac_key = _CHECKSUM_KEY if mac_key is None else bytes(mac_key)
        self.n_robots = n_robots
        self.repair = repair
        self.classes = None if classes is None else frozenset(int(c) for c in classes) | {-1}
        self.lock_path = self.path.with_name(self.path.name + ".lock")
        self.head_path = self.path.with_name(self.path.name + ".head")
        self.token = secrets.token_hex(8)
        self._lock_fd: int | None = None
        self._head_fd: int | None = None
        self.db: sqlite3.Connection | None = None
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        except OSError as e:
            raise StateError(f"state {self.path}: cannot create its folder: {e.strerror}") from None
        self._lock()
        try:
            self.db = sqlite3.connect(str(self.path), isolation_level=None, check_same_thread=False)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute(f"PRAGMA synchronous={synchronous}")
        except sqlite3.Error as e:
            self.release()
            raise StateError(f"state {self.path}: cannot open the SQLite state file: {e}") from None
        self._fresh = fresh
        self._open = False
        self.mission_id = b""
        self._entries = 0  # log entries on disk (after the last commit) and in the open transaction
        self._last_mac = bytes(MAC_BYTES)
        self._head_dirty = False

    # ---- exclusivity ----------------------------------------------------------------------------
    def _lock(self) -> None:
        try:
            fd = os.open(self.lock_path, os.O_RDWR | os.O_CREAT, 0o600)
        except OSError as e:
            raise StateError(f"state {self.path}: cannot open its lock file {self.lock_path}: {e.strerror}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            raise StateBusyError(f"state {self.path}: in use by another server, {_holder_text(self.lock_path)}; "
                                 f"stop that one first or give this one another --state") from None
        doc = {"pid": os.getpid(), "host": socket.gethostname(), "since": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
               "token": self.token}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(doc) + "\n").encode(), 0)
        self._lock_fd = fd

    def release(self) -> None:
        """Close the database without committing and let go of the lock (what the end of the
        process does; used by `close` and after a failed recovery)."""
        if self.db is not None:
            try:
                self.db.close()
            except sqlite3.Error:
                pass
            self.db = None
        for name in ("_head_fd", "_lock_fd"):
            fd = getattr(self, name)
            if fd is not None:
                os.close(fd)  # closing the descriptor releases the flock
                setattr(self, name, None)

    # ---- transactions ---------------------------------------------------------------------------
    def _exec(self, sql: str, args=()) -> sqlite3.Cursor:
        if self.db is None:
            raise StateError(f"state {self.path}: the store is closed")
        try:
            return self.db.execute(sql, args)
        except sqlite3.Error as e:
            raise StateError(f"state {self.path}: {e}") from None

    def begin(self) -> None:
        """Open a write transaction if none is open (StateBusyError if another server has taken
        the file over since this one recovered it)."""
        if not self._open:
            self._exec("BEGIN IMMEDIATE")
            self._open = True
            if self.mission_id:
                holder = self._meta("holder")
                if holder != self.token:
                    self._exec("ROLLBACK")
                    self._open = False
                    raise StateBusyError(f"state {self.path}: another server took this state file over (its holder is now "
                                         f"{holder!r}, not this server's {self.token!r}; {_holder_text(self.lock_path)}); stopping")

    def commit(self) -> None:
        """Commit the open transaction (durable when this returns), then update the head file."""
        if self._open:
            self._exec("COMMIT")
            self._open = False
            if self._head_dirty:
                self._write_head()

    def _meta(self, k: str) -> str | None:
        row = self._exec("SELECT v FROM meta WHERE k = ?", (k,)).fetchone()
        return None if row is None else row[0]

    def _set(self, k: str, v) -> None:
        self._exec("INSERT INTO meta (k, v) VALUES (?, ?) ON CONFLICT(k) DO UPDATE SET v = excluded.v", (k, str(v)))

    # ---- MACs and the head file -------------------------------------------------------------------
    def _entry_mac(self, prev: bytes, entry_id: int, server_seq: int, robot: int, r_epoch: int, r_seq: int,
                   cells: bytes, classes: bytes) -> bytes:
        head = struct.pack(">QQQQQQ", entry_id, server_seq, robot, r_epoch, r_seq, len(cells))
        return hmac.digest(self.mac_key, b"log\x00" + self.mission_id + prev + head + cells + classes, "sha256")[:MAC_BYTES]

    def _robot_mac(self, robot: int, epoch: int, accepted: int, done: int | None) -> bytes:
        body = struct.pack(">QQQq", robot, epoch, accepted, -1 if done is None else done)
        return hmac.digest(self.mac_key, b"robot\x00" + self.mission_id + body, "sha256")[:MAC_BYTES]

    def _head_doc(self) -> dict:
        return {"format": FORMAT, "mission": self.mission_id.hex(), "entries": self._entries, "mac": self._last_mac.hex()}

    def _write_head(self) -> None:
        text = json.dumps(self._head_doc()).encode()
        record = text + b" " * (HEAD_BYTES - 1 - len(text)) + b"\n"
        try:
            if self._head_fd is None:
                self._head_fd = os.open(self.head_path, os.O_RDWR | os.O_CREAT, 0o600)
            os.pwrite(self._head_fd, record, 0)  # one write of one record, in place
        except OSError as e:
            raise StateError(f"state {self.path}: cannot write its head file {self.head_path}: {e.strerror}") from None
        self._head_dirty = False

    def _read_head(self) -> dict | None:
        try:
            raw = self.head_path.read_bytes()
        except FileNotFoundError:
            return None
        except OSError as e:
            raise DamagedStateError(f"state {self.path}: cannot read its head file {self.head_path}: {e.strerror}") from None
        try:
            doc = json.loads(raw.decode())
            if not isinstance(doc, dict) or doc.get("format") != FORMAT:
                raise ValueError("format")
            return {"mission": str(doc["mission"]), "entries": int(doc["entries"]), "mac": str(doc["mac"])}
        except (ValueError, KeyError, TypeError, UnicodeDecodeError):
            raise DamagedStateError(f"state {self.path}: head file {self.head_path} is unreadable") from None

    # ---- recovery -------------------------------------------------------------------------------
    def recover(self, n_cells: int, epoch_floor: int | None = None, repair: bool | None = None) -> RecoveredState:
        """Load (or create) the mission state, check it, take the next epoch and commit it.

        The new epoch is one more than the stored one and at least `epoch_floor` (default: the
        current UNIX time in seconds), so a server whose state file was lost or restored from an
        older copy still takes an epoch newer than any its robots saw. A new mission (no state,
        a completed one, or `fresh`) gets a new random mission id.

        Raises DamagedStateError when a check fails (module docstring), unless `repair`: then the
        log is cut before the first bad entry and the robot rows and head are rebuilt from what
        remains (listed in `RecoveredState.repaired`). On any StateError the store is released.
        """
        try:
            return self._recover(int(n_cells), epoch_floor, self.repair if repair is None else repair)
        except StateError:
            if self._open:
                try:
                    self._exec("ROLLBACK")
                except StateError:
                    pass
                self._open = False
            self.release()
            raise

    def _create_tables(self) -> None:
        self._exec("CREATE TABLE IF NOT EXISTS meta (k TEXT PRIMARY KEY, v TEXT NOT NULL)")
        self._exec("CREATE TABLE IF NOT EXISTS robots (robot INTEGER PRIMARY KEY, epoch INTEGER NOT NULL, "
                   "accepted INTEGER NOT NULL, done_seq INTEGER, mac BLOB NOT NULL)")
        self._exec("CREATE TABLE IF NOT EXISTS log (id INTEGER PRIMARY KEY, server_seq INTEGER NOT NULL, robot INTEGER NOT NULL, "
                   "robot_epoch INTEGER NOT NULL, robot_seq INTEGER NOT NULL, cells BLOB NOT NULL, classes BLOB NOT NULL, "
                   "mac BLOB NOT NULL)")

    def _recover(self, n_cells: int, epoch_floor: int | None, repair: bool) -> RecoveredState:
        self.begin()
        tables = {r[0] for r in self._exec("SELECT name FROM sqlite_master WHERE type = 'table'")}
        fmt = self._meta("format") if "meta" in tables else None
        if fmt is not None and fmt != FORMAT:
            if not self._fresh:
                raise StateError(f"state {self.path}: format {fmt!r}, expected {FORMAT!r} (written by an earlier semcov, without "
                                 "entry MACs); pass --fresh to start a new mission in it, or another --state file")
            self._exec("DROP TABLE IF EXISTS log")
            self._exec("DROP TABLE IF EXISTS robots")
        self._create_tables()
        stored = self._meta("fingerprint")
        complete = self._meta("complete") == "1"
        resume = stored is not None and not self._fresh and not complete and fmt == FORMAT
        if stored is not None and stored != self.fingerprint and resume:
            raise StateError(f"state {self.path}: belongs to another mission (world, class table, team or encoding differ); "
                             "pass --fresh to start a new mission in it, or another --state file")
        floor = int(time.time()) if epoch_floor is None else int(epoch_floor)
        try:
            stored_epoch = int(self._meta("epoch") or 0)
        except ValueError:
            raise DamagedStateError(f"state {self.path}: its stored epoch {self._meta('epoch')!r} is not a number; restore the file, "
                                    "or start a new mission in it with --fresh") from None
        epoch = max(stored_epoch + 1, floor)  # epochs never repeat, even across missions
        if epoch > 0xFFFFFFFF:
            raise StateError(f"state {self.path}: epoch space exhausted")
        notes: list[str] = []
        if resume:
            try:
                self.mission_id = bytes.fromhex(self._meta("mission") or "")
            except ValueError:
                self.mission_id = b""
            if len(self.mission_id) != 16:
                raise DamagedStateError(f"state {self.path}: its mission id is damaged; the log cannot be checked without it")
            log, robots, notes = self._check(n_cells, repair)
            seq = max((e[0] for e in log), default=0)
            self._set("seq", seq)
        else:
            if not self._fresh:
                self._check_new(stored is not None and complete, repair, notes)
            self._exec("DELETE FROM robots")
            self._exec("DELETE FROM log")
            self.mission_id = secrets.token_bytes(16)
            self._set("format", FORMAT)
            self._set("fingerprint", self.fingerprint)
            self._set("mission", self.mission_id.hex())
            self._set("seq", 0)
            self._set("complete", 0)
            log, robots, seq = [], {}, 0
            self._entries, self._last_mac = 0, bytes(MAC_BYTES)
        self._set("epoch", epoch)
        self._set("holder", self.token)
        self._head_dirty = True
        self.commit()
        return RecoveredState(epoch, seq, robots, log, resume, self.mission_id, notes)

    def _check_new(self, complete: bool, repair: bool, notes: list[str]) -> None:
        """Before a new mission replaces what the file holds: a head file that records entries of a
        mission the file does not hold as complete means the file lost that mission (its WAL
        deleted or truncated, or an older copy)."""
        try:
            head = self._read_head()
        except DamagedStateError as e:
            if not repair:
                raise DamagedStateError(f"{e}; restore it, or start with --recover-to-last-good or --fresh", entry=1) from None
            notes.append(f"{e}; started a new mission")
            return
        if head is None or head["entries"] == 0 or (complete and head["mission"] == (self._meta("mission") or "")):
            return
        what = (f"its head file records {head['entries']} committed entries of mission {head['mission'][:8]}, which the file "
                "no longer holds (a deleted or truncated WAL file, or an older copy)")
        if not repair:
            raise DamagedStateError(f"state {self.path}: {what}. Restore the file, or start the server with "
                                    "--recover-to-last-good (nothing of that mission is left: a new mission starts) or --fresh", entry=1)
        notes.append(f"{what}; started a new mission")

    def _check(self, n_cells: int, repair: bool):
        """Check every log entry, the robot rows and the head file (module docstring)."""
        log: list[tuple[int, int, int, np.ndarray, np.ndarray, int]] = []
        macs: list[bytes] = []
        bad: tuple[int, str] | None = None
        prev = bytes(MAC_BYTES)
        last_server_seq = 0
        chains: dict[int, tuple[int, int]] = {}  # robot -> (epoch, last seq) of its latest logged epoch
        rows = self._exec("SELECT id, server_seq, robot, robot_epoch, robot_seq, cells, classes, mac FROM log ORDER BY id").fetchall()
        for k, (eid, server_seq, robot, r_epoch, r_seq, cells, classes, mac) in enumerate(rows, start=1):
            what = None
            if not all(isinstance(v, int) for v in (eid, server_seq, robot, r_epoch, r_seq)) or not all(
                    isinstance(v, bytes) for v in (cells, classes, mac)):
                what = "a field has the wrong type"
            elif eid != k:
                what = f"entry number {eid} where {k} was expected (an entry is missing)"
            elif not hmac.compare_digest(self._entry_mac(prev, eid, server_seq, robot, r_epoch, r_seq, cells, classes), mac):
                what = "its MAC does not match its content (a changed bit, or an entry edited, inserted or reordered)"
            else:
                what = self._entry_fields(n_cells, _LogRow(server_seq, robot, r_epoch, r_seq, cells, classes), last_server_seq, chains)
            if what is not None:
                bad = (k, f"log entry {k} (server seq {server_seq}, robot {robot}, robot epoch {r_epoch}, robot seq {r_seq}): {what}")
                break
            c = np.frombuffer(cells, dtype="<u4").astype(np.int64)
            cl = np.frombuffer(classes, dtype="<i2").astype(np.int16)
            log.append((int(server_seq), int(robot), int(r_seq), c, cl, int(r_epoch)))
            macs.append(mac)
            chains[robot] = (r_epoch, r_seq)
            last_server_seq = server_seq
            prev = mac
        stored_seq = self._meta("seq")
        if bad is None and stored_seq != str(last_server_seq):
            bad = (len(log) + 1, f"relay counter {stored_seq} disagrees with the log's last server seq {last_server_seq}")
        if bad is None:
            bad = self._check_head(len(log), macs)
        notes: list[str] = []
        if bad is not None:
            k, what = bad
            if not repair:
                raise DamagedStateError(f"state {self.path}: {what}. The {k - 1} entries before it are intact: start the server "
                                        "with --recover-to-last-good to resume from them (robots whose acknowledged "
                                        "corrections are dropped report lost state), or restore the file", entry=k)
            dropped = self._exec("SELECT COUNT(*) FROM log WHERE id >= ?", (k,)).fetchone()[0]
            self._exec("DELETE FROM log WHERE id >= ?", (k,))
            notes.append(f"{what}; kept entries 1..{k - 1}, dropped {dropped}")
        self._entries, self._last_mac = len(log), (macs[-1] if macs else bytes(MAC_BYTES))
        robots = self._check_robots(log, repair, notes)
        return log, robots, notes

    def _entry_fields(self, n_cells: int, row: _LogRow, last_server_seq: int, chains: dict[int, tuple[int, int]]) -> str | None:
        """What is wrong with log entry `row` (None: nothing) on a grid of `n_cells` cells, after an
        entry of server seq `last_server_seq`, given each robot's (epoch, last seq) in `chains`."""
        server_seq, robot, r_epoch, r_seq, cells, classes = row
        if len(cells) % 4 or len(classes) % 2 or len(cells) // 4 != len(classes) // 2 or not cells:
            return f"{len(cells)} cell bytes and {len(classes)} class bytes; expected 4 and 2 bytes per cell, at least one cell"
        c = np.frombuffer(cells, dtype="<u4")
        if int(c.max()) >= n_cells:
            return f"cell {int(c.max())} outside the grid of {n_cells} cells"
        if np.unique(c).size != c.size:
            return "a cell named twice"
        cl = np.frombuffer(classes, dtype="<i2")
        if self.classes is not None and not set(cl.tolist()) <= self.classes:
            return f"class(es) {sorted(set(cl.tolist()) - self.classes)} not in the class table"
        if self.classes is None and (cl.min() < -1 or cl.max() > 254):
            return "a class outside -1..254"
        if self.n_robots is not None and not 0 <= robot < self.n_robots:
            return f"robot {robot} is not in the team of {self.n_robots}"
        if server_seq not in (last_server_seq, last_server_seq + 1):
            return f"server seq {server_seq} after {last_server_seq}; expected {last_server_seq} or {last_server_seq + 1}"
        last = chains.get(robot)
        if last is not None and r_epoch < last[0]:
            return f"robot epoch {r_epoch} after {last[0]}; epochs never decrease"
        want = last[1] + 1 if last is not None and r_epoch == last[0] else 1
        if r_seq != want:
            return f"robot seq {r_seq}; expected {want} in robot epoch {r_epoch}"
        return None

    def _check_head(self, n: int, macs: list[bytes]) -> tuple[int, str] | None:
        try:
            head = self._read_head()
        except DamagedStateError as e:
            return (n + 1, f"{e}".split(": ", 1)[1] + ", so lost entries cannot be ruled out")
        if head is None:
            if n == 0:
                return None
            return (n + 1, f"its head file {self.head_path} is missing, so lost entries cannot be ruled out")
        if head["mission"] != self.mission_id.hex():
            return (1, f"its head file names mission {head['mission'][:8]}, the file mission {self.mission_id.hex()[:8]} "
                       "(the file lost the start of the newer mission, or the head belongs to another file)")
        if head["entries"] > n:
            return (n + 1, f"the head file records {head['entries']} committed entries, the log holds {n} "
                           "(committed entries were lost: a deleted or truncated WAL file, or an older copy of the file)")
        if head["entries"] and macs[head["entries"] - 1].hex() != head["mac"]:
            return (head["entries"], f"log entry {head['entries']} is not the one the head file recorded (another history)")
        return None

    def _check_robots(self, log, repair: bool, notes: list[str]) -> dict[int, tuple[int, int, int | None]]:
        last: dict[int, tuple[int, int]] = {}
        for e in log:
            last[e[1]] = (e[5], e[2])
        robots: dict[int, tuple[int, int, int | None]] = {}
        for r, ep, acc, done, mac in self._exec("SELECT robot, epoch, accepted, done_seq, mac FROM robots").fetchall():
            what = None
            if not all(isinstance(v, int) for v in (r, ep, acc)) or not (done is None or isinstance(done, int)) or not isinstance(mac, bytes):
                what = "a field has the wrong type"
            elif not hmac.compare_digest(self._robot_mac(r, ep, acc, done), mac):
                what = "its MAC does not match its content"
            else:
                le, ls = last.get(r, (0, 0))
                if ep < le:
                    what = f"epoch {ep} is older than the log's {le}"
                elif acc != (ls if ep == le else 0):
                    what = f"accepted {acc} disagrees with the log ({ls if ep == le else 0} in epoch {ep})"
            if what is not None:
                if not repair:
                    raise DamagedStateError(f"state {self.path}: the row of robot {r}: {what}. Start the server with "
                                            "--recover-to-last-good to rebuild it from the log, or restore the file")
                le, ls = last.get(int(r) if isinstance(r, int) else -1, (0, 0))
                if isinstance(r, int):
                    ep2 = max(le, ep) if isinstance(ep, int) else le
                    robots[r] = (ep2, ls if ep2 == le else 0, None)
                    notes.append(f"robot {r}: {what}; rebuilt from the log as epoch {ep2}, accepted {robots[r][1]}")
                continue
            robots[r] = (ep, acc, done)
        for r, (le, ls) in last.items():
            if r not in robots:
                if not repair:
                    raise DamagedStateError(f"state {self.path}: robot {r} has log entries but no row. Start the server with "
                                            "--recover-to-last-good to rebuild it from the log, or restore the file")
                robots[r] = (le, ls, None)
                notes.append(f"robot {r}: no row; rebuilt from the log as epoch {le}, accepted {ls}")
        if notes:
            self._exec("DELETE FROM robots")
            for r, (ep, acc, done) in robots.items():
                self.record_robot(r, ep, acc, done)
        return robots

    # ---- writes (inside a transaction) ----------------------------------------------------------
    def record_robot(self, robot: int, epoch: int, accepted: int, done_seq: int | None) -> None:
        """Robot `robot`'s epoch, highest in-order accepted seq and DONE seq."""
        self.begin()
        r, e, a = int(robot), int(epoch), int(accepted)
        d = None if done_seq is None else int(done_seq)
        self._exec("INSERT INTO robots (robot, epoch, accepted, done_seq, mac) VALUES (?, ?, ?, ?, ?) ON CONFLICT(robot) DO UPDATE "
                   "SET epoch = excluded.epoch, accepted = excluded.accepted, done_seq = excluded.done_seq, mac = excluded.mac",
                   (r, e, a, d, self._robot_mac(r, e, a, d)))

    def record_accept(self, server_seq: int, robot: int, robot_epoch: int, robot_seq: int, cells: np.ndarray, classes: np.ndarray) -> None:
        """One accepted correction (the next log entry, chained to the previous one's MAC) and the
        relay counter after it."""
        self.begin()
        cb = np.asarray(cells, dtype="<u4").tobytes()
        kb = np.asarray(classes, dtype="<i2").tobytes()
        eid = self._entries + 1
        mac = self._entry_mac(self._last_mac, eid, int(server_seq), int(robot), int(robot_epoch), int(robot_seq), cb, kb)
        self._exec("INSERT INTO log (id, server_seq, robot, robot_epoch, robot_seq, cells, classes, mac) VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
                   (eid, int(server_seq), int(robot), int(robot_epoch), int(robot_seq), cb, kb, mac))
        self._entries, self._last_mac = eid, mac
        self._head_dirty = True
        self._set("seq", int(server_seq))

    def mark_complete(self) -> None:
        """The mission converged: the next start begins a new mission instead of resuming."""
        self.begin()
        self._set("complete", 1)
        self.commit()

    def close(self) -> None:
        """Commit, close and let go of the lock."""
        try:
            self.commit()
        except StateError:
            pass
        self.release()
