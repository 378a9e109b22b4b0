"""Perception through world files: held-out-style aerial scenes segmented, planned on, judged by their truth.

For each of `--worlds` seeds a scene of style family `--style` (`semcov.perception.styles`, seeded
camera model on) is rendered at `--size` pixels, and written with its truth label mask and a world
file beside it (`map.image` with `segmenter: unet`, the scene's `gsd_m`, `truth:`; a 20 x 20 grid;
a quadruped "spot" with the ground set and a UAV "hawk"). Starts are chosen on the truth as an
operator would on the map: spot on the cell with the most clear-road pixels, hawk on the farthest
cell from it that is at least 90 % UAV-admitted. Each
world is then loaded and planned as `python -m semcov.run WORLD --no-dynamics` would, and the plan
is judged against the truth grid (`semcov.pipeline.perception.plan_truth_figures`):

- unsafe cells: cells assigned to a robot the truth forbids there, as a share of all cells;
- truly reachable covered: cells some robot may truly enter that were assigned to such a robot;
- starts resolved: start cells the segmentation left unknown or gave a class the robot may not
  occupy, which took the robot's most-seen admissible class (`semcov.core.team.resolve_start_cells`);
- refused: a world the pipeline refuses (a start cell without a pixel of a class its robot may
  occupy) plans nothing and is reported as refused, its coverage counted as 0.

Then the closed loop runs in the labelled world (the truth mask's cell grid, `semcov.mission`,
without motion grounding, as `semcov.run` runs a world with a `truth:` section): the robots read
the classes within one cell, correct the shared map and replan. By default every reading is the
truth; `--sensor-error P` makes each reading wrong with probability P and `--sensor-confirmations
K` has a robot correct its map only once K viewpoints agree (`semcov.mission.sensing`; written into
each world's `sharing` section). Reported:

- violations: steps onto a cell the truth forbids the robot (the safety figure of execution);
- closed loop covered: truly reachable cells (connected to a start through cells the robot may
  truly enter) that some robot covered, over all of them, cells the segmentation left unknown
  included;
- corrections: cells the robots corrected, those corrected to a class that was not their truth
  (misreadings), and cells the final shared map holds wrong against the truth.

    python -m semcov.bench perception-worlds [--style organic] [--worlds 8] [--size 512] [--weights PT]
        [--min-confidence P] [--seed0 S] [--sensor-error P] [--sensor-confirmations K] [--out DIR]

Writes DIR/world_<seed>.yaml with its PNGs, DIR/results.json and DIR/table.md.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import cv2
import numpy as np

from semcov.core.errors import SemcovError

GRID_CELLS = 20


def _starts(truth: np.ndarray) -> tuple[list[int], list[int]]:
    """(spot, hawk) start cells of a truth label mask, as an operator would pick them on the map:
    spot on the cell with the most clear-road (class 6) pixels; hawk on the cell farthest from spot
    (Manhattan, first in row order on ties) among those whose pixels are at least 90 % UAV-admitted
    terrain (the most UAV-admitted cell if there is none). Unlabelled pixels (occluders, "no
    terrain") count against a cell: an operator does not start a robot where the image shows no
    ground, and a segmenter is right to call a cell that is mostly occluded unknown."""
    from semcov.core.grid import cell_histogram
    from semcov.core.taxonomy import DEFAULT_PROFILES

    hist = cell_histogram(truth, GRID_CELLS, GRID_CELLS, 10)  # (rows, cols, classes) pixel counts
    spot = np.unravel_index(int(np.argmax(hist[..., 6])), hist.shape[:2])
    h, w = truth.shape
    pixels = np.bincount(np.arange(h) * GRID_CELLS // h)[:, None] * np.bincount(np.arange(w) * GRID_CELLS // w)[None, :]
    share = hist[..., sorted(DEFAULT_PROFILES["uav"])].sum(axis=2) / pixels
    ok = share >= 0.9
    if not ok.any():
        ok = share == share.max()
    rr, cc = np.mgrid[0:GRID_CELLS, 0:GRID_CELLS]
    far = np.where(ok, np.abs(rr - spot[0]) + np.abs(cc - spot[1]), -1)
    hawk = np.unravel_index(int(np.argmax(far)), far.shape)
    return [int(spot[0]), int(spot[1])], [int(hawk[0]), int(hawk[1])]


def write_world(out: Path, seed: int, style: str, size: int, weights: Path | None, min_confidence: float | None,
                sharing: dict | None = None) -> Path:
    """Render scene `seed` of `style`, write its PNGs and world file into `out` (with a `sharing`
    section when given: the robots' sensing); the world file's path."""
    from semcov.perception.styles import render_family, sample_gsd_m

    image, mask = render_family(seed, size, style, camera=True)
    gsd = sample_gsd_m(seed, style)
    cv2.imwrite(str(out / f"scene_{seed}.png"), image[:, :, ::-1])
    cv2.imwrite(str(out / f"scene_{seed}_truth.png"), np.where(mask < 0, 255, mask).astype(np.uint8))
    spot, hawk = _starts(mask)
    source = {"path": f"scene_{seed}.png", "rows": GRID_CELLS, "cols": GRID_CELLS, "segmenter": "unet",
              "gsd_m": round(gsd, 6), "truth": f"scene_{seed}_truth.png"}
    if weights is not None:
        source["weights"] = str(Path(weights).resolve())
    if min_confidence is not None:
        source["min_confidence"] = min_confidence
    doc = {"name": f"{style}-{seed}", "seed": 0, "cell_size_m": round(size * gsd / GRID_CELLS, 6),
           "map": {"image": source}, "truth": {},  # the truth mask is the true world of the mission
           "robots": [{"name": "spot", "platform": "quadruped", "start": spot, "capabilities": "ground"},
                      {"name": "hawk", "platform": "uav", "start": hawk, "capabilities": "uav"}],
           "planner": {"name": "proposed"}, "output": {"figures": False}}
    if sharing:
        doc["sharing"] = sharing
    path = out / f"world_{seed}.yaml"
    path.write_text(f"# {style} scene {seed} at {gsd:.3f} m/px, written by python -m semcov.bench perception-worlds\n"
                    + json.dumps(doc, indent=1) + "\n")  # JSON is YAML
    return path


def score_world(path: Path) -> dict:
    """Load and plan one world and run its closed loop (no motion grounding); its figures against
    the truth, or `refused`."""
    from semcov.mission.loop import run_world_mission
    from semcov.pipeline.perception import plan_truth_figures
    from semcov.pipeline import load_world, plan_world

    try:
        world = load_world(path)
    except SemcovError as e:
        return {"world": path.name, "refused": str(e)}
    plan = plan_world(world, dynamics=False).plan
    truth = plan_truth_figures(world, plan)
    assert truth is not None  # write_world gives every world a truth mask
    mission = run_world_mission(world, plan, use_dynamics=False).summary()
    cells = GRID_CELLS * GRID_CELLS
    info = world.perception
    return {"world": path.name, "refused": None, "unknown_cells": int((world.grid.classes < 0).sum()),
            "starts_resolved": len(info.starts_resolved) if info is not None else 0,
            "cell_agreement": info.truth.agreement.agreement_known if info is not None and info.truth is not None else None,
            "unsafe_cells": truth.unsafe_assigned_cells, "unsafe_cells_pct": 100.0 * truth.unsafe_assigned_cells / cells,
            "spot_unsafe_cells": truth.robots["spot"].unsafe_assigned_cells,
            "truly_reachable_covered_pct": truth.coverage_truth_reachable_pct,
            "infeasible_allocation_truth_pct": truth.infeasible_allocation_truth_pct,
            "mission_violations": mission["violations"], "mission_converged": mission["converged"],
            "mission_covered_pct": mission["coverage_of_all_reachable_truth_pct"],
            "mission_cells_corrected": mission["cells_corrected"],
            "mission_falsely_corrected_cells": mission["sensor"]["falsely_corrected_cells"],
            "mission_final_map_wrong_cells": mission["sensor"]["server_map_wrong_cells"]}


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Options of `python -m semcov.bench perception-worlds` (module docstring)."""
    from semcov.perception.styles import FAMILIES

    p.add_argument("--style", choices=FAMILIES, default="organic", help="style family of the scenes (default organic)")
    p.add_argument("--worlds", type=int, default=8, help="scenes / world files (default 8)")
    p.add_argument("--size", type=int, default=512, help="scene edge in pixels (default 512)")
    p.add_argument("--seed0", type=int, default=5_000_000, help="first scene seed (default 5000000, outside training)")
    p.add_argument("--weights", type=Path, default=None, help="U-Net weights (default the shipped file)")
    p.add_argument("--min-confidence", type=float, default=None, help="world map.image.min_confidence (default the world default)")
    p.add_argument("--sensor-error", type=float, default=0.0,
                   help="closed loop: probability that one reading of a cell is wrong (world sharing.sensor_error; default 0)")
    p.add_argument("--sensor-confirmations", type=int, default=1,
                   help="closed loop: agreeing viewpoints before a reading corrects the map (default 1)")
    p.add_argument("--out", type=Path, default=Path("out/bench/perception_worlds"))


def main(args: argparse.Namespace) -> int:
    """Run the benchmark (module docstring); 0 on success."""
    if args.worlds < 1:
        raise SemcovError(f"--worlds: expected at least 1, got {args.worlds}")
    if args.size < 64:
        raise SemcovError(f"--size: expected at least 64 pixels, got {args.size}")
    if args.weights is not None and not Path(args.weights).is_file():
        raise SemcovError(f"--weights: no such file {args.weights}")
    if not 0.0 <= args.sensor_error <= 1.0:
        raise SemcovError(f"--sensor-error: expected a probability 0..1, got {args.sensor_error}")
    if args.sensor_confirmations < 1:
        raise SemcovError(f"--sensor-confirmations: expected at least 1, got {args.sensor_confirmations}")
    sharing = ({"sensor_error": args.sensor_error, "sensor_confirmations": args.sensor_confirmations}
               if args.sensor_error > 0 or args.sensor_confirmations > 1 else None)
    out = Path(args.out) / args.style
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows = []
    for k, seed in enumerate(range(args.seed0, args.seed0 + args.worlds)):
        path = write_world(out, seed, args.style, args.size, args.weights, args.min_confidence, sharing)
        row = score_world(path)
        rows.append(row)
        state = (f"refused: {row['refused']}" if row["refused"] else
                 f"unsafe {row['unsafe_cells']} cells ({row['unsafe_cells_pct']:.2f} %), truly reachable covered "
                 f"{row['truly_reachable_covered_pct']:.1f} %, unknown {row['unknown_cells']}, "
                 f"starts resolved {row['starts_resolved']}; closed loop: violations "
                 f"{row['mission_violations']}, covered {row['mission_covered_pct']:.1f} %, "
                 f"{row['mission_cells_corrected']} cells corrected ({row['mission_falsely_corrected_cells']} falsely), "
                 f"{row['mission_final_map_wrong_cells']} wrong on the final map")
        print(f"[{k + 1}/{args.worlds}] {path.name}: {state}", flush=True)
    planned = [r for r in rows if not r["refused"]]
    summary = {
        "style": args.style, "worlds": len(rows), "refused": len(rows) - len(planned),
        "starts_resolved": sum(r["starts_resolved"] for r in planned),
        "unsafe_cells_pct_mean": float(np.mean([r["unsafe_cells_pct"] for r in planned])) if planned else float("nan"),
        "unsafe_cells_pct_max": float(np.max([r["unsafe_cells_pct"] for r in planned])) if planned else float("nan"),
        "truly_reachable_covered_pct_mean": float(np.mean([r["truly_reachable_covered_pct"] if not r["refused"] else 0.0
                                                           for r in rows])),
        "cell_agreement_mean": float(np.mean([r["cell_agreement"] for r in planned if r["cell_agreement"] is not None]))
        if planned else float("nan"),
        "mission_violations": int(sum(r["mission_violations"] for r in planned)),
        "mission_unconverged": int(sum(not r["mission_converged"] for r in planned)),
        "mission_covered_pct_mean": float(np.mean([r["mission_covered_pct"] if not r["refused"] else 0.0 for r in rows])),
        "mission_falsely_corrected_cells": int(sum(r["mission_falsely_corrected_cells"] for r in planned)),
        "mission_final_map_wrong_cells": int(sum(r["mission_final_map_wrong_cells"] for r in planned)),
        "sensor_error": args.sensor_error, "sensor_confirmations": args.sensor_confirmations,
        "seconds": time.perf_counter() - t0,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores", "load_average": os.getloadavg(),
        "weights": str(args.weights) if args.weights else "shipped", "min_confidence": args.min_confidence,
    }
    (out / "results.json").write_text(json.dumps({"summary": summary, "rows": rows}, indent=1))
    table = ("| style | worlds | refused | unsafe cells % (mean / max) | truly reachable covered % (refused = 0) | cell agreement "
             "| closed loop: violations | closed loop: covered % (refused = 0) | unconverged "
             "| sensing: error / confirmations | cells falsely corrected | cells wrong on the final map |\n"
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|---:|---:|\n"
             f"| {args.style} | {summary['worlds']} | {summary['refused']} | {summary['unsafe_cells_pct_mean']:.2f} / "
             f"{summary['unsafe_cells_pct_max']:.2f} | {summary['truly_reachable_covered_pct_mean']:.1f} | "
             f"{summary['cell_agreement_mean']:.3f} | {summary['mission_violations']} | "
             f"{summary['mission_covered_pct_mean']:.1f} | {summary['mission_unconverged']} | "
             f"{args.sensor_error:g} / {args.sensor_confirmations} | {summary['mission_falsely_corrected_cells']} | "
             f"{summary['mission_final_map_wrong_cells']} |\n")
    (out / "table.md").write_text(table)
    print(table)
    print(f"wrote {out}/results.json, table.md and the world files ({summary['seconds']:.0f} s)")
    return 0
