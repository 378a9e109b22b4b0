"""Map sources of a world file (`map:`), exactly one per world (pydantic, strict).

    map:
      inline: [[6, 6, 0], [6, 1, 0]]       # class ids, one list per row (row 0 = north)
      npy: maps/area.npy                   # a 2-D integer array of class ids
      mask: {path: labels.png, rows: 20, cols: 20}   # a label image aggregated into rows x cols
      scene: {rows: 20, cols: 20, seed: 3} # a seeded synthetic scene (semcov.maps.scenes)
      movingai: {path: maps/den009d.map, classes: {T: tree}}   # a MovingAI .map (semcov.maps.movingai)
      image:                               # an aerial image and a segmenter (semcov.perception)
        path: assets/block_aerial.png   # RGB aerial image (relative to the world file); a PNG/TIFF
                                        # alpha channel marks the survey: transparent = no data
        rows: 20                        # grid size chosen by the operator
        cols: 20
        segmenter: unet                 # unet (shipped weights) | mask | yolo
        weights: null                   # unet / yolo weights file (unet default: shipped)
        mask: null                      # segmenter "mask": precomputed label PNG (255 = unlabelled)
        truth: assets/block_truth.png   # optional truth label PNG: report cell-level agreement
        device: cpu                     # cpu | cuda | auto
        gsd_m: null                     # unet: image metres/pixel; resampled to the model's 0.25;
                                        # gsd_m x pixels / cells must give cell_size_m (5 %)
        min_confidence: null            # unet: softmax probability below which a pixel is unknown
                                        # (null: semcov.perception.source.WORLD_DEFAULT_MIN_CONFIDENCE = 0.6)
        views: null                     # unet: test-time views averaged, 1 | 2 | 4 (null: infer.DEFAULT_VIEWS)
        class_map: null                 # yolo: {model class index: taxonomy class id}

Paths are relative to the world file. Reading these sources is `semcov.maps.sources`' job except for
`image`, which needs a segmenter: the pipeline resolves it (`semcov.pipeline.load_world`).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from semcov.config.validation import Float, Int, Seed


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class MaskSource(_Strict):
    """`map.mask`: a label image (class id per pixel, 255 unlabelled) aggregated into rows x cols."""

    path: str = Field(min_length=1, max_length=4096)
    rows: Int = Field(gt=0)
    cols: Int = Field(gt=0)


class SceneSource(_Strict):
    """`map.scene`: a seeded synthetic scene (`semcov.maps.scenes`); seed None takes the world's seed."""

    rows: Int = Field(ge=2)
    cols: Int = Field(ge=2)
    seed: Seed | None = None
    pixels_per_cell: Int = Field(default=8, ge=1)
    params: dict[str, Any] = Field(default_factory=dict)  # semcov.maps.scenes.SceneParams, validated there


class ImageSource(_Strict):
    """`map.image`: an aerial image segmented into a rows x cols grid (see the module docstring)."""

    path: str = Field(min_length=1, max_length=4096)
    rows: Int = Field(gt=0)
    cols: Int = Field(gt=0)
    segmenter: Literal["unet", "mask", "yolo"] = "unet"
    weights: str | None = Field(default=None, min_length=1, max_length=4096)
    mask: str | None = Field(default=None, min_length=1, max_length=4096)
    truth: str | None = Field(default=None, min_length=1, max_length=4096)
    device: str = Field(default="cpu", pattern=r"^(cpu|auto|cuda(:[0-9]{1,2})?)$")
    gsd_m: Float | None = Field(default=None, gt=0, le=1000)
    min_confidence: Float | None = Field(default=None, ge=0, le=1)
    views: Literal[1, 2, 4] | None = None
    class_map: dict[Int, Int] | None = None

    @field_validator("views", mode="before")
    @classmethod
    def _views_not_bool(cls, value: Any) -> Any:
        if isinstance(value, bool):
            raise ValueError("expected 1, 2 or 4 views, not a boolean")
        return value

    @model_validator(mode="after")
    def _options_fit_segmenter(self) -> "ImageSource":
        if self.segmenter == "mask" and self.mask is None:
            raise ValueError("segmenter 'mask' needs mask: a precomputed label image")
        if self.segmenter != "mask" and self.mask is not None:
            raise ValueError(f"mask is only used with segmenter 'mask', not {self.segmenter!r}")
        if self.segmenter == "yolo" and self.weights is None:
            raise ValueError("segmenter 'yolo' needs weights: a YOLO segmentation .pt file")
        if self.class_map is not None and self.segmenter != "yolo":
            raise ValueError("class_map is only used with segmenter 'yolo'")
        if self.gsd_m is not None and self.segmenter != "unet":
            raise ValueError("gsd_m is only used with segmenter 'unet'")
        if self.min_confidence is not None and self.segmenter != "unet":
            raise ValueError("min_confidence is only used with segmenter 'unet'")
        if self.views is not None and self.segmenter != "unet":
            raise ValueError("views is only used with segmenter 'unet'")
        return self


class MovingAISource(_Strict):
    """`map.movingai` of a world file: the `.map` file (relative to the world file) and symbol
    overrides (symbol -> class id, class name or "unknown"), applied over
    `semcov.maps.movingai.DEFAULT_SYMBOLS`."""

    path: str = Field(min_length=1, max_length=4096)
    classes: dict[str, Int | str] = Field(default_factory=dict)


class MapSpec(_Strict):
    """`map:`: exactly one source."""

    inline: list[list[Int]] | None = None
    npy: str | None = Field(default=None, min_length=1, max_length=4096)
    mask: MaskSource | None = None
    scene: SceneSource | None = None
    image: ImageSource | None = None
    movingai: MovingAISource | None = None  # MovingAI .map file (semcov.maps.movingai)

    @model_validator(mode="after")
    def _exactly_one(self) -> "MapSpec":
        given = [k for k in ("inline", "npy", "mask", "scene", "image", "movingai") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"expected exactly one of inline, npy, mask, scene, image, movingai; got {given or 'none'}")
        return self


