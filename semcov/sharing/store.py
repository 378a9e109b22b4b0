"""Durable state of the edge map server: SQLite (standard library) in WAL mode.

One file holds

    meta    format, world fingerprint, server epoch, relay counter (server seq), complete flag
    robots  per robot: its current epoch, highest in-order accepted seq in that epoch, DONE seq
    log     every accepted correction: server seq, robot, robot epoch, robot seq, cells, classes

The server writes a batch of messages' effects in one transaction and sends the batch's ACKs and
relays only after the commit returns, so an acknowledged correction is on disk (synchronous=FULL:
through a power cut; NORMAL: through a crash of the process). On start the server replays the log
onto the world's initial map, checks it against the stored relay counter and takes the next epoch.
"""

from __future__ import annotations

import hashlib
import sqlite3
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from semcov.errors import SemcovError

FORMAT = "semcov-server-state/1"


class StateError(SemcovError):
    """The state file is unreadable, inconsistent or belongs to another mission."""


def fingerprint(classes: np.ndarray, class_ids, names, encoding: str) -> str:
    """Hex SHA-256 of what a mission's state depends on: the initial map (shape and classes), the
    class table, the team's names and the delta encoding."""
    h = hashlib.sha256()
    arr = np.ascontiguousarray(np.asarray(classes, dtype=np.int16))
    h.update(repr((arr.shape, sorted(int(c) for c in class_ids), [str(n) for n in names], encoding)).encode())
    h.update(arr.tobytes())
    return h.hexdigest()


@dataclass
class RecoveredState:
    """What a restarted server resumes from."""

    epoch: int  # the new epoch (stored epoch + 1)
    seq: int  # relay counter
    robots: dict[int, tuple[int, int, int | None]] = field(default_factory=dict)  # robot -> (epoch, accepted, done seq)
    log: list[tuple[int, int, int, np.ndarray, np.ndarray, int]] = field(default_factory=list)
    resumed: bool = False  # False: a new mission (no state, or the previous one had completed)


class ServerStore:
    """The server's state file.

    Args:
        path: SQLite file (created with its directory).
        fingerprint: `fingerprint(...)` of this mission; a state file of another mission raises
            StateError instead of being resumed.
        fresh: start a new mission even if the file holds an unfinished one.
        synchronous: "FULL" (fsync at every commit) or "NORMAL" (WAL survives a process crash).
    """

    def __init__(self, path: str | Path, fingerprint: str, fresh: bool = False, synchronous: str = "FULL"):
        if synchronous not in ("FULL", "NORMAL"):
            raise SemcovError(f"state: synchronous must be FULL or NORMAL, got {synchronous!r}")
        self.path = Path(path)
        self.fingerprint = fingerprint
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self.db = sqlite3.connect(str(self.path), isolation_level=None, check_same_thread=False)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute(f"PRAGMA synchronous={synchronous}")
            self.db.executescript(
                """
                CREATE TABLE IF NOT EXISTS meta (k TEXT PRIMARY KEY, v TEXT NOT NULL);
                CREATE TABLE IF NOT EXISTS robots (robot INTEGER PRIMARY KEY, epoch INTEGER NOT NULL,
                    accepted INTEGER NOT NULL, done_seq INTEGER);
                CREATE TABLE IF NOT EXISTS log (id INTEGER PRIMARY KEY AUTOINCREMENT, server_seq INTEGER NOT NULL,
                    robot INTEGER NOT NULL, robot_epoch INTEGER NOT NULL, robot_seq INTEGER NOT NULL,
                    cells BLOB NOT NULL, classes BLOB NOT NULL);
                """
            )
        except sqlite3.Error as e:
            raise StateError(f"state {self.path}: cannot open the SQLite state file: {e}") from None
        self._fresh = fresh
        self._open = False

    # ---- transactions ---------------------------------------------------------------------------
    def _exec(self, sql: str, args=()) -> sqlite3.Cursor:
        try:
            return self.db.execute(sql, args)
        except sqlite3.Error as e:
            raise StateError(f"state {self.path}: {e}") from None

    def begin(self) -> None:
        """Open a write transaction if none is open."""
        if not self._open:
            self._exec("BEGIN IMMEDIATE")
            self._open = True

    def commit(self) -> None:
        """Commit the open transaction (durable when this returns)."""
        if self._open:
            self._exec("COMMIT")
            self._open = False

    def _meta(self, k: str) -> str | None:
        row = self._exec("SELECT v FROM meta WHERE k = ?", (k,)).fetchone()
        return None if row is None else row[0]

    def _set(self, k: str, v) -> None:
        self._exec("INSERT INTO meta (k, v) VALUES (?, ?) ON CONFLICT(k) DO UPDATE SET v = excluded.v", (k, str(v)))

    # ---- recovery -------------------------------------------------------------------------------
    def recover(self, n_cells: int, epoch_floor: int | None = None) -> RecoveredState:
        """Load (or create) the mission state, take the next epoch and commit it.

        The new epoch is one more than the stored one and at least `epoch_floor` (default: the
        current UNIX time in seconds), so a server whose state file was lost or restored from an
        older copy still takes an epoch newer than any its robots saw."""
        self.begin()
        fmt = self._meta("format")
        if fmt is not None and fmt != FORMAT:
            raise StateError(f"state {self.path}: format {fmt!r}, expected {FORMAT!r}")
        stored = self._meta("fingerprint")
        complete = self._meta("complete") == "1"
        resume = stored is not None and not self._fresh and not complete
        if stored is not None and stored != self.fingerprint and resume:
            self.commit()
            raise StateError(f"state {self.path}: belongs to another mission (world, class table, team or encoding differ); "
                             "pass --fresh to start a new mission in it, or another --state file")
        floor = int(time.time()) if epoch_floor is None else int(epoch_floor)
        epoch = max(int(self._meta("epoch") or 0) + 1, floor)  # epochs never repeat, even across missions
        if epoch > 0xFFFFFFFF:
            self.commit()
            raise StateError(f"state {self.path}: epoch space exhausted")
        if not resume:
            self._exec("DELETE FROM robots")
            self._exec("DELETE FROM log")
            self._set("format", FORMAT)
            self._set("fingerprint", self.fingerprint)
            self._set("seq", 0)
            self._set("complete", 0)
        self._set("epoch", epoch)
        seq = int(self._meta("seq") or 0)
        robots = {int(r): (int(e), int(a), None if d is None else int(d))
                  for r, e, a, d in self._exec("SELECT robot, epoch, accepted, done_seq FROM robots")}
        log = []
        for server_seq, robot, r_epoch, r_seq, cells, classes in self._exec(
            "SELECT server_seq, robot, robot_epoch, robot_seq, cells, classes FROM log ORDER BY id"
        ):
            c = np.frombuffer(cells, dtype="<u4").astype(np.int64)
            k = np.frombuffer(classes, dtype="<i2").astype(np.int16)
            if c.size != k.size or (c.size and (c.min() < 0 or c.max() >= n_cells)):
                self.commit()
                raise StateError(f"state {self.path}: log entry of server seq {server_seq} is corrupt")
            log.append((int(server_seq), int(robot), int(r_seq), c, k, int(r_epoch)))
        last = max((e[0] for e in log), default=0)
        if last != seq:
            self.commit()
            raise StateError(f"state {self.path}: relay counter {seq} disagrees with the log's last server seq {last}")
        self.commit()
        return RecoveredState(epoch, seq, robots, log, resume)

    # ---- writes (inside a transaction) ----------------------------------------------------------
    def record_robot(self, robot: int, epoch: int, accepted: int, done_seq: int | None) -> None:
        """Robot `robot`'s epoch, highest in-order accepted seq and DONE seq."""
        self.begin()
        self._exec("INSERT INTO robots (robot, epoch, accepted, done_seq) VALUES (?, ?, ?, ?) ON CONFLICT(robot) DO UPDATE "
                   "SET epoch = excluded.epoch, accepted = excluded.accepted, done_seq = excluded.done_seq",
                   (int(robot), int(epoch), int(accepted), done_seq))

    def record_accept(self, server_seq: int, robot: int, robot_epoch: int, robot_seq: int, cells: np.ndarray, classes: np.ndarray) -> None:
        """One accepted correction and the relay counter after it."""
        self.begin()
        self._exec("INSERT INTO log (server_seq, robot, robot_epoch, robot_seq, cells, classes) VALUES (?, ?, ?, ?, ?, ?)",
                   (int(server_seq), int(robot), int(robot_epoch), int(robot_seq),
                    np.asarray(cells, dtype="<u4").tobytes(), np.asarray(classes, dtype="<i2").tobytes()))
        self._set("seq", int(server_seq))

    def mark_complete(self) -> None:
        """The mission converged: the next start begins a new mission instead of resuming."""
        self.begin()
        self._set("complete", 1)
        self.commit()

    def close(self) -> None:
        """Commit and close."""
        try:
            self.commit()
            self.db.close()
        except (sqlite3.Error, StateError):
            pass
