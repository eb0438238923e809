"""docs/parameters.md from the nodes' settings tables (`make docs`): the controller's
(`torque_control.settings`), the plant's (`plant_settings`), the trajectory node's
(`torque_control.trajectory_settings`)."""

from __future__ import annotations

import math

from torque_control import settings, trajectory_settings
from torque_control.value_rules import Bounds

from .plant_settings import PLANT

_WHEN = {"live": "live", "configure": "at configure", "start": "at start (read only)"}
_KIND = {"floats": "float, per joint", "texts": "string list", "choice": "string",
         "text": "string"}


def table(title: str, rows, per_joint=None) -> list[str]:
    """A markdown section: one row per setting (name, type, default, rule, when read,
    description); `per_joint`: the names of the "floats" settings that are one value per
    joint (default: all of them; the others are lists)."""
    lines = [f"## {title}", "", "| name | type | default | rule | read | description |",
             "|---|---|---|---|---|---|"]
    for s in rows:
        default = s.model_default or s.default
        if isinstance(default, tuple):
            default = list(default)
        if isinstance(default, bool):
            default = str(default).lower()
        kind = _KIND.get(s.kind, s.kind)
        if s.kind == "floats" and per_joint is not None and s.name not in per_joint:
            kind = "float list"
        rule = "" if s.bounds == Bounds(-math.inf) else s.rule
        cells = [f"`{s.name}`", kind, str(default), rule, _WHEN[s.when], s.description]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return lines + [""]


def markdown() -> str:
    lines = ["# Parameters of the nodes", "",
             "Generated from the settings tables by `make docs`: each node's descriptors, its "
             "checks, the offline replay's `--set` and `sim --set` come from the same table. "
             "Per joint: one value for every joint, or one per joint.", ""]
    lines += table("controller", settings.CONTROLLER)
    lines += ["Also declared by the controller: `uncertainty.*` (what the default gains are "
              "designed for), `scheduling.fifo_priority`, `scheduling.cpus`, `executor` (the "
              "process's), and `allow_unknown_parameters` (read from the command line only); "
              "see README.", ""]
    lines += table("plant", PLANT)
    lines += ["Also declared by the plant: `scheduling.fifo_priority`, `scheduling.cpus`, "
              "`executor`.", ""]
    lines += table("trajectory", trajectory_settings.TRAJECTORY, trajectory_settings.PER_JOINT)
    lines += ["Also declared by the trajectory node: `executor` (the process's).", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    print(markdown(), end="")
