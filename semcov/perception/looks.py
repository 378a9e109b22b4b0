"""Looks the shipped weights were never trained on, rendered by the project's own renderer with
exact labels: stand-ins for a user's imagery when measuring fine-tuning (`train --data`).

    python -m semcov.perception render out/look_train --look low-drone --images 30 --seed0 7000000 --size 256

- "low-drone": downtown layouts (`layouts_downtown.downtown_layout`) seen from a low flight at
  `LOW_DRONE_GSD_M` = 0.08 m/px (every training render is 0.15-0.4 m/px) by a camera with another
  colour response than the renderer's (hue turned 40 degrees, saturation x 0.6, gamma 1.4:
  `other_sensor`), then the seeded camera model of the style families (`augment.photometric`).

A look is a deterministic function of its seed. It is not an independent renderer: it shares the
project's materials and layouts, so it measures how fine-tuning moves a model between looks, not
how the model does on real photographs.
"""

from __future__ import annotations

import numpy as np

from semcov.core.errors import SemcovError

LOOKS = ("low-drone",)
LOW_DRONE_GSD_M = 0.08


def other_sensor(image: np.ndarray, hue_deg: float = 40.0, saturation: float = 0.6, gamma: float = 1.4) -> np.ndarray:
    """An (H, W, 3) uint8 RGB image as a camera with another colour response would record it: hue
    turned by `hue_deg` degrees, saturation scaled by `saturation`, then each channel v (0..1) mapped
    to v ** `gamma`."""
    import cv2

    hsv = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2HSV).astype(np.float32)
    hsv[..., 0] = (hsv[..., 0] + hue_deg / 2.0) % 180.0  # OpenCV's 8-bit hue is degrees / 2
    hsv[..., 1] *= saturation
    rgb = cv2.cvtColor(np.clip(hsv, 0, 255).astype(np.uint8), cv2.COLOR_HSV2RGB).astype(np.float32) / 255.0
    return np.clip(255.0 * rgb**gamma + 0.5, 0, 255).astype(np.uint8)


def render_look(seed: int, size: int | tuple[int, int], look: str = "low-drone") -> tuple[np.ndarray, np.ndarray]:
    """One sample of `look`: (image (H, W, 3) uint8 RGB, mask (H, W) int16 class ids, -1 unlabelled)."""
    from semcov.perception.augment import photometric
    from semcov.perception.layouts_downtown import downtown_layout
    from semcov.perception.render import AerialStyle, render_aerial

    if look not in LOOKS:
        raise SemcovError(f"look: unknown look {look!r}; expected one of {list(LOOKS)}")
    h, w = (size, size) if isinstance(size, int) else size
    rng = np.random.default_rng([seed, 0x100C])
    water = "clean" if rng.random() < 0.6 else "muddy"
    lay = downtown_layout(h, w, seed=seed, gsd_m=LOW_DRONE_GSD_M)
    image = render_aerial(lay.mask, seed=seed + 7919, gsd_m=LOW_DRONE_GSD_M,
                          style=AerialStyle(water_style=water, materials="real"), hints=lay.hints())
    image = photometric(other_sensor(image), np.random.default_rng([seed, 0xCA3]))
    return image, lay.mask
