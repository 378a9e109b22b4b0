"""The segmenter's calibrated per-cell class posterior rides in the grid (`SemanticGrid.posterior`),
through the segmentation cache, and planning admits a cell to a robot only when the posterior mass
on its capability set reaches `safety.planning_threshold` (issue 24 item 1)."""

from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from semcov.config.safety import SafetySpec
from semcov.core.errors import SemcovError
from semcov.core.grid import SemanticGrid
from semcov.core.team import Robot
from semcov.perception.infer import VIEW_FLIPS
from semcov.perception.model import load_weights
from semcov.perception.segmenters import UNetSegmenter, cell_map, class_posterior
from semcov.pipeline import load_world, plan_coverage
from semcov.pipeline.perception import planning_admitted, posterior_admitted

ROOT = Path(__file__).resolve().parents[1]
GROUND = frozenset({6, 7})


@pytest.fixture(scope="module")
def image() -> np.ndarray:
    full = cv2.imread(str(ROOT / "worlds" / "assets" / "aerial_block.png"), cv2.IMREAD_COLOR)[:, :, ::-1]
    return np.ascontiguousarray(full[:128, :128])


@pytest.fixture(scope="module")
def seg() -> UNetSegmenter:
    return UNetSegmenter(threads=1, views=2)


def _by_hand(model, image: np.ndarray, views: int) -> np.ndarray:
    """(K + 1, H, W) mean calibrated softmax over the views, straight from the network (no tiling,
    no folded batch norms): the reference the per-cell posterior is checked against."""
    x = torch.from_numpy(image.copy()).permute(2, 0, 1).float().div(255.0)[None]
    with torch.no_grad():
        probs = []
        for dims in VIEW_FLIPS[views]:
            view = x.flip(dims) if dims else x
            p = torch.softmax(model(view) / model.temperature, dim=1)
            probs.append(p.flip(dims) if dims else p)
    return torch.stack(probs).mean(0)[0].numpy()


def test_posterior_rows_sum_to_one_and_match_the_networks_pixels(image, seg):
    labels, stats, post = seg.segment_for_grid(image, None, 8, 8)
    assert post.shape == (8, 8, 10) and post.dtype == np.float32
    assert np.allclose(post.sum(axis=2), 1.0, atol=1e-5) and post.min() >= 0
    probs = _by_hand(load_weights(None), image, 2)  # (11, 128, 128)
    cells = probs.reshape(11, 8, 16, 8, 16).mean(axis=(2, 4))  # 16 x 16 pixels per cell
    expect = cells[:10] + cells[10:] / 10  # "no terrain" spread evenly over the classes
    assert np.abs(post - expect.transpose(1, 2, 0)).max() < 2e-3
    # the same pass gives the mask and the statistics segment_with_statistics gives
    again, stats2 = seg.segment_with_statistics(image, None)
    assert np.array_equal(labels, again) and stats == pytest.approx(stats2)


def test_posterior_is_invariant_to_how_cells_are_grouped_and_to_the_views_symmetry(image, seg):
    _, _, fine = seg.segment_for_grid(image, None, 8, 8)
    _, _, coarse = seg.segment_for_grid(image, None, 4, 4)
    assert np.abs(fine.reshape(4, 2, 4, 2, 10).mean(axis=(1, 3)) - coarse).max() < 1e-5
    # a uniform image region: with the four views (turned and mirrored) averaged, the posterior of
    # a uniform image is the same in mirrored cells, whatever the network does near the borders
    uniform = np.zeros((96, 96, 3), np.uint8) + np.array((92, 128, 64), np.uint8)
    sym = UNetSegmenter(threads=1, views=4)
    _, _, post = sym.segment_for_grid(uniform, None, 6, 6)
    assert np.abs(post - post[::-1]).max() < 1e-5 and np.abs(post - post[:, ::-1]).max() < 1e-5


def test_no_terrain_and_uncovered_cells(image, seg):
    means = np.zeros((1, 2, 11))
    means[0, 0, 6], means[0, 0, 10] = 0.5, 0.5  # half road, half "no terrain"
    means[0, 1] = np.nan  # no counted pixel
    post = class_posterior(means)
    assert post[0, 0, 6] == pytest.approx(0.55) and post[0, 0, 0] == pytest.approx(0.05)
    assert np.allclose(post[0, 1], 0.1)
    covered = np.ones(image.shape[:2], bool)
    covered[:, 64:] = False  # the right half outside the survey
    _, _, half = seg.segment_for_grid(image, covered, 2, 2)
    assert np.allclose(half[:, 1], 0.1)  # no data: uniform
    _, _, full = seg.segment_for_grid(image, None, 2, 2)
    assert np.abs(half[:, 0] - full[:, 0]).max() < 1e-5  # the covered half is untouched
    with pytest.raises(SemcovError, match="does not fit"):
        cell_map((8, 8), (9, 2))


def _world(tmp_path: Path, image: np.ndarray, threshold: float | None = None, rows: int = 8) -> Path:
    cv2.imwrite(str(tmp_path / "aerial.png"), image[:, :, ::-1])
    safety = "" if threshold is None else f"safety: {{planning_threshold: {threshold}}}\n"
    (tmp_path / "w.yaml").write_text(
        f"cell_size_m: {128 * 0.25 / rows}\nmap: {{image: {{path: aerial.png, rows: {rows}, cols: {rows}, segmenter: unet}}}}\n"
        + safety + f"robots: [{{name: spot, platform: quadruped, start: [{rows * 5 // 8}, 0], capabilities: ground}},"
        " {name: hawk, platform: uav, start: [0, 1], capabilities: uav}]\n")
    return tmp_path / "w.yaml"


def test_the_posterior_survives_the_segmentation_cache(tmp_path, image, monkeypatch):
    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", str(tmp_path / "cache"))
    first = load_world(_world(tmp_path, image))
    again = load_world(_world(tmp_path, image))
    assert first.perception.segmentation_cached is False and again.perception.segmentation_cached is True
    assert first.grid.posterior is not None and np.array_equal(first.grid.posterior, again.grid.posterior)
    # an entry written before the posterior was kept (mask and statistics only) is not read as a whole one
    for f in (tmp_path / "cache").glob("*.posterior"):
        f.unlink()
    third = load_world(_world(tmp_path, image))
    assert third.perception.segmentation_cached is False and np.array_equal(third.grid.posterior, first.grid.posterior)
    # another grid over the same image is another entry, with its own posterior
    other = load_world(_world(tmp_path, image, rows=4))
    assert other.perception.segmentation_cached is False and other.grid.posterior.shape == (4, 4, 10)


def _grid(mass: float) -> SemanticGrid:
    """A 1 x 3 road grid whose middle cell has posterior mass `mass` on the ground set {6, 7}."""
    post = np.full((1, 3, 10), 0.0)
    post[0, :, 6] = 1.0
    post[0, 1, 6], post[0, 1, 0] = mass, 1.0 - mass
    return SemanticGrid(np.full((1, 3), 6, np.int16), posterior=post)


def test_a_cell_just_below_the_threshold_is_not_planned_just_above_it_is():
    team = [Robot("spot", "quadruped", (0, 0), GROUND)]
    assert posterior_admitted(_grid(0.7), team, 0.7)[0].tolist() == [[True, True, True]]  # at the threshold: planned
    assert posterior_admitted(_grid(0.7 - 1e-4), team, 0.7)[0].tolist() == [[True, False, True]]
    assert posterior_admitted(_grid(0.7 + 1e-4), team, 0.7)[0].tolist() == [[True, True, True]]
    # the robot's own start cell stays its own, however unsure the segmenter was there
    assert posterior_admitted(_grid(0.1), [Robot("spot", "quadruped", (0, 1), GROUND)], 0.7)[0].tolist() == [[True, True, True]]
    assert posterior_admitted(_grid(0.1), team, 0.0) is None  # 0 switches it off
    assert posterior_admitted(SemanticGrid(np.full((1, 3), 6, np.int16)), team, 0.7) is None  # no posterior


def test_planning_threshold_is_validated():
    assert SafetySpec().planning_threshold == SafetySpec.model_fields["planning_threshold"].default
    SafetySpec(planning_threshold=0.0)
    SafetySpec(planning_threshold=0.999)
    for bad in (-0.01, 1.0, 1.5):
        with pytest.raises(ValueError, match="planning_threshold"):
            SafetySpec(planning_threshold=bad)


def test_planning_never_assigns_a_cell_below_the_threshold(tmp_path, image, monkeypatch):
    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", str(tmp_path / "cache"))
    strict = load_world(_world(tmp_path, image, threshold=0.95))
    held = planning_admitted(strict)
    assert held is not None
    post = strict.grid.posterior
    for i, robot in enumerate(strict.team):
        mass = post[:, :, sorted(robot.capabilities)].sum(axis=2)
        low = mass < 0.95
        low[robot.start] = False
        assert not (held[i] & low).any()
    plan = plan_coverage(strict)
    assert not (np.asarray(plan.allocation, bool) & ~held).any()
    loose = load_world(_world(tmp_path, image, threshold=0.0))
    assert planning_admitted(loose) is None
    assert np.asarray(plan_coverage(loose).allocation, bool).sum() > np.asarray(plan.allocation, bool).sum()


def test_the_entry_rule_starts_from_the_segmenters_posterior(tmp_path, image, monkeypatch):
    from semcov.mission.loop import MissionConfig, team_belief
    from semcov.core.team import capability_lut

    monkeypatch.setenv("SEMCOV_SEGMENTATION_CACHE", str(tmp_path / "cache"))
    world = load_world(_world(tmp_path, image))
    lut = capability_lut(world.team, world.taxonomy.num_classes)
    belief = team_belief(world.grid, lut, MissionConfig.from_world(world))
    assert belief is not None and belief.posterior is world.grid.posterior
    cells = np.arange(world.grid.classes.size)
    spot = next(i for i, r in enumerate(world.team) if r.name == "spot")
    mass = world.grid.posterior.reshape(-1, 10)[:, sorted(world.team[spot].capabilities)].sum(axis=1)
    assert np.abs(belief.admission(spot, cells) - mass).max() < 1e-4  # before any reading: the segmenter's mass
    assert mass.min() < 0.9 < mass.max()  # an unsure map: not the flat map_prior 0.9 of a grid without one
