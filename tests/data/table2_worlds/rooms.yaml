# Test data for `python -m semcov.bench table2 --worlds` (tests/test_bench_table2_worlds.py):
# the 16 x 24 MovingAI map drawn for the project (worlds/movingai_rooms.map), two quadrupeds and a UAV.
name: movingai rooms
seed: 3
cell_size_m: 2.0
map:
  movingai: {path: ../../../worlds/movingai_rooms.map}
robots:
  - {name: spot-west, platform: quadruped, start: [1, 1], capabilities: ground}
  - {name: spot-east, platform: quadruped, start: [13, 21], capabilities: ground}
  - {name: hawk, platform: uav, start: [1, 12], capabilities: uav}  # MovingAI walls (@) are out of bounds
