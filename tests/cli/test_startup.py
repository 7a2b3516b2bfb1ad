"""The command line starts at once: ``--help`` of ``recoilctl`` and of every verb imports no
stage and no heavy library, and says what the parser built with the stages imported says."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from recoilctl.cli import choices, command_line as cli

ROOT = Path(__file__).resolve().parents[2]
COLUMNS = "100"

HEAVY = ("casadi", "control", "scipy.signal", "matplotlib", "recoilctl.ocp",
         "recoilctl.linearize", "recoilctl.design", "recoilctl.validate", "recoilctl.report",
         "recoilctl.benchmarks", "recoilctl.cli.commands", "recoilctl.base.executors")
"""Modules (with their submodules) that parsing a command line must not import."""

HELP_EVERY_VERB = """
import contextlib, io, json, sys
from recoilctl.cli import launch

helps = {}
for argv in [[]] + [[verb] for verb in sys.argv[1:]]:
    sys.argv = ["recoilctl", *argv, "--help"]
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.suppress(SystemExit):
        launch.main()
    helps[" ".join(argv)] = out.getvalue()
print(json.dumps({"help": helps, "modules": sorted(sys.modules)}))
"""
"""Every ``--help`` through the console script's entry, in one fresh interpreter."""


def verbs(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    """The verbs' own parsers, by name."""
    (action,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(action.choices)


@pytest.fixture(autouse=True)
def columns(monkeypatch):
    """argparse wraps help to the terminal's width: the same width here and in ``fresh``."""
    monkeypatch.setenv("COLUMNS", COLUMNS)


@pytest.fixture(scope="module")
def fresh() -> dict:
    """Every ``--help`` and the modules imported by then, in a fresh interpreter."""
    names = list(verbs(cli.build_parser()))
    done = subprocess.run([sys.executable, "-c", HELP_EVERY_VERB, *names], cwd=ROOT,
                          env=dict(os.environ, COLUMNS=COLUMNS), capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout)


def test_help_imports_no_stage_and_no_heavy_library(fresh):
    assert len(fresh["help"]) == len(verbs(cli.build_parser())) + 1
    assert all(text.startswith("usage: recoilctl") for text in fresh["help"].values())
    loaded = [m for m in fresh["modules"]
              if any(m == heavy or m.startswith(heavy + ".") for heavy in HEAVY)]
    assert loaded == []


def test_help_is_the_parsers_with_the_stages_imported(fresh):
    """With the registry imported (where a kind from outside the package would be registered),
    the parser reads the kinds from it: every verb's help is the same."""
    from recoilctl.design import registry

    parser = cli.build_parser()
    assert {"": parser.format_help()} | {name: sub.format_help() for name, sub in
                                          verbs(parser).items()} == fresh["help"]
    flat = " ".join(fresh["help"]["design"].split())
    assert "--method {" + ",".join(registry.names()) + "}" in flat


def test_the_written_out_words_are_their_sources():
    from recoilctl.benchmarks.verb import BENCHMARKS
    from recoilctl.design import registry
    from recoilctl.base.executors import EXECUTORS
    from recoilctl.job.pipeline import QUICK

    assert choices.KINDS == registry.names()
    assert choices.EXECUTORS == EXECUTORS
    assert choices.BENCHMARKS == BENCHMARKS
    assert choices.QUICK == str(QUICK)


def test_the_user_errors_are_the_stages_bad_input_errors():
    from recoilctl.design.codegen import CodegenError
    from recoilctl.design.controller import ControllerError
    from recoilctl.design.stability import UnstableError
    from recoilctl.design.analogy.tuning_error import TuningError
    from recoilctl.base.executors import ExecutorError
    from recoilctl.ocp.plants.params import ParameterError
    from recoilctl.ocp.recoil.pulse import RecoilError
    from recoilctl.ocp.plants.trim import TrimError
    from recoilctl.study import StudyError

    assert set(cli._user_errors()) == {StudyError, ParameterError, TrimError, ControllerError,
                                       RecoilError, UnstableError, TuningError, CodegenError,
                                       ExecutorError}


def test_every_verb_has_its_command_and_an_interrupt_stops_before_it():
    from recoilctl.cli import commands

    for name in verbs(cli.build_parser()):
        command = cli._command(name, lambda: False)
        assert callable(command)
        assert name in ("linearize", "simulate", "tune") or command is getattr(
            commands, f"cmd_{name}")
    with pytest.raises(KeyboardInterrupt):
        cli._command("run", lambda: True)
