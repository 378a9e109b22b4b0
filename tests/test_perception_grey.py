"""Grey images are refused by the U-Net segmenter, which was trained on colour: on grey copies of
colour renders it predicts far more forbidden ground enterable, so a grey map would be planned on
unsafely. The refusal names the file in world runs, `segment` and `evaluate --data`; the mask
segmenter, which does not look at the image, still takes a grey one."""

import cv2
import numpy as np
import pytest

from semcov.core.errors import SemcovError
from semcov.perception.__main__ import main as perception_main
from semcov.perception.evaluate import confusion, unsafe_admissions
from semcov.perception.infer import predict_mask
from semcov.perception.model import load_weights
from semcov.perception.segmenters import UNetSegmenter, is_grey, write_label_mask
from semcov.perception.styles import render_family
from semcov.pipeline import world_from_dict
from semcov.run import main as run_main


def _grey(image: np.ndarray) -> np.ndarray:
    return np.repeat(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)[:, :, None], 3, axis=2)


def test_grey_copies_of_colour_renders_are_read_unsafely():
    model = load_weights()
    colour_cm = grey_cm = None
    for seed in range(4_000_200, 4_000_204):
        image, mask = render_family(seed, 256, "organic", camera=True)
        c = confusion(mask, predict_mask(model, image))
        g = confusion(mask, predict_mask(model, _grey(image)))
        colour_cm = c if colour_cm is None else colour_cm + c
        grey_cm = g if grey_cm is None else grey_cm + g
    colour, grey = unsafe_admissions(colour_cm)["ground"], unsafe_admissions(grey_cm)["ground"]
    assert grey > 0.10 and grey > 2 * colour, (colour, grey)  # 27.7 % against 3.1 % with the shipped weights


def test_is_grey_only_when_all_three_channels_are_equal():
    image, _ = render_family(4_000_300, 64, "grid", camera=True)
    assert not is_grey(image) and is_grey(_grey(image))
    nearly = _grey(image)
    nearly[0, 0, 2] ^= 1  # one value of one channel differs: colour, however faint
    assert not is_grey(nearly)


@pytest.fixture()
def grey_files(tmp_path):
    image, mask = render_family(4_000_301, 96, "organic", camera=True)
    cv2.imwrite(str(tmp_path / "grey.png"), cv2.cvtColor(image, cv2.COLOR_RGB2GRAY))  # a single-channel file
    cv2.imwrite(str(tmp_path / "grey_mask.png"), np.where(mask < 0, 255, mask).astype(np.uint8))
    write_label_mask(tmp_path / "truth.png", np.full(mask.shape, 6))
    return tmp_path


def _world(segmenter: dict) -> dict:
    return {"name": "grey", "cell_size_m": 2.0, "map": {"image": {"path": "grey.png", "rows": 12, "cols": 12, **segmenter}},
            "robots": [{"name": "u", "platform": "uav", "start": [0, 0], "capabilities": "uav"}]}


def test_a_world_with_a_grey_image_is_refused_for_the_unet_and_kept_for_a_mask(grey_files, capsys):
    with pytest.raises(SemcovError, match=r"map.image.path .*grey.png: a grey image"):
        world_from_dict(_world({"segmenter": "unet"}), base_dir=grey_files)
    world = world_from_dict(_world({"segmenter": "mask", "mask": "truth.png"}), base_dir=grey_files)
    assert (world.grid.classes == 6).all()
    import yaml

    path = grey_files / "w.yaml"
    path.write_text(yaml.safe_dump(_world({"segmenter": "unet"})))
    assert run_main([str(path), "--out", str(grey_files / "out")]) == 2
    assert "a grey image" in capsys.readouterr().err
    assert not (grey_files / "out" / "plan.json").exists()


def test_segment_and_evaluate_refuse_a_grey_image_naming_it(grey_files, capsys):
    assert perception_main(["segment", str(grey_files / "grey.png"), str(grey_files / "o.png")]) == 2
    assert f"segment {grey_files / 'grey.png'}: a grey image" in capsys.readouterr().err
    assert not (grey_files / "o.png").exists()
    (grey_files / "truth.png").unlink()
    assert perception_main(["evaluate", "--data", str(grey_files)]) == 2
    assert f"evaluate --data {grey_files / 'grey.png'}: a grey image" in capsys.readouterr().err
    with pytest.raises(SemcovError, match="a grey image"):  # the API refuses too
        UNetSegmenter.from_model(load_weights()).segment(_grey(render_family(4_000_302, 64, "grid", camera=True)[0]))
