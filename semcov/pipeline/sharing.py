"""A loaded `World` turned into the plain values the sharing stage takes: its `Codec` (grid shape,
class table, delta encoding, wire version) and the `Keyring` its processes authenticate with.
`semcov.sharing` itself knows no world file."""

from __future__ import annotations

from pathlib import Path

from semcov.config.world import World
from semcov.sharing.auth import Keyring
from semcov.sharing.codec import Codec


def world_codec(world: World, version: int = 1, encoding: str | None = None) -> Codec:
    """The codec of a loaded world: its grid shape, its class table (a sparse table is enforced:
    the decoder refuses every id the world's taxonomy lacks), `encoding` (default: the world's
    `sharing.encoding`) and wire `version` (1 or 2)."""
    return Codec((int(world.grid.shape[0]), int(world.grid.shape[1])), world.taxonomy.num_classes,
                 frozenset(world.taxonomy.ids), encoding or world.sharing.encoding, version)


def keyring_for_world(world: World, key_file: str | Path | None = None) -> Keyring | None:
    """The keyring a process of `world`'s mission uses: `key_file` if given, else the world's
    `sharing.auth.key_file` (relative to the world file's folder), else its inline
    `sharing.auth.keys` (demo worlds only), else None (no keys: wire version 2 cannot run)."""
    if key_file is not None:
        return Keyring.load(key_file)
    auth = world.sharing.auth
    if auth is None:
        return None
    if auth.key_file is not None:
        base = world.source.parent if world.source is not None else Path(".")
        return Keyring.load(base / auth.key_file)
    if auth.keys is not None:
        return Keyring.from_doc(auth.keys.model_dump(), "sharing.auth.keys")
    return None
