"""`python -m tools.bench NAME...` picks suites by name and refuses names it does not know."""

from __future__ import annotations

import pytest

from tools.bench import Result
from tools.bench import __main__ as bench


def test_an_unknown_suite_is_refused_naming_the_known_ones(
    capsys: pytest.CaptureFixture[str],
) -> None:
    assert bench.main(["cycle", "warp"]) == 2
    err = capsys.readouterr().err
    assert "warp" in err and "cycle" in err and "unixcan" in err


def test_only_the_named_suite_runs_and_a_missed_goal_fails(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    ran: list[str] = []

    class Suite:
        def __init__(self, name: str, ok: bool) -> None:
            self.name, self.ok = name, ok

        def run(self) -> list[Result]:
            ran.append(self.name)
            return [Result(f"{self.name} figure", 1.0, "x", ">= 2 x", ok=self.ok)]

    suites = {"tools.bench.sim": Suite("sim", False), "tools.bench.rpc": Suite("rpc", True)}
    monkeypatch.setattr(bench.importlib, "import_module", suites.__getitem__)
    assert bench.main(["rpc"]) == 0
    assert bench.main(["sim"]) == 1
    assert ran == ["rpc", "sim"]
    assert "MISSED" in capsys.readouterr().out
