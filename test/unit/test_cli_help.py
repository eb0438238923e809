"""`torque-control --help` and every subcommand's help read as whole sentences and carry an
example, and every example parses with its subcommand's own arguments."""

import argparse
import contextlib
import importlib
import io
import os
import shlex

import pytest
from torque_control_ros import cli

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
RUN = os.path.join(ROOT, "test", "fixtures", "pd_gravity.mcap")


def _help(*argv: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit) as stopped:
        cli.main([*argv, "--help"])
    assert stopped.value.code == 0
    return out.getvalue()


def test_the_top_level_help_is_whole_sentences_with_every_example():
    text = _help()
    description = text.split("\n\n")[1]
    assert description.startswith("`torque-control` ") and description.endswith(".")
    for name, (_, help_text, example) in cli.COMMANDS.items():
        assert f"  {example}\n" in text, name


@pytest.mark.parametrize("name", list(cli.COMMANDS))
def test_each_subcommand_has_a_sentence_and_an_example(name):
    _, help_text, example = cli.COMMANDS[name]
    assert help_text[0].isupper() and help_text.endswith("."), help_text
    text = _help(name)
    assert help_text in " ".join(text.split()) and f"example:\n  {example}" in text
    assert example.startswith(f"torque-control {name} ")


@pytest.mark.parametrize("name", list(cli.COMMANDS))
def test_each_example_parses(name, tmp_path, monkeypatch):
    module, _, example = cli.COMMANDS[name]
    monkeypatch.chdir(ROOT)  # the examples' relative paths (config/sim.yaml)
    parser = argparse.ArgumentParser(prog=f"torque-control {name}")
    importlib.import_module(module).add_arguments(parser)
    words = shlex.split(example)[2:]  # output directories go to a fresh one here
    argv = [RUN if a == "RUN.mcap" else str(tmp_path / a) if k and words[k - 1] == "--out"
            else a for k, a in enumerate(words)]
    assert parser.parse_args(argv) is not None
