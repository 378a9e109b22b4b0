"""The perception CLI is a thin layer: each subcommand's parsed options become its request
dataclass, with the same defaults, and the library function runs it."""

import dataclasses

import pytest

from semcov.perception.__main__ import COMMANDS, build_parser, main, request_of
from semcov.perception.imagefiles import RenderRequest, run_render

POSITIONAL = {"render": ["OUT"], "segment": ["IMG", "OUT"], "convert": ["rescuenet", "SRC", "OUT"]}


@pytest.mark.parametrize("cmd", sorted(COMMANDS))
def test_parser_defaults_are_the_request_defaults(cmd):
    args = build_parser().parse_args([cmd, *POSITIONAL.get(cmd, [])])
    req = request_of(args)
    make, _ = COMMANDS[cmd]
    assert type(req) is make
    for f in dataclasses.fields(make):
        if f.name == "argv" or f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            continue
        default = f.default if f.default is not dataclasses.MISSING else f.default_factory()  # type: ignore[misc]
        assert getattr(req, f.name) == default, f"{cmd} --{f.name}: parser and {make.__name__} disagree"
    assert {f.name for f in dataclasses.fields(make)} - {"argv"} == set(vars(args)) - {"cmd"}


def test_library_call_and_cli_write_the_same_files(tmp_path):
    assert run_render(RenderRequest(out=tmp_path / "lib", images=1, height=32, width=40, seed0=5)) == 0
    assert main(["render", str(tmp_path / "cli"), "--images", "1", "--height", "32", "--width", "40", "--seed0", "5"]) == 0
    for name in ("scene_5.png", "scene_5_mask.png"):
        assert (tmp_path / "lib" / name).read_bytes() == (tmp_path / "cli" / name).read_bytes()


def test_segment_refuses_unet_options_for_other_segmenters(tmp_path, capsys):
    run_render(RenderRequest(out=tmp_path, images=1, height=32, width=32, seed0=1))
    image = str(tmp_path / "scene_1.png")
    for flag, value in (("--gsd", "0.3"), ("--min-confidence", "0.5"), ("--views", "2")):
        assert main(["segment", image, str(tmp_path / "o.png"), "--segmenter", "yolo", flag, value]) == 2
        assert f"segment {flag}: only the unet segmenter" in capsys.readouterr().err
