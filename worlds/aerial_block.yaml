# An aerial image as the map source: the shipped U-Net segments worlds/assets/aerial_block.png
# (512 x 512 px at 0.25 m/px, rendered by semcov.perception.render_scene(512, 512, seed=3000001)),
# the label mask is aggregated into a 20 x 20 grid (6.4 m cells), and the team plans on it.
# The truth label mask lets `python -m semcov.run` report the cell-level agreement.
name: aerial-block
seed: 0
cell_size_m: 6.4
map:
  image:
    path: assets/aerial_block.png
    rows: 20
    cols: 20
    segmenter: unet
    truth: assets/aerial_block_truth.png
robots:
  - name: spot
    platform: quadruped
    start: [19, 2]   # truly clear road in every truth pixel of the cell; [19, 0] is truly an intact building
    capabilities: ground
  - name: hawk
    platform: uav
    start: [0, 19]
    capabilities: uav
planner: {name: proposed}
output: {figures: true}
