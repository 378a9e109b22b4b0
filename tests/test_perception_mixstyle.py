"""MixStyle in training: the mixed features keep each sample's normalised content and take channel
statistics on the segment between two samples' (one weight for mean and spread), a batch of one look
is left as it is, and the hooks act only while training and are gone afterwards."""

import numpy as np
import pytest
import torch

from semcov.perception.__main__ import main as perception_main
from semcov.perception.model import UNetConfig
from semcov.perception.train import TrainConfig, mix_styles, train_model


def _two_looks(seed: int = 0) -> torch.Tensor:
    """A batch of 2 samples, 3 channels, whose channel means and spreads differ widely."""
    g = torch.Generator().manual_seed(seed)
    x = torch.randn(2, 3, 16, 16, generator=g)
    return x * torch.tensor([1.0, 4.0]).view(2, 1, 1, 1) + torch.tensor([-3.0, 5.0]).view(2, 1, 1, 1)


def test_mixed_statistics_lie_between_the_two_samples_with_one_weight():
    x = _two_looks()
    for draw in range(20):
        out = mix_styles(x, np.random.default_rng(draw))
        mu, sd = x.mean(dim=(2, 3)), x.std(dim=(2, 3), correction=0)
        out_mu, out_sd = out.mean(dim=(2, 3)), out.std(dim=(2, 3), correction=0)
        for i in range(2):
            j = 1 - i
            # each sample mixes with itself (weight 1 either way) or with the other one
            w_mu = (out_mu[i] - mu[j]) / (mu[i] - mu[j])
            w_sd = (out_sd[i] - sd[j]) / (sd[i] - sd[j])
            assert torch.all((w_mu > -1e-4) & (w_mu < 1 + 1e-4))
            assert torch.allclose(w_mu, w_sd, atol=1e-3)  # one weight for the mean and the spread
            assert torch.allclose(w_mu, w_mu[0].expand(3), atol=1e-3)  # and for every channel
            for c in range(3):  # the content: an increasing affine map of the sample's own features
                r = np.corrcoef(x[i, c].ravel().numpy(), out[i, c].ravel().numpy())[0, 1]
                assert r > 0.9999


def test_a_batch_of_one_look_is_left_as_it_is():
    x = _two_looks()[:1].repeat(4, 1, 1, 1)
    out = mix_styles(x, np.random.default_rng(0))
    assert torch.allclose(out, x, atol=1e-4)


def test_a_mixed_batch_differs_and_gradients_flow():
    x = _two_looks().requires_grad_(True)
    outs = [mix_styles(x, np.random.default_rng(d)) for d in range(20)]
    assert any(not torch.allclose(o, x, atol=1e-2) for o in outs)  # Beta(0.1, 0.1) draws mix in some
    outs[0].sum().backward()
    assert x.grad is not None and torch.isfinite(x.grad).all()


def test_training_with_mixstyle_leaves_no_hooks_and_changes_the_run():
    from semcov.perception.data import render_set

    images, masks = render_set(range(7300, 7302), 64)
    small = UNetConfig(widths=(8, 8, 8, 8))
    cfg = TrainConfig(steps=4, batch=4, crop=64, seed=1, threads=1)
    torch.manual_seed(0)
    _, plain, _ = train_model(images, masks, cfg, small)
    torch.manual_seed(0)
    model, mixed, _ = train_model(images, masks, TrainConfig(**{**cfg.__dict__, "mixstyle": 1.0}), small)
    assert plain[0] != pytest.approx(mixed[0], rel=1e-6)  # the first batch's features were mixed
    assert not model.training
    for module in (model.stem, model.enc[0], model.enc[1]):
        assert not module._forward_hooks
    x = torch.rand(1, 3, 64, 64)
    with torch.no_grad():
        assert torch.equal(model(x), model(x))  # in eval mode nothing is drawn


@pytest.mark.parametrize("bad", ["-0.1", "1.5", "often"])
def test_mixstyle_probability_outside_0_1_is_refused(bad, capsys, tmp_path):
    with pytest.raises(SystemExit) as e:
        perception_main(["train", "--mixstyle", bad, "--out", str(tmp_path / "w.pt")])
    assert e.value.code == 2
    assert "probability" in capsys.readouterr().err
