"""The public LS-MCPP benchmark's instance reader (`semcov.bench.lsmcpp_public.load_mcpp`) on
hand-written files in the public format, and its refusals. (The public code itself is not run
here: it lives outside the project, in its own virtual environment.)"""

import argparse
from pathlib import Path

import pytest

from semcov.bench import lsmcpp_public
from semcov.core.errors import SemcovError

MAP = """type octile
height 4
width 5
map
..@..
..@..
@@@..
.....
"""


def _repo(tmp_path: Path, root: str, map_text: str = MAP) -> Path:
    (tmp_path / "data" / "gridmaps").mkdir(parents=True)
    (tmp_path / "data" / "instances").mkdir(parents=True)
    (tmp_path / "data" / "gridmaps" / "tiny.map").write_text(map_text)
    inst = tmp_path / "data" / "instances" / "tiny.mcpp"
    inst.write_text(f"map: tiny\nroot: {root}\nweighted: False\nincomplete: False\n")
    return inst


def test_roots_as_column_row_pairs_and_the_unreached_component_left_out(tmp_path):
    inst = lsmcpp_public.load_mcpp(tmp_path, _repo(tmp_path, "[[4, 3], [3, 0]]"))
    assert [r.start for r in inst.team] == [(3, 4), (0, 3)]  # [x, y] = [column, row]
    road = inst.grid.classes == 6
    # the 2 x 2 block at the top left is walled off by '@' from both roots: left out (-1)
    assert not road[:2, :2].any() and (inst.grid.classes[:2, :2] == -1).all()
    assert road[3].all() and road[:2, 3:].all() and not road[2, :3].any()
    assert int(road.sum()) == 5 + 2 * 2 + 2
    assert inst.name == "tiny" and inst.weighted is False


def test_roots_as_vertex_indices(tmp_path):
    # vertex index x * height + y: 4 * 4 + 3 = 19 is column 4, row 3
    inst = lsmcpp_public.load_mcpp(tmp_path, _repo(tmp_path, "[19, 0]"))
    assert [r.start for r in inst.team] == [(3, 4), (0, 0)]
    assert (inst.grid.classes[:2, :2] == 6).all()  # reached from (0, 0) now


@pytest.mark.parametrize("root, match", [("[[2, 0]]", "not a free cell"), ("[[9, 9]]", "not a free cell"),
                                         ("[]", "at least one root")])
def test_bad_roots_are_refused(tmp_path, root, match):
    with pytest.raises(SemcovError, match=match):
        lsmcpp_public.load_mcpp(tmp_path, _repo(tmp_path, root))


def test_a_truncated_map_is_refused(tmp_path):
    with pytest.raises(SemcovError, match="expected 'type', 'height H'"):
        lsmcpp_public.load_mcpp(tmp_path, _repo(tmp_path, "[[0, 0]]", "type octile\nheight x\n"))


def test_missing_repository_or_python_is_refused(tmp_path):
    args = argparse.Namespace(repo=tmp_path, python=tmp_path / "python", instances="tiny", iterations=10, seed=0,
                              timeout=10.0, out=None)
    with pytest.raises(SemcovError, match="--repo"):
        lsmcpp_public.main(args)
    _repo(tmp_path, "[[0, 0]]")
    with pytest.raises(SemcovError, match="--python"):
        lsmcpp_public.main(args)


def test_the_driver_is_outside_the_package_and_imports_none_of_it():
    import semcov

    assert lsmcpp_public.DRIVER.is_file()
    assert Path(semcov.__file__).parent not in lsmcpp_public.DRIVER.parents
    imports = [ln.strip() for ln in lsmcpp_public.DRIVER.read_text().splitlines() if ln.strip().startswith(("import ", "from "))]
    assert imports and not any("semcov" in ln for ln in imports)
