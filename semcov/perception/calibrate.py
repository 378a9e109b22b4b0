"""Temperature scaling of the U-Net's softmax confidences.

A network trained with cross-entropy is usually over-confident: its top softmax probability is
higher than its accuracy. One scalar T > 0 divides the logits before the softmax; T is chosen to
minimise the negative log-likelihood of the true labels on held-out images that were not used for
training (a 1-D bounded search over log T). The argmax, and so the predicted class, does not change;
only the confidence, and with it which pixels fall below `min_confidence` and become unknown. The
expected calibration error (ECE, `confidence.expected_calibration_error`) is reported before and
after. T is stored in the weights (`UNet.temperature`) and used by `infer.predict_mask`.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from semcov.core.errors import SemcovError
from semcov.perception.confidence import expected_calibration_error

T_RANGE = (0.05, 20.0)


def collect_logits(model, images, masks, unlabelled: str = "ignore", max_pixels: int = 300_000, seed: int = 0):
    """(logits (P, K + 1) float32, targets (P,) int64) of up to `max_pixels` labelled pixels drawn
    evenly (seeded) from the images. `unlabelled`: "ignore" drops mask -1 pixels; "no_terrain" keeps
    them as the model's extra output (rendered occlusions)."""
    from semcov.perception.infer import image_tensor
    from semcov.perception.train import IGNORE, targets_for

    k = model.config.num_classes
    rng = np.random.default_rng(seed)
    per_image = max(1, max_pixels // max(len(images), 1))
    xs, ys = [], []
    model.eval()
    stride = model.stride
    with torch.inference_mode():
        for im, m in zip(images, masks):
            h, w = (im.shape[0] // stride) * stride, (im.shape[1] // stride) * stride
            if h == 0 or w == 0:
                raise SemcovError(f"calibrate: image {im.shape} is smaller than the network stride {stride}")
            logits = model(image_tensor(np.ascontiguousarray(im[:h, :w]))[None])[0]
            t = targets_for(np.asarray(m)[:h, :w], k, unlabelled).ravel()
            keep = np.flatnonzero(t != IGNORE)
            if keep.size == 0:
                continue
            pick = rng.choice(keep, min(per_image, keep.size), replace=False)
            xs.append(logits.reshape(k + 1, -1)[:, torch.from_numpy(pick)].T.float())
            ys.append(torch.from_numpy(t[pick]))
    if not xs:
        raise SemcovError("calibrate: no labelled pixels in the calibration images")
    return torch.cat(xs), torch.cat(ys)


def calibration_error(logits: torch.Tensor, targets: torch.Tensor, temperature: float = 1.0) -> float:
    """ECE of the top softmax probability of `logits / temperature` against `targets`."""
    p = torch.softmax(logits / temperature, dim=1)
    conf, pred = p.max(1)
    return expected_calibration_error((pred == targets).numpy(), conf.numpy())


def fit_temperature(logits: torch.Tensor, targets: torch.Tensor) -> float:
    """The T in `T_RANGE` minimising the mean negative log-likelihood of softmax(logits / T)."""
    from scipy.optimize import minimize_scalar
    from torch.nn import functional as F

    def nll(log_t: float) -> float:
        return float(F.cross_entropy(logits / math.exp(log_t), targets))

    res = minimize_scalar(nll, bounds=(math.log(T_RANGE[0]), math.log(T_RANGE[1])), method="bounded",
                          options={"xatol": 1e-3})
    return float(math.exp(res.x))


def calibrate(model, images, masks, unlabelled: str = "ignore", max_pixels: int = 300_000, seed: int = 0) -> dict:
    """Fit and set `model.temperature` on held-out (images, masks); returns {temperature, ece_before,
    ece_after, nll_before, nll_after, pixels} (ECE of the same pixels the fit used)."""
    from torch.nn import functional as F

    logits, targets = collect_logits(model, images, masks, unlabelled, max_pixels, seed)
    t = fit_temperature(logits, targets)
    out = {"temperature": t, "pixels": int(len(targets)),
           "ece_before": calibration_error(logits, targets, 1.0), "ece_after": calibration_error(logits, targets, t),
           "nll_before": float(F.cross_entropy(logits, targets)), "nll_after": float(F.cross_entropy(logits / t, targets))}
    model.temperature.fill_(t)
    return out
