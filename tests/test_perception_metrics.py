"""Pixel metrics: hand-computed cases and properties."""

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra.numpy import arrays

from semcov.core.errors import SemcovError
from semcov.perception.evaluate import confusion, format_metrics, metrics_from_confusion, segmentation_metrics


def test_hand_computed_case():
    truth = np.array([[0, 0, 1, 1], [6, 6, 6, -1]])
    pred = np.array([[0, 1, 1, 1], [6, -1, 6, 3]])
    m = segmentation_metrics(truth, pred)
    # labelled truth pixels: 7; correct: 0,1,1,6,6 -> 5; predicted labelled on them: 6 (one -1)
    assert m.pixels == 7
    assert m.precision == pytest.approx(5 / 6)
    assert m.recall == pytest.approx(5 / 7)
    assert m.micro_f1 == pytest.approx(2 * (5 / 6) * (5 / 7) / (5 / 6 + 5 / 7))
    assert m.iou["water"] == pytest.approx(1 / 2)  # tp 1, truth 2, pred 1
    assert m.iou["building_no_damage"] == pytest.approx(2 / 3)
    assert m.iou["clear_road"] == pytest.approx(2 / 3)
    assert np.isnan(m.iou["pool"])  # absent everywhere; the prediction on ignored truth is not counted
    assert "water" in m.weak_classes()
    assert "paper" in format_metrics(m)


def test_no_terrain_prediction_lowers_recall_only():
    truth = np.full((4, 4), 6)
    pred = truth.copy()
    pred[0] = -1
    m = segmentation_metrics(truth, pred)
    assert m.precision == 1.0 and m.recall == pytest.approx(0.75)


def test_shape_mismatch_is_an_error():
    with pytest.raises(SemcovError, match="differ in shape"):
        confusion(np.zeros((2, 2)), np.zeros((2, 3)))


@settings(max_examples=40, deadline=None)
@given(arrays(np.int16, (6, 7), elements=st.integers(-1, 9)), arrays(np.int16, (6, 7), elements=st.integers(-1, 9)))
def test_properties(truth, pred):
    perfect = segmentation_metrics(truth, truth)
    if (truth >= 0).any():
        assert perfect.micro_f1 == pytest.approx(1.0)
    m = segmentation_metrics(truth, pred)
    assert 0 <= m.precision <= 1 and 0 <= m.recall <= 1 and 0 <= m.micro_f1 <= 1
    cm = confusion(truth, pred)
    assert cm.sum() == (truth >= 0).sum()
    again = metrics_from_confusion(cm)
    assert (again.precision, again.recall, again.micro_f1) == (m.precision, m.recall, m.micro_f1)


def test_unsafe_admissions_per_profile():
    from semcov.perception.evaluate import confusion, unsafe_admissions

    truth = np.array([1, 1, 1, 1, 6, 6, 0, 0])  # ground may not enter 1 and 0
    pred = np.array([6, 1, -1, 7, 6, 6, 0, 8])  # two buildings and one water pixel predicted enterable
    u = unsafe_admissions(confusion(truth, pred))
    assert u["ground"] == pytest.approx(3 / 6)
    assert u["uav"] == 0.0  # uav may enter everything except trees; no tree in the truth
