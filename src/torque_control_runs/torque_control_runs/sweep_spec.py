"""A sweep spec (YAML) -> the runs it names, each keyed by a hash of its config.

    arms: [iiwa]                  # robot names or URDF paths
    laws: [computed_torque]       # torque_control.laws names
    scenarios: [nominal, payload]
    seeds: [0, 1]
    durations: [2.0]              # [s] of sim time
    torque_qp: [none, default]    # none (the actuators clip) or a torque_qp.WEIGHTINGS name
    gains:                        # optional; controller setting names (<law>.<gain>)
      sampling: grid              # grid: every combination of the listed values
      values: {computed_torque.kp: [100.0, 400.0]}
      # sampling: random, count: 8, seed: 0, values: {computed_torque.kp: {low: 50, high: 900,
      #   log: true}}  (a range, or a list to pick from)

A run is the product of every list with one gain point; a law gets only its own gains (a law
without gains in the spec runs once with its designed ones). `tune:` (see `tune_search`) may
also be present. Every bad entry is refused naming it and what is valid.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass

import numpy as np
import yaml
from torque_control import settings
from torque_control.errors import TorqueControlError
from torque_control.laws import law_names
from torque_control.robots import ROBOTS
from torque_control.torque_qp import WEIGHTINGS
from torque_control_sim.scenarios import scenario_names, scenario_parts

from .cli_args import MAX_SEED, MAX_SIM_DURATION, MIN_SIM_DURATION
from .params_file import did_you_mean

LISTS = ("arms", "laws", "scenarios", "seeds", "durations", "torque_qp")
KEYS = (*LISTS, "gains", "tune")
GAIN_KEYS = ("sampling", "values", "count", "seed")
SAMPLINGS = ("grid", "random")
NO_QP = "none"
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class RunConfig:
    arm: str
    law: str
    scenario: str
    seed: int
    duration: float
    torque_qp: str          # "none" or a weighting
    gains: tuple = ()       # ((setting name, value), ...) sorted by name

    def as_dict(self) -> dict:
        return dict(arm=self.arm, law=self.law, scenario=self.scenario, seed=self.seed,
                    duration=self.duration, torque_qp=self.torque_qp,
                    gains=dict(self.gains))

    @property
    def run_id(self) -> str:
        """16 hex digits of the SHA-256 of the config as canonical JSON."""
        text = json.dumps(self.as_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]


def load(path: str) -> dict:
    """The spec file as a mapping; a missing file or bad YAML is one line."""
    try:
        with open(path, encoding="utf-8") as f:
            spec = yaml.safe_load(f)
    except OSError as exc:
        raise TorqueControlError(f"spec {path}: {exc.strerror}") from None
    except yaml.YAMLError as exc:
        raise TorqueControlError(f"spec {path}: not YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(spec, dict):
        raise TorqueControlError(f"spec {path}: expected a mapping of {', '.join(KEYS)}")
    return spec


def runs(spec: dict) -> list[RunConfig]:
    """Every run of the spec, in a fixed order, without duplicates."""
    unknown = [k for k in spec if k not in KEYS]
    if unknown:
        raise TorqueControlError(f"spec: unknown key {unknown[0]!r}"
                                 f"{did_you_mean(str(unknown[0]), KEYS)}; valid keys: "
                                 f"{', '.join(KEYS)}")
    arms = [_arm(a) for a in _list(spec, "arms", ["iiwa"])]
    laws = [_choice("laws", x, law_names()) for x in _list(spec, "laws")]
    scenarios = [_scenario(x) for x in _list(spec, "scenarios", ["nominal"])]
    seeds = [check_seed(x) for x in _list(spec, "seeds", [0])]
    durations = [_duration(x) for x in _list(spec, "durations", [2.0])]
    qps = [_choice("torque_qp", NO_QP if x is None else x, (NO_QP, *WEIGHTINGS))
           for x in _list(spec, "torque_qp", [NO_QP])]
    points = gain_points(spec.get("gains"), laws)
    out, seen = [], set()
    for arm, law, scenario, seed, duration, qp in itertools.product(
            arms, laws, scenarios, seeds, durations, qps):
        for point in points:
            own = tuple(sorted((k, v) for k, v in point.items() if k.startswith(law + ".")))
            config = RunConfig(arm, law, scenario, seed, duration, qp, own)
            if config not in seen:
                seen.add(config)
                out.append(config)
                if len(out) > MAX_RUNS:
                    raise TorqueControlError(f"spec: more than {MAX_RUNS} runs; split it")
    return out


def gain_points(gains, laws: list[str]) -> list[dict]:
    """The spec's `gains` as a list of {setting name: value} (one empty point without)."""
    if gains is None:
        return [{}]
    if not isinstance(gains, dict):
        raise TorqueControlError("spec: gains: expected a mapping of "
                                 f"{', '.join(GAIN_KEYS)}")
    for key in gains:
        if key not in GAIN_KEYS:
            raise TorqueControlError(f"spec: gains: unknown key {key!r}; valid keys: "
                                     f"{', '.join(GAIN_KEYS)}")
    sampling = _choice("gains: sampling", gains.get("sampling", "grid"), SAMPLINGS)
    values = gains.get("values")
    if not isinstance(values, dict) or not values:
        raise TorqueControlError("spec: gains: values: expected a mapping of <law>.<gain> "
                                 "to values")
    for name in values:
        gain_name(name, laws)
    if sampling == "grid":
        for key in ("count", "seed"):
            if key in gains:
                raise TorqueControlError(f"spec: gains: {key}: only with sampling: random")
        lists = {k: _grid_values(k, v) for k, v in values.items()}
        return [dict(zip(lists, combo)) for combo in itertools.product(*lists.values())]
    count = gains.get("count")
    if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= MAX_RUNS:
        raise TorqueControlError(f"spec: gains: count: expected an integer in [1, {MAX_RUNS}] "
                                 f"with sampling: random, got {count!r}")
    rng = np.random.default_rng(check_seed(gains.get("seed", 0), "gains: seed"))
    draws = {k: _sampler(k, v) for k, v in values.items()}
    return [{k: draw(rng) for k, draw in draws.items()} for _ in range(count)]


def gain_name(name, laws: list[str]) -> str:
    """A number gain of one of the spec's laws, by its controller setting name."""
    setting = settings.BY_NAME.get(name) if isinstance(name, str) else None
    if setting is None or not settings.is_gain(name):
        gains = [s for s in settings.BY_NAME if settings.is_gain(s)]
        raise TorqueControlError(f"spec: gains: {name!r}: not a gain setting"
                                 f"{did_you_mean(str(name), gains)}; e.g. computed_torque.kp")
    law = name.split(".", 1)[0]
    if law not in laws:
        raise TorqueControlError(f"spec: gains: {name}: law {law} is not in laws "
                                 f"({', '.join(laws)})")
    return name


def range_of(name: str, entry) -> tuple[float, float, bool]:
    """(low, high, log) of a `{low:, high:, log:}` entry, inside the setting's bounds."""
    setting = settings.BY_NAME[name]
    if setting.kind not in ("float", "floats"):
        raise TorqueControlError(f"spec: {name}: a {setting.kind} setting has no range; "
                                 "give a list of values")
    if not isinstance(entry, dict) or set(entry) - {"low", "high", "log"} \
            or not {"low", "high"} <= set(entry):
        raise TorqueControlError(f"spec: {name}: expected {{low: L, high: H, log: false}}, "
                                 f"got {entry!r}")
    low, high, log = _numeric(entry["low"]), _numeric(entry["high"]), entry.get("log", False)
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)
               for x in (low, high)) or not low < high or not isinstance(log, bool):
        raise TorqueControlError(f"spec: {name}: expected finite low < high and log true or "
                                 f"false, got {entry!r}")
    for x in (low, high):
        reason = setting.bounds.violation(f"spec: {name}", float(x))
        if reason:
            raise TorqueControlError(f"{reason} (the controller's bounds)")
    if log and low <= 0:
        raise TorqueControlError(f"spec: {name}: log: true needs low > 0, got {low}")
    return float(low), float(high), log


def _grid_values(name: str, entry) -> list:
    if not isinstance(entry, list) or not entry:
        raise TorqueControlError(f"spec: gains: {name}: sampling grid needs a non-empty list "
                                 f"of values, got {entry!r}")
    return [_value(name, x) for x in entry]


def _sampler(name: str, entry):
    if isinstance(entry, list):
        choices = _grid_values(name, entry)
        return lambda rng: choices[int(rng.integers(len(choices)))]
    low, high, log = range_of(name, entry)
    if log:
        return lambda rng: float(math.exp(rng.uniform(math.log(low), math.log(high))))
    return lambda rng: float(rng.uniform(low, high))


def _numeric(value):
    """PyYAML reads 1e9 (no sign in the exponent) as a string: a number is what it means."""
    if isinstance(value, list):
        return [_numeric(x) for x in value]
    if isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            return value
    return value


def _value(name: str, value):
    """A gain value as the controller takes it (checked by its setting, models aside)."""
    setting = settings.BY_NAME[name]
    if setting.kind in ("float", "floats"):
        value = _numeric(value)
    checked = setting.check(value)
    return tuple(checked) if isinstance(checked, (tuple, list)) else checked


def _list(spec: dict, key: str, default=None) -> list:
    value = spec.get(key, default)
    if value is None:
        raise TorqueControlError(f"spec: {key}: required (a list)")
    if not isinstance(value, list):
        value = [value]
    if not value:
        raise TorqueControlError(f"spec: {key}: an empty list runs nothing")
    return value


def _choice(key: str, value, valid) -> str:
    if not isinstance(value, str) or value not in valid:
        raise TorqueControlError(f"spec: {key}: unknown {value!r}"
                                 f"{did_you_mean(str(value), valid)}; valid names: "
                                 f"{', '.join(valid)}")
    return value


def _scenario(value) -> str:
    """A scenario or a combination (payload+friction)."""
    for part in value.split("+") if isinstance(value, str) else [value]:
        _choice("scenarios", part, scenario_names())
    try:
        scenario_parts(value)
    except TorqueControlError as exc:
        raise TorqueControlError(f"spec: scenarios: {exc}") from None
    return value


def _arm(value) -> str:
    if not isinstance(value, str) or not (value in ROBOTS or os.path.isfile(value)):
        raise TorqueControlError(f"spec: arms: {value!r}: neither a robot name "
                                 f"({', '.join(ROBOTS)}) nor a URDF file")
    return value if value in ROBOTS else os.path.abspath(value)


def check_seed(value, key: str = "seeds") -> int:
    """An integer seed in [0, MAX_SEED], else refused naming `key`."""
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= MAX_SEED:
        raise TorqueControlError(f"spec: {key}: expected an integer in [0, {MAX_SEED}], "
                                 f"got {value!r}")
    return value


def _duration(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not MIN_SIM_DURATION <= value <= MAX_SIM_DURATION:
        raise TorqueControlError(f"spec: durations: expected a number of seconds in "
                                 f"[{MIN_SIM_DURATION:g}, {MAX_SIM_DURATION:g}], got {value!r}")
    return float(value)
