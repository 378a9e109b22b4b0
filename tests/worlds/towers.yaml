# 1 x 5: open ground with two buildings: 17 m (UAV at 20 m with 2 m clearance passes over) and
# 23 m (blocks the UAV's cell at its fixed 20 m altitude).
name: towers
seed: 9
cell_size_m: 4.0
map:
  inline:
    - [6, 1, 6, 2, 6]
geometry:
  building_no_damage: {mean: 17.0, std: 0.0, min: 0.0, max: 100.0}
  building_medium_damage: {mean: 23.0, std: 0.0, min: 0.0, max: 100.0}
robots:
  - {name: bird, platform: uav, start: [0, 0], capabilities: uav}
