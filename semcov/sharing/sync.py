"""Consistency protocol between the edge map server and the robots, independent of the transport.

Uplink (robot -> server): each robot numbers its corrections 1, 2, 3, ... (16-bit on the wire,
unwrapped here with serial-number arithmetic). The server applies a robot's deltas exactly once
and in order: an old sequence number is a duplicate (re-acknowledged, not applied again), a future
one is held until the gap fills. Robots retransmit a correction until it is acknowledged, so an
accepted correction is never lost and a lost one is eventually accepted.

Downlink (server -> robots): every accepted change is relayed as a DELTA from the server with the
server's own sequence number. A robot applies relays in order; a gap that persists (seen from a
held-back future relay, or from a heartbeat ACK announcing a newer server sequence number) makes it
send RESYNC, answered with a SNAPSHOT of the authoritative map.

A robot's local map is the server's map as far as it has received it, overlaid with its own
corrections that the server has not yet confirmed; a correction leaves the overlay once it is
acknowledged and the robot's view has caught up with the server sequence number of that
acknowledgement. When faults stop, every local map therefore converges to the server's.

The pieces: `semcov.sharing.codec` (`Codec`, what both ends agree on), `semcov.sharing.map_server`
(`MapServer`, `ServerConfig`), `semcov.sharing.endpoint` (`RobotEndpoint`, `EndpointConfig`),
`semcov.sharing.stats` (their counters). This module names them together.

Version 2 (`Codec(version=2)`, with a `semcov.sharing.auth.Security`) adds, per docs/wire_format.md:

- epochs: every server start takes a new server epoch (from its `ServerStore`), every robot process
  a new robot epoch; robot sequence numbers count from 1 within an epoch. The server keeps each
  robot's latest epoch, drops messages of older ones (`stale_epoch`) and answers them with an ACK
  naming the current epoch, so a robot that restarted without its state file moves past it. A robot
  that sees a new server epoch drops held relays, asks for a snapshot and retransmits at once.
- authentication: a message is decoded only after its tag checks under the key of the link it came
  on (a broadcast: the server's Ed25519 signature, which no robot can make), and its header sender
  must be that link's robot; every rejection is counted with its reason.
- mission identity: keys are derived per mission id (`semcov.sharing.auth.mission_keyring`; the
  signature covers the mission id); a robot learns the id with HELLO (a fresh nonce), answered by
  MISSION on its own key; it takes a SNAPSHOT, and its own ACK record, only under its own key.
- bounds: a message longer than the longest valid one for the grid is dropped before anything else;
  early deltas and relays are held up to `hold_bytes` per robot; RESYNC is answered at most once per
  `resync_min_interval_s` per robot; DONE carries the robot's last correction number, and a robot is
  flagged done in heartbeats only once all its corrections are accepted.
"""

from __future__ import annotations

from semcov.sharing.codec import Codec, unwrap
from semcov.sharing.endpoint import EndpointConfig, RobotEndpoint
from semcov.sharing.map_server import MapServer, ServerConfig
from semcov.sharing.stats import RobotStats, ServerStats

__all__ = ["Codec", "EndpointConfig", "MapServer", "RobotEndpoint", "RobotStats", "ServerConfig", "ServerStats", "unwrap"]
