# The default 20x20 flooded block with a true world that differs from the perceived map:
# content hidden inside cells by dominant-class aggregation, one misread cell, a road that
# becomes blocked and a flood that recedes. `python -m semcov.run worlds/default_truth.yaml`
# plans on the perceived map, then runs the closed loop (deltas + local replanning).
name: default-flooded-block-truth
seed: 7
cell_size_m: 2.0
map:
  scene: {rows: 20, cols: 20, seed: 7}
robots:
  - name: spot
    platform: quadruped
    start: [17, 0]
    capabilities: ground
  - name: hawk
    platform: uav
    start: [0, 17]
    capabilities: uav
planner: {name: proposed}
truth:
  hidden: {threshold: 0.35}      # a cell truly holds non-admitted content above 35 % of its pixels
  cells:
    - {cell: [12, 3], class: 4}  # rubble the aerial map read as open ground
  events:
    - {t: 40.0, region: [6, 7, 6, 11], class: 4, label: road blocked by rubble}
    - {t: 90.0, region: [10, 13, 13, 16], class: 6, label: flood recedes}
# auth: DEMO keys for the server/agent processes (python -m semcov.mission.server|agent). They ship
# in the repository, so anyone can read them: they authenticate nothing. Real teams make their own
# (python -m semcov.sharing.auth WORLD --out keys.json, mode 0600, kept out of version control).
sharing: {transport: inproc, encoding: delta, f_hz: 10, speed_cells_per_s: 1.0, sensor_radius: 1,
          auth: {key_file: default_truth.keys.json}}
output: {figures: true}
