"""Planner interface and registry: every planner maps (grid, team) to a Plan with one signature.

    planner(grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0, **params) -> Plan

`PLANNERS` holds one `RegisteredPlanner` per `--planner` name: the proposed capability-aware
planner (here), the `balanced` planner (`semcov.planning.balanced`; mission time in seconds), its
`balanced_steps` variant (makespan in moves) and the capability-blind baselines (`semcov.planning.baselines`), each behind the `Planner` protocol.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Literal, Protocol, Sequence

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from semcov.planning.baselines.boustrophedon import plan_boustrophedon
from semcov.planning.baselines.darp import plan_darp
from semcov.planning.baselines.lsmcpp import plan_lsmcpp
from semcov.planning.baselines.mfc import plan_mfc
from semcov.config.validation import Float, Int, bounded_message, field_errors
from semcov.planning.proposed.coverage import coverage_path
from semcov.planning.proposed.decompose import geodesic_voronoi
from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.plans import Plan, PlannerFailure
from semcov.planning.balanced.search import plan_balanced, plan_balanced_steps
from semcov.core.team import Robot, admitted_masks, check_team



class Planner(Protocol):
    """A coverage planner. `seed` seeds any randomness; `admitted` is an (N, R, C) bool override of
    the cells each robot may occupy (grounding feedback; None: its capability set on the grid); a
    planner's own options (the world's `planner.params`, code-only arguments) are further keyword
    arguments (`params`)."""

    def __call__(self, grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0,
                 admitted: np.ndarray | None = None, **params: Any) -> Plan: ...


@dataclass(frozen=True)
class PlannerFunction:
    """One planner function (typed keyword options of its own) as a `Planner`.

    A capability-aware function receives `admitted` as it is; a capability-blind one (the
    baselines ignore capability sets, so grounding feedback means nothing to them) takes none, and
    a call that passes one fails with PlannerFailure("bad_parameters"). `inspect.signature` of an
    instance is that of the function (`__wrapped__`).

    Attributes:
        function: the planner function, `function(grid, team, *, seed, [admitted,] **options)`.
        capability_aware: whether `function` honours capability sets and takes `admitted`.
    """

    function: Callable[..., Plan]
    capability_aware: bool

    @property
    def __wrapped__(self) -> Callable[..., Plan]:
        return self.function

    def __call__(self, grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0,
                 admitted: np.ndarray | None = None, **params: Any) -> Plan:
        if self.capability_aware:
            return self.function(grid, team, seed=seed, admitted=admitted, **params)
        if admitted is not None:
            name = getattr(self.function, "__name__", "planner")
            raise PlannerFailure(name, "bad_parameters", "a capability-blind planner takes no admitted cells")
        return self.function(grid, team, seed=seed, **params)


def plan_capability_aware(
    grid: SemanticGrid, team: Sequence[Robot], *, seed: int = 0, admitted: np.ndarray | None = None
) -> Plan:
    """The proposed planner: capability-constrained geodesic Voronoi, then greedy coverage per robot.

    Args:
        grid: the semantic map.
        team: robots, in priority order for distance ties.
        seed: unused (the method is deterministic); accepted for a uniform planner signature.
        admitted: optional (N, R, C) bool override of the cells each robot may occupy (defaults to
            its capability set on the grid); motion grounding uses it to exclude cells a robot's
            dynamics cannot reach.
    """
    del seed
    t0 = time.perf_counter()
    if admitted is None:
        admitted = admitted_masks(grid, team)
    owner = geodesic_voronoi(grid, team, admitted)
    allocation = owner[None, :, :] == np.arange(len(team))[:, None, None]
    paths = []
    for i, robot in enumerate(team):
        path, missed = coverage_path(admitted[i], allocation[i], robot.start)
        assert len(missed) == 0, "a Voronoi cell is reachable by construction"
        paths.append(path)
    return Plan("proposed", allocation, paths, time.perf_counter() - t0)


class NoParams(BaseModel):
    """Declared parameters of a planner that takes none (strict: every key is unknown)."""

    model_config = ConfigDict(extra="forbid", frozen=True)


class BalancedStepsParams(NoParams):
    """`balanced_steps` parameters a world file may set (`plan_balanced_steps`)."""

    max_rounds: Int = Field(default=60, ge=1, le=10_000)
    breakpoints_per_round: Int = Field(default=12, ge=1, le=1000)
    max_edits: Int = Field(default=200, ge=0, le=1_000_000)
    walk_budget_cells: Int = Field(default=20_000_000, ge=1, le=10**10)
    tours: bool = Field(default=False, strict=True)  # every walk returns to its start (`plan_balanced`)


class BalancedParams(BalancedStepsParams):
    """`balanced` parameters a world file may set (`plan_balanced`)."""

    objective: Literal["time", "steps"] = "time"


class DarpParams(NoParams):
    """`darp` parameters a world file may set (`plan_darp`)."""

    max_iter: Int = Field(default=80000, ge=1, le=1_000_000)
    cc_variation: Float = Field(default=0.01, gt=0, le=1)
    random_level: Float = Field(default=0.0001, ge=0, le=1)
    dcells: Int = Field(default=2, ge=0, le=10_000)
    portions: list[Float] | None = Field(default=None, min_length=1, max_length=1000)


class MfcParams(NoParams):
    """`mfc` parameters a world file may set (`plan_mfc`)."""

    spanning_tree: Literal["bfs", "kruskal"] | None = None
    mapping: Literal["cell", "subcell"] = "cell"


class LsmcppParams(NoParams):
    """`lsmcpp` parameters a world file may set (`plan_lsmcpp`)."""

    iterations: Int = Field(default=2000, ge=0, le=1_000_000)
    forced_dedup_every: Int = Field(default=100, ge=1, le=1_000_000)
    t0: Float = Field(default=1.0, gt=0, le=1e6)
    t_final: Float = Field(default=0.1, gt=0, le=1e6)
    gamma: Float = Field(default=0.01, ge=0, le=1e3)
    operator_priority: Literal["heur", "random"] = "heur"
    pool_sampling: Literal["roulette", "random"] = "roulette"
    granularity: Literal["half", "cell"] = "half"
    mapping: Literal["cell", "subcell"] = "cell"


@dataclass(frozen=True)
class RegisteredPlanner:
    """One entry of `PLANNERS`.

    Attributes:
        name: the `--planner` name, also `Plan.planner` of its plans.
        function: the planner function (`plan` is it as a `Planner`).
        capability_aware: whether it honours each robot's capability set and so takes `admitted=`
            (motion grounding re-decomposes with it); the baselines do neither.
        params: its declared parameters (a strict pydantic model): what a world's
            `planner.params` may set, with types and ranges.
        code_params: keyword arguments only code passes (arrays, cost objects; never read from a
            world file): handed to the planner unvalidated.
    """

    name: str
    function: Callable[..., Plan]
    capability_aware: bool
    params: type[NoParams] = NoParams
    code_params: frozenset[str] = field(default_factory=frozenset)

    @property
    def plan(self) -> Planner:
        """The planner behind the `Planner` protocol (`PlannerFunction`)."""
        return PlannerFunction(self.function, self.capability_aware)

    def check_params(self, params: dict[str, Any], where: str = "planner.params", code: bool = True) -> dict[str, Any]:
        """`params` validated against the declared parameters (`params`), values coerced (an
        integer given for a float); with `code`, `code_params` keys pass unchecked. SemcovError
        names the planner and, for an unknown key, lists the accepted ones."""
        declared = set(self.params.model_fields)
        passed = self.code_params if code else frozenset()
        unknown = sorted(str(k)[:60] for k in params if k not in declared and k not in passed)
        if unknown:
            accepted = sorted(declared) or "none"
            raise SemcovError(bounded_message(f"{where}: unknown parameter(s) {unknown[:6]} of planner {self.name!r}; "
                                              f"it accepts {accepted}"))
        given = {k: v for k, v in params.items() if k in declared}
        try:
            model = self.params.model_validate(given)
        except ValidationError as e:
            raise SemcovError(bounded_message(f"planner {self.name!r}: " + "; ".join(field_errors(e, where)))) from None
        return {**{k: v for k, v in params.items() if k in passed}, **{k: getattr(model, k) for k in given}}


PLANNERS: dict[str, RegisteredPlanner] = {
    p.name: p
    for p in (
        RegisteredPlanner("proposed", plan_capability_aware, capability_aware=True,
                          code_params=frozenset({"admitted"})),
        RegisteredPlanner("balanced", plan_balanced, capability_aware=True,
                          params=BalancedParams, code_params=frozenset({"admitted", "step_costs"})),
        RegisteredPlanner("balanced_steps", plan_balanced_steps, capability_aware=True,
                          params=BalancedStepsParams, code_params=frozenset({"admitted", "step_costs", "objective"})),
        RegisteredPlanner("darp", plan_darp, capability_aware=False, params=DarpParams),
        RegisteredPlanner("boustrophedon", plan_boustrophedon, capability_aware=False),
        RegisteredPlanner("mfc", plan_mfc, capability_aware=False, params=MfcParams),
        RegisteredPlanner("lsmcpp", plan_lsmcpp, capability_aware=False, params=LsmcppParams),
    )
}


def planner_names() -> list[str]:
    """Names accepted by `make_plan` and `--planner`."""
    return list(PLANNERS)


def get_planner(name: str) -> RegisteredPlanner:
    """The planner registered under `name`; SemcovError naming the choices otherwise."""
    if not isinstance(name, str) or name not in PLANNERS:
        shown = repr(name) if len(repr(name)) <= 60 else repr(name)[:57] + "..."
        raise SemcovError(f"planner: unknown planner {shown}; expected one of {list(PLANNERS)}")
    return PLANNERS[name]


def make_plan(
    grid: SemanticGrid, team: Sequence[Robot], planner: str = "proposed", *, seed: int = 0, **params
) -> Plan:
    """Check the team against the grid and `params` against the planner's declared parameters
    (`RegisteredPlanner.check_params`), then run the named planner. Runtime is measured here."""
    check_team(grid, team)
    entry = get_planner(planner)
    params = entry.check_params(params)
    t0 = time.perf_counter()
    result = entry.plan(grid, team, seed=seed, **params)
    result.runtime_s = time.perf_counter() - t0
    return result
