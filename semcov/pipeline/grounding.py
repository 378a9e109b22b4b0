"""The adapter between a loaded `World` and the motion-grounding stage (`dynamics`).

`dynamics` takes plain values (a grid, a team, geometry, a taxonomy, a seed, the undecided
policy) and never a `World`; this module is the one place that reads those fields off a world.
"""

from __future__ import annotations

from dynamics.cache import GroundingCache
from dynamics.feasibility import GroundingSession
from semcov.config.world import World


def grounding_session(world: World, cache: GroundingCache | None = None) -> GroundingSession:
    """The `GroundingSession` of a loaded world: its grid, team, geometry, taxonomy, seed and
    `grounding.undecided` policy, with the verdict cache `cache` (a fresh one when None).

    Example:
        >>> session = grounding_session(load_world("worlds/dynamics_rubble_gap.yaml"))  # doctest: +SKIP
        >>> mask = session.admitted()  # (N, R, C) bool                                   # doctest: +SKIP
    """
    return GroundingSession(world.grid, world.team, geometry=world.geometry, taxonomy=world.taxonomy, seed=world.seed,
                            cache=cache, undecided=world.grounding.undecided)
