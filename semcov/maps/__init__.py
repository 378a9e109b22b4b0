"""The map layer: every map source that is data -> SemanticGrid.

Modules: `sources` (a world's inline, npy, mask, scene and movingai maps: `load_map`, and
`load_world` / `world_from_dict` for worlds whose map is data), `scenes` (seeded synthetic
post-disaster maps), `movingai` (MovingAI .map files). A `map.image` source needs a segmenter:
`semcov.pipeline.load_world` resolves it through `semcov.perception`.
"""
