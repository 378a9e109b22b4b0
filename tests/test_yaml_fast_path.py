"""safe_yaml's fast path (`_plain_document`) gives exactly what the full strict loader gives:
the same value for every document it accepts, and for everything else the full loader's own
answer (value or message). The reference is `strict_yaml` (node tree, alias count, construction)."""

from pathlib import Path

import pytest
import yaml
from hypothesis import given, settings, strategies as st

from semcov.config.loading import DEFAULT_LIMITS, Limits, _NotPlain, _plain_document, _strict_loader, safe_yaml, strict_yaml
from semcov.core.errors import SemcovError

ROOT = Path(__file__).resolve().parents[1]


def _outcome(fn, text, limits=DEFAULT_LIMITS):
    try:
        return ("value", fn(text, "doc", limits))
    except SemcovError as e:
        return ("error", str(e))


def _fast(text, limits=DEFAULT_LIMITS):
    loader = _strict_loader(limits)(text)
    try:
        return _plain_document(loader, limits)
    finally:
        loader.dispose()


def _same(a, b):
    """Equal values of the same types all the way down (True is not 1 here, 1.0 is not 1)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(_same(a[k], b[k]) for k in a) and all(type(x) is type(y) for x, y in zip(a, b))
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b or (a != a and b != b)  # nan


@pytest.mark.parametrize("path", sorted((ROOT / "worlds").glob("*.yaml")), ids=lambda p: p.name)
def test_every_shipped_world_takes_the_fast_path_with_the_same_value(path):
    text = path.read_text()
    assert _same(_fast(text), strict_yaml(text, "doc"))


CASES = [
    "", "---\n", "~", "a: 1", "a: [1, 2, {b: c}]\n", "x: 0x1F\ny: 0o17\nz: 1_000\nw: 1:20\n", "f: [.inf, -.Inf, .nan, 1e3, 2.5]",
    "b: [yes, No, on, OFF, true, False]", "n: [~, null, Null, '']", "d: 2024-01-01", "s: '!notatag'",
    "k: !!str 12", "k: !!binary aGk=", "k: !!python/object:os.system x", "a: &x 1\nb: *x", "base: &b {x: 1}\nc: {<<: *b, y: 2}",
    "a: 1\na: 2", "1: a\n1.0: b", "1: a\ntrue: b", "? [1, 2]\n: v", "a: 1\n---\nb: 2", "a: [1, 2", "a: b: c",
    "i: 123456789012345678901234567890", "i: " + "9" * 50, "i: 9223372036854775807", "i: -9223372036854775809",
    "%TAG ! tag:example.com,2000:\n---\na: !foo 1", "%YAML 1.1\n---\na: 1", "'quoted key': \"v\"\n", "- - - 1\n  - 2\n- 3",
]


@pytest.mark.parametrize("text", CASES)
def test_fast_and_full_agree_on_values_and_messages(text):
    fast, full = _outcome(safe_yaml, text), _outcome(strict_yaml, text)
    assert fast[0] == full[0] and (_same(fast[1], full[1]) if fast[0] == "value" else fast[1] == full[1]), (fast, full)


def test_plain_documents_are_decided_by_the_fast_path_and_the_rest_are_not():
    assert _fast("a: [1, 2.5, yes, ~, x]") == {"a": [1, 2.5, True, None, "x"]}
    for text in ("a: &x 1\nb: *x", "k: !!str 12", "a: 1\na: 2", "? [1]\n: v", "c: {<<: {x: 1}}", "a: 1\n---\nb: 2",
                 "i: " + "9" * 50):
        with pytest.raises(_NotPlain):
            _fast(text)


def test_limits_just_inside_and_just_outside():
    deep_ok = "[" * 4 + "]" * 4
    deep_bad = "[" * 5 + "]" * 5
    lim = Limits(yaml_depth=4)
    assert _fast(deep_ok, lim) == [[[[]]]]
    with pytest.raises(_NotPlain):
        _fast(deep_bad, lim)
    assert safe_yaml(deep_ok, "doc", lim) == [[[[]]]]
    with pytest.raises(SemcovError, match="nesting deeper than 4 levels"):
        safe_yaml(deep_bad, "doc", lim)
    nodes = Limits(yaml_nodes=4)  # [1, 2, 3]: one sequence and three scalars
    assert safe_yaml("[1, 2, 3]", "doc", nodes) == [1, 2, 3]
    with pytest.raises(SemcovError, match="more than 4 values"):
        safe_yaml("[1, 2, 3, 4]", "doc", nodes)


_leaf = st.one_of(st.none(), st.booleans(), st.integers(-2**70, 2**70), st.floats(allow_nan=False),
                  st.text(max_size=12))
_data = st.recursive(_leaf, lambda inner: st.one_of(st.lists(inner, max_size=4),
                                                     st.dictionaries(st.text(max_size=6) | st.integers(-5, 5), inner, max_size=4)),
                     max_leaves=25)


@settings(max_examples=150, deadline=None)
@given(_data, st.booleans())
def test_random_documents_agree(data, flow):
    text = yaml.safe_dump(data, default_flow_style=flow, allow_unicode=True)
    fast, full = _outcome(safe_yaml, text), _outcome(strict_yaml, text)
    assert fast[0] == full[0] and (_same(fast[1], full[1]) if fast[0] == "value" else fast[1] == full[1]), (text, fast, full)
