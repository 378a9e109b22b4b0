"""The configuration layer: typed, validated sections of a world file.

`semcov.config.world` is its root (the whole world document); the modules here hold the sections that
other layers consume as typed objects: `motion` (robots' motion limits, the world's `geometry` and
`grounding`), `mission` (`truth`, `sharing`, `faults`), `maps` (the map sources). Everything here is
pydantic, validated once when the world is read, and runs nothing: no segmentation, no planning.
"""
