# 1 x 5 road: two 6 cm stairs (climbable), then a 0.18 m ledge (above the 0.15 m step height)
name: stairs
seed: 11
cell_size_m: 2.0
map:
  inline:
    - [6, 6, 6, 6, 6]
geometry:
  boxes:
    - {center_m: [6.0, 1.0], size_m: [8.0, 2.0], height_m: 0.06}
    - {center_m: [7.0, 1.0], size_m: [6.0, 2.0], height_m: 0.12}
    - {center_m: [9.0, 1.0], size_m: [2.0, 2.0], height_m: 0.30}
robots:
  - {name: dog, platform: quadruped, start: [0, 0], capabilities: ground}
  - {name: bird, platform: uav, start: [0, 4], capabilities: uav}
