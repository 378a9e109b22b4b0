# 2 x 4 road; north row rises 0.5 m per 2 m cell (14 deg, walkable under 25 deg), south row
# has a 1.6 m rise over one cell (39 deg, too steep) between columns 1 and 2.
name: ramps
seed: 2
cell_size_m: 2.0
map:
  inline:
    - [6, 6, 6, 6]
    - [6, 6, 6, 6]
geometry:
  elevation_m:
    - [0.0, 0.5, 1.0, 1.5]
    - [0.0, 0.0, 1.6, 1.6]
robots:
  - {name: dog, platform: quadruped, start: [1, 0], capabilities: ground}
  - {name: bird, platform: uav, start: [0, 0], capabilities: uav}
