"""Photometric augmentation of training crops: camera blur, JPEG, haze, colour jitter and noise.

Each effect is drawn independently per crop from the generator it is given (deterministic for a
seed). Geometric augmentation (90-degree rotations and flips) is done per batch in `train._batch`;
`rotate` adds arbitrary-angle rotation for a crop and its label mask.
"""

from __future__ import annotations

import cv2
import numpy as np


def photometric(image: np.ndarray, rng: np.random.Generator, strength: float = 1.0) -> np.ndarray:
    """A photometrically perturbed copy of an (H, W, 3) uint8 RGB crop.

    Effects (each with probability about 0.3-0.5, scaled by `strength` in [0, 1]):
    Gaussian blur sigma 0.3-1.5 px; JPEG quality 30-90; haze (blend towards a bright grey-blue,
    5-35 %); per-channel gain 0.85-1.15 (white balance) and global exposure 0.75-1.25; additive
    Gaussian noise sigma 1-6 grey levels.
    """
    out = image.astype(np.float32)
    if rng.random() < 0.5 * strength:  # white balance and exposure
        out *= rng.uniform(0.85, 1.15, 3).astype(np.float32) * np.float32(rng.uniform(0.75, 1.25))
    if rng.random() < 0.3 * strength:  # haze
        a = float(rng.uniform(0.05, 0.35))
        veil = np.array([rng.uniform(180, 230)] * 2 + [rng.uniform(200, 240)], dtype=np.float32)
        out = (1 - a) * out + a * veil
    out = np.clip(out, 0, 255).astype(np.uint8)
    if rng.random() < 0.4 * strength:  # camera blur
        out = cv2.GaussianBlur(out, (0, 0), float(rng.uniform(0.3, 1.5)))
    if rng.random() < 0.3 * strength:  # sensor noise
        noisy = out.astype(np.float32) + rng.normal(0, rng.uniform(1, 6), out.shape).astype(np.float32)
        out = np.clip(noisy, 0, 255).astype(np.uint8)
    if rng.random() < 0.4 * strength:  # JPEG
        ok, buf = cv2.imencode(".jpg", out[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(30, 91))])
        if ok:
            out = cv2.imdecode(buf, cv2.IMREAD_COLOR)[:, :, ::-1]
    return np.ascontiguousarray(out)


def rotate(image: np.ndarray, mask: np.ndarray, angle_deg: float, border_label: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Rotate an image (bilinear, reflected border) and its int16 mask (nearest; pixels from outside the
    crop get `border_label`, which training ignores) by `angle_deg` degrees about the centre."""
    h, w = mask.shape
    m = cv2.getRotationMatrix2D((w / 2, h / 2), angle_deg, 1.0)
    im = cv2.warpAffine(image, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT_101)
    lab = cv2.warpAffine(mask.astype(np.int16), m, (w, h), flags=cv2.INTER_NEAREST,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=border_label)
    return im, lab
