"""The controller registry: one place that knows every controller by name."""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest

from codegen.controller import FixedPointController
from codegen.source import default_rules_file
from fuzzy.crisp import CrispController
from fuzzy.fuzzycontroller import FuzzyController
from fuzzy.linear import LinearController
from fuzzytrack.cli import main
from fuzzytrack.robot import controllers as reg
from fuzzytrack.robot.controllers import (
    CONTROLLER_NAMES,
    controller_spec,
    make_controller,
    register_controller,
)


def test_builtin_names_and_classes() -> None:
    """crisp, fuzzy, fuzzy-fixed (codegen), fuzzy-skfuzzy and the baselines come from the one registry."""
    assert CONTROLLER_NAMES == (
        "crisp",
        "fuzzy",
        "fuzzy-fixed",
        "fuzzy-skfuzzy",
        "crisp-tuned",
        "linear",
        "linear-fixed",
    )
    classes = {
        "crisp": CrispController,
        "fuzzy": FuzzyController,
        "fuzzy-fixed": FixedPointController,
        "fuzzy-skfuzzy": FuzzyController,
        "crisp-tuned": CrispController,
        "linear": LinearController,
        "linear-fixed": FixedPointController,
    }
    for name in CONTROLLER_NAMES:
        ctl = make_controller(name)
        assert isinstance(ctl, classes[name]) and ctl.name == name


def test_unknown_name_lists_every_registered_one() -> None:
    with pytest.raises(
        ValueError,
        match="unknown controller 'pid'; expected one of crisp, fuzzy, fuzzy-fixed, fuzzy-skfuzzy, "
        "crisp-tuned, linear, linear-fixed",
    ):
        make_controller("pid")


def test_rules_reach_only_controllers_built_from_rules(tmp_path: Path) -> None:
    """A rule file goes to fuzzy and fuzzy-fixed; crisp ignores it (compare passes one to all)."""
    rules = tmp_path / "copy.fis"
    shutil.copyfile(default_rules_file(), rules)
    assert not controller_spec("crisp").uses_rules
    assert isinstance(make_controller("crisp", rules=rules), CrispController)
    fixed = make_controller("fuzzy-fixed", rules=rules)
    assert isinstance(fixed, FixedPointController)
    assert fixed.decide(40.0, 60.0, True) == FixedPointController.from_rules(rules).decide(40.0, 60.0, True)
    fuzzy = make_controller("fuzzy", rules=rules)
    assert isinstance(fuzzy, FuzzyController) and Path(str(fuzzy.system.source)).name == "copy.fis"


@pytest.fixture
def scratch_registry() -> Iterator[None]:
    saved = dict(reg._REGISTRY)
    yield
    reg._REGISTRY.clear()
    reg._REGISTRY.update(saved)


@pytest.mark.usefixtures("scratch_registry")
def test_a_later_controller_registers_in_one_place() -> None:
    """Registered once, a controller is known by name to make_controller and the name list."""
    register_controller("crisp-copy", lambda rules: CrispController(), uses_rules=False, summary="test")
    assert reg.controller_names()[-1] == "crisp-copy"
    assert isinstance(make_controller("crisp-copy"), CrispController)
    with pytest.raises(ValueError, match="already registered"):
        register_controller("crisp", lambda rules: CrispController(), uses_rules=False, summary="again")


def test_cli_decide_knows_fuzzy_fixed(capsys: pytest.CaptureFixture[str]) -> None:
    """The CLI's --controller choices come from the registry, fuzzy-fixed included."""
    assert main(["decide", "--controller", "fuzzy-fixed", "--x-offset", "40", "--box-size", "60"]) == 0
    out = json.loads(capsys.readouterr().out)
    expected = FixedPointController.from_rules().decide(40.0, 60.0, True)
    assert (out["controller"], out["left_rate"], out["right_rate"]) == (
        "fuzzy-fixed",
        expected.left_rate,
        expected.right_rate,
    )
    assert main(["decide", "--controller", "crisp", "--rules", "x.fis"]) == 2  # usage (README, Reliability)
    assert "--rules applies only to controllers built from rules" in capsys.readouterr().err


def test_track_mode_follows_the_kind_not_the_name() -> None:
    """Letters send the paper's bytes, rates (fuzzy and fuzzy-fixed alike) rate frames."""
    from fuzzytrack.robot.track import default_mode

    # Letters go in CRC'd command frames unless the paper's bare bytes are asked for.
    assert default_mode(make_controller("crisp").kind, on_chip=False) == "command"
    assert default_mode(make_controller("crisp").kind, on_chip=False, legacy=True) == "legacy"
    for name in ("fuzzy", "fuzzy-fixed"):
        assert default_mode(make_controller(name).kind, on_chip=False) == "rates"
    assert default_mode(make_controller("crisp").kind, on_chip=True) == "on-chip"
