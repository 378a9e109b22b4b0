"""The safety benchmark's command line (semcov.bench.safety): sensing settings and models are
parsed or refused naming the option; --no-shipped scores only the given models."""

import argparse

import pytest

from semcov.bench import safety
from semcov.core.errors import SemcovError


def test_settings_parse_and_refuse():
    assert safety._settings("perfect, 0.05/2,0/3") == [(0.0, 1), (0.05, 2), (0.0, 3)]
    assert safety._settings("1/1") == [(1.0, 1)]  # just inside: error 1, one confirmation
    for bad in ("0.05", "1.01/2", "0.05/0", "x/2"):  # just outside each limit
        with pytest.raises(SemcovError, match="--settings"):
            safety._settings(bad)


def test_models_with_and_without_the_shipped_weights(tmp_path):
    w = tmp_path / "m.pt"
    w.write_bytes(b"weights")
    both = safety._models([f"held={w}:grid"], ["grid", "rural"])
    assert [(label, styles) for label, _, styles in both] == [("shipped", ["grid", "rural"]), ("held", ["grid"])]
    only = safety._models([f"held={w}:grid"], ["grid"], shipped=False)
    assert [(label, path, styles) for label, path, styles in only] == [("held", w, ["grid"])]
    with pytest.raises(SemcovError, match="--model: no such weights"):
        safety._models([f"held={tmp_path / 'none.pt'}"], ["grid"])
    with pytest.raises(SemcovError, match="--model: expected"):
        safety._models(["held"], ["grid"])


def test_no_shipped_needs_a_model(tmp_path):
    p = argparse.ArgumentParser()
    safety.add_arguments(p)
    args = p.parse_args(["--styles", "grid", "--no-shipped", "--out", str(tmp_path / "o")])
    with pytest.raises(SemcovError, match="--no-shipped"):
        safety.main(args)
    assert not (tmp_path / "o").exists()  # nothing half-written
