"""The one confidence default of the U-Net segmenter, in a module of its own that imports nothing
(so `confidence`, `infer`, `segmenters`, `source` and `ood` can all import it without a cycle);
`semcov.perception.confidence` measures it and re-exports it."""

from __future__ import annotations

DEFAULT_MIN_CONFIDENCE = 0.6
"""The one default calibrated softmax-confidence threshold (0..1) of the U-Net segmenter, used by
`evaluate`, `segment`, the `unet` segmenter (`UNetSegmenter`) and world runs (`map.image.min_confidence`
null): pixels below it become unknown. Every caller imports this constant (`confidence`, `infer`,
`segmenters`, `source`, `ood` and the command line re-export or read it; `tests/test_perception_finetune.py`
checks they agree). Measured on the shipped weights with `python -m semcov.perception confidence
--styles grid,organic,riverside,rural,downtown,settlement --images 8 --size 384 --seed0 4000100`
(held-out renders through the camera model, two test-time views; docs/adr/0010-uncertain-pixels-become-unknown.md):
from the plain argmax to 0.6 the ground robot's unsafe cells go 1.15 -> 0.81 % of known cells
(grid), 0.15 -> 0.13 % (organic), 0.24 -> 0.15 % (riverside), 0.20 -> 0.17 % (rural), 0.57 ->
0.37 % (downtown), 1.22 -> 0.63 % (settlement), keeping 90 / 92 / 96 / 94 / 81 / 89 % of its truly
reachable cells; 0.7 gives 0.59 / 0.13 / 0.11 / 0.13 / 0.13 / 0.28 % at 85 / 89 / 94 / 92 / 77 /
85 %: below 90 % kept in four families. `infer.predict_mask` itself defaults to 0 (plain argmax)
as a library function; `evaluate --min-confidence 0` scores the argmax."""
