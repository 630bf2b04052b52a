import argparse
import subprocess
import sys

import pytest

from egoloc_jax.cli import build_parser, subcommand_modules


def subcommand_names() -> list[str]:
    parser = build_parser()
    actions = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return sorted(actions[0].choices)


def test_every_subcommand_module_registers_itself() -> None:
    assert len(subcommand_names()) == len(subcommand_modules())
    assert "demo" in subcommand_names()


@pytest.mark.parametrize("name", subcommand_names())
def test_every_subcommand_has_help(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args([name, "--help"])
    assert exc.value.code == 0
    assert name in capsys.readouterr().out


def test_entry_point_runs_as_module() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "egoloc_jax", "--help"], capture_output=True, text=True, check=True
    )
    assert "COMMAND" in out.stdout
