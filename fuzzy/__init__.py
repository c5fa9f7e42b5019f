"""Rule bases, membership functions, inference, the crisp baseline and the controllers.

``fuzzy`` imports nothing from ``vision``, ``codegen`` or ``fuzzytrack``: controllers take
the plain signals ``x_offset_px``, ``box_size_px`` and ``found``.

Rule files: ``load(path)`` (``.fis``/``.fcl``/``.fll`` by extension) gives a
:class:`FuzzySystem`; ``system.evaluate(**inputs)`` (numpy arrays, broadcast) gives a
dict of outputs, ``system.activations(**inputs)`` the rule strengths,
``save(system, path)`` writes, ``convert(system, fmt)`` adopts another format's
conventions, ``skfuzzy_bridge.to_skfuzzy(system)`` builds the scikit-fuzzy equivalent and
``from_skfuzzy(control_system)`` brings a scikit-fuzzy ``ControlSystem`` in.  The packaged
ball-following rule base is ``default_rules_path()``; :class:`FuzzyController` drives
the robot with it.  Modules: ``terms`` (membership functions), ``norms``, ``defuzz``,
``model`` (variables, terms of variables, rules, rule blocks), ``system``
(:class:`FuzzySystem`), ``engine`` (the compiled evaluation plan), ``io``/``io_fis``/``io_fcl``/``io_fll``,
``errors``, ``decision`` (Decision, command letters and their :class:`CommandRates`),
``controller`` (the protocol, its ``kind``, shared helpers), ``crisp``, ``fuzzycontroller``,
``version``, ``skfuzzy_bridge``, ``plotting`` (matplotlib Figures
of rule bases and the crisp map; imported on its own, so ``import fuzzy`` stays light).
"""

from fuzzy.controller import Controller, ControllerKind
from fuzzy.crisp import CrispController
from fuzzy.decision import COMMANDS, Command, CommandRates, Decision, DecisionArray
from fuzzy.defuzz import Defuzzifier
from fuzzy.errors import NoRuleFiredError, RuleFileError
from fuzzy.fuzzycontroller import FuzzyController
from fuzzy.io import Conversion, Reading, convert, default_rules_path, dumps, load, loads, read, save
from fuzzy.model import (
    Conclusion,
    Connective,
    InputVariable,
    OutputVariable,
    Proposition,
    Rule,
    RuleBlock,
)
from fuzzy.skfuzzy_import import from_skfuzzy
from fuzzy.system import FuzzySystem
from fuzzy.terms import Term

__all__ = [
    "COMMANDS",
    "Command",
    "CommandRates",
    "Conclusion",
    "Connective",
    "Controller",
    "ControllerKind",
    "Conversion",
    "CrispController",
    "Decision",
    "DecisionArray",
    "Defuzzifier",
    "FuzzyController",
    "FuzzySystem",
    "InputVariable",
    "NoRuleFiredError",
    "OutputVariable",
    "Proposition",
    "Reading",
    "Rule",
    "RuleBlock",
    "RuleFileError",
    "Term",
    "convert",
    "default_rules_path",
    "dumps",
    "from_skfuzzy",
    "load",
    "loads",
    "read",
    "save",
]
