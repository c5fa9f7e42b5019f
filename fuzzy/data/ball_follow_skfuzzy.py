"""The hand-written ball-following rule base (``ball_follow_hand.fis``) in scikit-fuzzy's API.

This is how a scikit-fuzzy user writes a rule base: Antecedents and Consequents on
sampled universes, membership functions from ``skfuzzy``, ``Rule`` objects combined into
a ``ControlSystem``.  fuzzytrack reads it as ``ball_follow_skfuzzy.py:ball_follow``
(``fuzzy.load``, ``fuzzytrack rules convert``, ``codegen``, ``demo --rules``), which
runs this file and converts ``ball_follow`` with ``fuzzy.from_skfuzzy``.

The sets are those of the ``.fis`` (vertices on the 17x17 table's nodes); universes
are sampled every pixel so that every vertex is a sample, and the outputs at MATLAB's
101 points.  AND is the product, as in the ``.fis``.
"""

import numpy as np
import skfuzzy as fuzz
from skfuzzy import control as ctrl

x_offset = ctrl.Antecedent(np.linspace(-320, 320, 641), "x_offset_px")
box_size = ctrl.Antecedent(np.linspace(0, 480, 481), "box_size_px")
left = ctrl.Consequent(np.linspace(-1, 1, 101), "left_rate")
right = ctrl.Consequent(np.linspace(-1, 1, 101), "right_rate")

x_offset["far_left"] = fuzz.trapmf(x_offset.universe, [-480, -400, -320, -160])
x_offset["left"] = fuzz.trimf(x_offset.universe, [-320, -160, 0])
x_offset["centre"] = fuzz.trimf(x_offset.universe, [-160, 0, 160])
x_offset["right"] = fuzz.trimf(x_offset.universe, [0, 160, 320])
x_offset["far_right"] = fuzz.trapmf(x_offset.universe, [160, 320, 400, 480])

box_size["far"] = fuzz.trapmf(box_size.universe, [-64, -32, 0, 80])
box_size["approach"] = fuzz.trimf(box_size.universe, [0, 80, 144])
box_size["near"] = fuzz.trapmf(box_size.universe, [80, 144, 160, 208])
box_size["close"] = fuzz.trimf(box_size.universe, [160, 208, 240])
box_size["too_close"] = fuzz.trapmf(box_size.universe, [208, 240, 560, 640])

RATES = ["reverse_fast", "reverse", "reverse_slow", "stop", "slow", "medium", "fast"]
for wheel in (left, right):
    for k, name in enumerate(RATES):
        peak = -0.75 + 0.25 * k
        wheel[name] = fuzz.trimf(wheel.universe, [peak - 0.25, peak, peak + 0.25])

# (left, right) rate for each box size (rows) and x offset (columns: far_left .. far_right)
TABLE = {
    "far": [("stop", "fast"), ("medium", "fast"), ("fast", "fast"), ("fast", "medium"), ("fast", "stop")],
    "approach": [
        ("reverse", "medium"),
        ("slow", "medium"),
        ("fast", "fast"),
        ("medium", "slow"),
        ("medium", "reverse"),
    ],
    "near": [
        ("reverse", "slow"),
        ("reverse_slow", "slow"),
        ("stop", "stop"),
        ("slow", "reverse_slow"),
        ("slow", "reverse"),
    ],
    "close": [
        ("reverse", "reverse_slow"),
        ("reverse_slow", "reverse_slow"),
        ("reverse_slow", "reverse_slow"),
        ("reverse_slow", "reverse_slow"),
        ("reverse_slow", "reverse"),
    ],
    "too_close": [
        ("reverse_fast", "reverse"),
        ("reverse", "reverse"),
        ("reverse", "reverse"),
        ("reverse", "reverse"),
        ("reverse", "reverse_fast"),
    ],
}
X_TERMS = ["far_left", "left", "centre", "right", "far_right"]

rules = [
    ctrl.Rule(x_offset[x] & box_size[box], (left[lr], right[rr]), and_func=np.multiply)
    for box, row in TABLE.items()
    for x, (lr, rr) in zip(X_TERMS, row, strict=True)
]
ball_follow = ctrl.ControlSystem(rules)
