# 3 x 3 road block; row 0 and row 2 each have a wall across column 1 with an opening:
# row 0 opening 0.50 m (passable for a 0.30 m body), row 2 opening 0.20 m (too narrow).
# The middle row (1) is blocked by a 1 m wall across column 1 entirely.
name: corridor
seed: 5
cell_size_m: 2.0
map:
  inline:
    - [6, 6, 6]
    - [6, 6, 6]
    - [6, 6, 6]
geometry:
  boxes:
    # wall across the middle row's middle cell: x in [2.5, 3.5], y in [2, 4]
    - {center_m: [3.0, 3.0], size_m: [1.0, 2.0], height_m: 1.0}
    # row 0 (north, y in [4, 6]): opening 0.50 m centred at y = 5
    - {center_m: [3.0, 4.375], size_m: [1.0, 0.75], height_m: 1.0}
    - {center_m: [3.0, 5.625], size_m: [1.0, 0.75], height_m: 1.0}
    # row 2 (south, y in [0, 2]): opening 0.20 m centred at y = 1
    - {center_m: [3.0, 0.45], size_m: [1.0, 0.9], height_m: 1.0}
    - {center_m: [3.0, 1.55], size_m: [1.0, 0.9], height_m: 1.0}
robots:
  - {name: dog, platform: quadruped, start: [1, 0], capabilities: ground}
  - {name: bird, platform: uav, start: [1, 2], capabilities: uav}
