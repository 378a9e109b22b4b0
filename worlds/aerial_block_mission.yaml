# The aerial-image world of aerial_block.yaml with its closed loop: the truth label mask is the
# true world of the mission (its 20 x 20 cell grid), so the robots meet what the segmentation got
# wrong, correct the shared map and replan; the report judges coverage and violations on the truth.
# A timed event on top: at t = 40 s the pond spreads over the open ground west of it.
name: aerial-block-mission
seed: 0
cell_size_m: 6.4
map:
  image:
    path: assets/aerial_block.png
    rows: 20
    cols: 20
    segmenter: unet
    truth: assets/aerial_block_truth.png
truth:
  events:
    - {t: 40.0, region: [17, 4, 18, 7], class: 0, label: the pond floods the open ground west of it}
robots:
  - name: spot
    platform: quadruped
    start: [19, 2]   # truly clear road in every truth pixel of the cell
    capabilities: ground
  - name: hawk
    platform: uav
    start: [0, 19]
    capabilities: uav
planner: {name: proposed}
output: {figures: true}
