# Test data for `python -m semcov.bench table2 --worlds` (tests/test_bench_table2_worlds.py):
# the 11 x 11 MovingAI maze drawn for the project (worlds/movingai_maze.map), trees mapped to
# semcov's tree class; a quadruped and a UAV.
name: movingai maze
seed: 1
cell_size_m: 1.5
map:
  movingai: {path: ../../../worlds/movingai_maze.map}
robots:
  - {name: spot, platform: quadruped, start: [1, 1], capabilities: ground}
  - {name: hawk, platform: uav, start: [9, 9], capabilities: uav}
