"""``--config study.toml`` for simulate, compare and sweep: values, precedence, errors."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

import taskspace as ts
from taskspace.cli import main
from taskspace.cli._main import apply_config, build_parser


def _toml(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "study.toml"
    path.write_text(text, encoding="utf-8")
    return path


def _parse(argv: list[str]) -> argparse.Namespace:
    parser = build_parser()
    apply_config(parser, argv)
    return parser.parse_args(argv)


def test_simulate_from_a_config_and_the_command_line_wins(tmp_path: Path) -> None:
    cfg = _toml(
        tmp_path, 'duration = 0.02\n[simulate]\ntwo-link = true\nmapping = "dls"\nkp = 300\n'
    )
    out = tmp_path / "out"
    assert main(["simulate", "--config", str(cfg), "--out", str(out), "--quiet"]) == 0
    run = ts.Result.load(out / "simulate.npz").meta["run"]
    assert run["controller"]["args"]["mapping"]["class"].endswith("DampedLeastSquares")
    assert run["controller"]["args"]["pid"]["args"]["kp"]["array"] == 300.0
    assert run["duration"] == 0.02
    args = _parse(["simulate", "--config", str(cfg), "--kp", "100", "--duration=0.5", "--out", "o"])
    assert (args.kp, args.duration, args.mapping, args.two_link) == (100.0, 0.5, "dls", True)


def test_arm_source_on_the_command_line_replaces_the_files(tmp_path: Path) -> None:
    cfg = _toml(tmp_path, "two-link = true\n")
    args = _parse(["simulate", "--config", str(cfg), "--example", "ur5", "--out", "o"])
    assert args.example == "ur5" and not args.two_link
    urdf_cfg = _toml(tmp_path, 'urdf = "arms/mine.urdf"\n')
    args = _parse(["simulate", "--config", str(urdf_cfg), "--out", "o"])
    assert args.urdf == str(tmp_path / "arms" / "mine.urdf")  # relative to the file


def test_compare_and_sweep_tables(tmp_path: Path) -> None:
    cfg = _toml(
        tmp_path,
        '[compare]\nmappings = ["inverse", "transpose"]\nmotors = true\n'
        '[sweep]\nmapping = ["dls"]\nlink-error = [0, 0.02]\nseeds = 3\n',
    )
    args = _parse(["compare", "--config", str(cfg), "--out", "o"])
    assert args.mapping == ["inverse", "transpose"] and args.motors == "on"
    args = _parse(["sweep", "--config", str(cfg), "--out", "o"])
    assert args.mapping == ["dls"] and args.length_error == [0.0, 0.02] and args.seeds == 3


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("kpp = 3\n", "unknown key 'kpp'"),
        ('kp = "high"\n', "kp must be a number"),
        ("seed = 1.5\n", "seed must be an integer"),
        ('mapping = "magic"\n', "mapping must be one of"),
        ("motors = 1\n", "motors must be one of"),
        ("quiet = 1\n", "quiet must be true or false"),
        ("duration = [1, 2]\n", "takes one value"),
        ("duration = \n", "not valid TOML"),
    ],
)
def test_config_errors_are_usage_errors(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, message: str
) -> None:
    cfg = _toml(tmp_path, text)
    assert main(["simulate", "--config", str(cfg), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "o").exists()  # refused before anything ran


def test_missing_config(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["compare", "--config", str(tmp_path / "none.toml"), "--out", "o"]) == 2
    assert "no such file" in capsys.readouterr().err
