"""docs/controllers.md from the registry: each law's equation and gains (ranges as the ROS
descriptors use them)."""

from __future__ import annotations

import inspect

from . import LAWS


def _value(value) -> str:
    if isinstance(value, tuple):
        return "[" + ", ".join(f"{x:.4g}" for x in value) + "]"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def markdown() -> str:
    lines = ["# Controllers", "",
             "Generated from the law registry (`torque_control.laws`) by `make docs`; "
             "`test/unit/test_docs.py` fails when it is out of date. Symbols as in "
             "`docs/math.md`. On the controller node every gain is the parameter "
             "`<law>.<gain>` (a scalar or one value per joint where marked).", "",
             "The defaults a law runs with are designed from the model at hand by "
             "`torque_control.design.default_gains(model, law, uncertainty)` (what `sim`, "
             "`scenarios`, the fixtures and the controller node use): Kp, Kv from a bandwidth "
             "and damping ratio (times each joint's reference inertia for the torque-level "
             "laws), rho, alpha and M^ from the bounds of the stated uncertainty, the adaptive "
             "box and Gamma per body. The `default` column is the class placeholder (unit "
             "inertia, no uncertainty).", ""]
    for name, cls in LAWS.items():
        lines += [f"## `{name}`", "", "```", inspect.cleandoc(cls.__doc__ or ""), "```", "",
                  "| gain | default | range | per joint | meaning |", "|---|---|---|---|---|"]
        for s in cls.Gains.field_specs():
            low = "[" if s.lower_inclusive else "("
            valid = (" \\| ".join(s.choices) if s.choices
                     else f"{low}{s.lower:g}, {s.upper:g}]")
            lines.append(f"| `{s.name}` | {_value(s.default)} | {valid} "
                         f"| {'yes' if s.per_joint else 'no'} | {s.description} |")
        lines.append("")
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(), end="")
