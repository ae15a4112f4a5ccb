"""The CLI's entry point: every subcommand module must exist and register itself."""

import pytest

import simulator.cli.main as cli


def test_a_missing_subcommand_module_is_an_error_not_skipped(monkeypatch):
    monkeypatch.setattr(cli, "SUBCOMMANDS", [*cli.SUBCOMMANDS, "nosuchcommand"])
    with pytest.raises(ModuleNotFoundError, match=r"simulator\.cli\.cmd_nosuchcommand"):
        cli.build_parser()


def test_every_listed_subcommand_registers():
    sub = next(a for a in cli.build_parser()._actions if a.dest == "command")
    assert sorted(sub.choices) == sorted(cli.SUBCOMMANDS)
