"""A compact U-Net for aerial semantic segmentation, and loading / saving of its weights.

The network takes an RGB image (N, 3, H, W) scaled to [0, 1] and returns per-pixel logits
(N, K + 1, H, W): the K terrain classes plus one "no terrain" output (occlusion / background) that
becomes unlabelled (-1) at inference. A stride-4 stem reduces the resolution before the encoder and the
logits are upsampled back (bilinear) at the end, which keeps a 1920 x 1080 frame within a couple of seconds on
a small CPU. H and W must be multiples of `UNet.stride` (inference pads to it).
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import torch
from torch import nn
from torch.nn import functional as F

from semcov.core.errors import SemcovError

WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
DEFAULT_WEIGHTS = WEIGHTS_DIR / "unet_semcov.pt"


@dataclass(frozen=True)
class UNetConfig:
    """Architecture hyper-parameters; stored with the weights."""

    num_classes: int = 10  # terrain classes; the network has one more output ("no terrain")
    widths: tuple[int, ...] = (32, 48, 64, 96)  # channels at 1/4, 1/8, 1/16, 1/32 of the input size


class _Block(nn.Module):
    """Two 3x3 convolutions with batch norm and ReLU."""

    def __init__(self, c_in: int, c_out: int) -> None:
        super().__init__()
        self.body = nn.Sequential(
            nn.Conv2d(c_in, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
            nn.Conv2d(c_out, c_out, 3, padding=1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True),
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.body(x)


class UNet(nn.Module):
    """Encoder-decoder with skip connections; see the module docstring for shapes."""

    def __init__(self, config: UNetConfig = UNetConfig()) -> None:
        super().__init__()
        self.config = config
        w = config.widths
        self.stem = nn.Sequential(
            nn.Conv2d(3, 16, 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(16), nn.ReLU(inplace=True),
            nn.Conv2d(16, w[0], 3, stride=2, padding=1, bias=False), nn.BatchNorm2d(w[0]), nn.ReLU(inplace=True),
        )
        self.enc = nn.ModuleList([_Block(w[0], w[0])] + [_Block(w[i - 1], w[i]) for i in range(1, len(w))])
        self.up = nn.ModuleList([nn.ConvTranspose2d(w[i], w[i - 1], 2, stride=2) for i in range(len(w) - 1, 0, -1)])
        self.dec = nn.ModuleList([_Block(2 * w[i - 1], w[i - 1]) for i in range(len(w) - 1, 0, -1)])
        self.head = nn.Conv2d(w[0], config.num_classes + 1, 1)
        # softmax temperature for confidences (`semcov.perception.calibrate`); 1 until calibrated.
        # forward() returns raw logits: argmax and training ignore it.
        self.register_buffer("temperature", torch.ones(()))

    @property
    def stride(self) -> int:
        """Input sizes must be multiples of this."""
        return 2 ** (len(self.config.widths) + 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        skips = []
        y = self.stem(x)
        for i, block in enumerate(self.enc):
            y = block(y if i == 0 else F.max_pool2d(y, 2))
            skips.append(y)
        for up, block, skip in zip(self.up, self.dec, reversed(skips[:-1])):
            y = block(torch.cat([up(y), skip], dim=1))
        return F.interpolate(self.head(y), scale_factor=4, mode="bilinear", align_corners=False)


def save_weights(model: UNet, path: Path, provenance: dict | None = None) -> None:
    """Write the state dict in float16 (half the size; the temperature in float32) with its config;
    provenance goes beside it as JSON."""
    state = {k: (v.half() if v.is_floating_point() and k != "temperature" else v) for k, v in model.state_dict().items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"config": asdict(model.config), "state": state}, path)
    if provenance is not None:
        path.with_suffix(".json").write_text(json.dumps(provenance, indent=1) + "\n")


def load_weights(path: str | Path | None = None, device: str | torch.device = "cpu") -> UNet:
    """Load a UNet from `path` (default: the shipped weights) in eval mode on `device`."""
    path = Path(path) if path is not None else DEFAULT_WEIGHTS
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except FileNotFoundError:
        raise SemcovError(f"segmenter.weights: weights file {path} not found") from None
    except Exception as e:  # a corrupt or foreign file
        raise SemcovError(f"segmenter.weights: cannot read {path} as semcov U-Net weights ({type(e).__name__})") from None
    if not isinstance(blob, dict) or "config" not in blob or "state" not in blob:
        raise SemcovError(f"segmenter.weights: {path} is not a semcov U-Net weights file (expected config + state)")
    cfg = blob["config"]
    model = UNet(UNetConfig(num_classes=int(cfg["num_classes"]), widths=tuple(cfg["widths"])))
    state = {k: v.float() if v.is_floating_point() else v for k, v in blob["state"].items()}
    state.setdefault("temperature", torch.ones(()))  # weights saved before calibration existed
    model.load_state_dict(state)
    return model.to(device).eval()
