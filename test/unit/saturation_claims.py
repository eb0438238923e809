"""docs/saturation.md (issue 24, item 3; `make docs`: `python test/unit/saturation_claims.py >
docs/saturation.md`, before claims.py, which copies its claim rows into docs/claims.md): on
`saturation` (the two most loaded joints limited to gravity + 30 % of the rest), 5 s, the
iiwa, the Panda and the generated `arm3`, every law: RMS tracking error [rad] with clipping,
each QP metric, the law's default metric, time scaling alone and with the default QP (`prepare_run`:
`torque-control sim --scenario saturation --duration 5 [--torque-qp M] [--time-scaling
limits --time-scaling-margin m]`), and the stretch. The margin is 0.95 (0.8, the default,
is refused on the iiwa and the Panda: gravity alone needs 0.92 and 0.97 of the limit), else
the first of MARGINS the path is feasible with. (`arm6` is not one: gravity alone is 1.01 of
its prismatic joint's limit there, no margin helps.) Its 168 runs take about 3 minutes on 2
cores, more than claims.py's own: hence a file of its own, with claims.py's fingerprint and
this file's.
"""

from __future__ import annotations

import hashlib
import math
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

import arms  # noqa: E402

ARMS = ("iiwa", "panda", "arm3")
CLAIMS_HEADING = "| claim | runs passing | result |"
DURATION = 5.0  # [s]
METRICS = ("identity", "diagonal", "mass_inverse", "lyapunov")
MARGINS = (0.95, 0.98)
BETTER = ("computed_torque", "passivity")  # claimed >= 20 % better than clipping
NOMINAL_FACTOR = 3.0  # with time scaling, within this times the law's nominal RMS


@dataclass(frozen=True)
class SaturationCase:
    arm: str
    law: str
    torque_qp: str | None = None   # a metric, or None: clipping
    time_scaling: bool = False
    scenario: str = "saturation"   # "nominal": the law's own reference RMS


def cases(law_names) -> list[SaturationCase]:
    out = [SaturationCase(a, law, qp) for a in ARMS for law in law_names
           for qp in (None, *METRICS)]
    out += [SaturationCase(a, law, qp, True) for a in ARMS for law in law_names
            for qp in (None, "default")]
    return out + [SaturationCase(a, law, scenario="nominal") for a in ARMS for law in law_names]


def run(case: SaturationCase) -> dict:
    """rms, violations, stretch and margin (time scaling), or error (a refused run)."""
    from torque_control.errors import TorqueControlError
    from torque_control_sim.experiment import prepare_run
    from torque_control_sim.scenarios import build_scenario

    with tempfile.TemporaryDirectory() as tmp:
        robot = case.arm if case.arm in ("iiwa", "panda") else arms.write_arm(tmp, case.arm)
        scenario = build_scenario(case.scenario, robot)
        refused = None
        for margin in (MARGINS if case.time_scaling else (None,)):
            scaling = dict(time_scaling="limits", torque_margin=margin) if margin else {}
            try:
                prepared = prepare_run(case.law, scenario, DURATION, case.torque_qp, **scaling)
                break
            except TorqueControlError as exc:
                refused = str(exc)
        else:
            return {"error": refused}
        try:
            result = prepared.simulate()
        finally:
            prepared.close()
    m = result.metrics
    out = dict(rms=m.rms_error, violations=m.limit_violations)
    if case.time_scaling:
        out.update(stretch=prepared.retimed.stretch, margin=margin)
    return out


def markdown(results: dict, law_names, fmt, verdict) -> tuple[list[str], int, int]:
    """(lines, claims passed, claims checked)."""
    from torque_control.laws import law_class

    def rms(arm, law, qp=None, scaled=False):
        return results[SaturationCase(arm, law, qp, scaled)].get("rms", math.inf)

    lines = ["", f"## Saturation: time scaling and the torque QP ({DURATION:g} s)", "",
             "RMS tracking error [rad] on `saturation` (the two most loaded joints limited to "
             "gravity + 30 % of the rest; test/unit/saturation_claims.py). Clipping: the law's "
             "torque clipped to the limits; a metric: the torque QP with it (identity is the "
             "box projection: clipping); default: the law's own metric; TS: the motion "
             "retimed within margin x the limits (docs/math.md section 10), the stretch its "
             "new duration over old (the run lasts 5 s either way). The margin is 0.95: at "
             "0.8 (the default) gravity alone is above the bound on the iiwa (0.92 of the "
             "limit) and the Panda (0.97): no timing is feasible; the Panda and arm3 (0.96) "
             "take 0.98.", "",
             "| arm | law | clipping | " + " | ".join(METRICS) + " | default | TS | "
             "TS + default | stretch (margin) | nominal |",
             "|---|---|" + "---:|" * (len(METRICS) + 6)]
    checks = {"default": [], "better": [], "scaled": []}
    for a in ARMS:
        for law in law_names:
            default = law_class(law).default_qp_weighting
            clip, ts = rms(a, law), results[SaturationCase(a, law, None, True)]
            nominal = results[SaturationCase(a, law, scenario="nominal")].get("rms", math.inf)
            cells = [fmt(clip), *(fmt(rms(a, law, m)) for m in METRICS),
                     f"{fmt(rms(a, law, default))} ({default})", fmt(ts.get("rms")),
                     fmt(rms(a, law, "default", True)),
                     (f"{fmt(ts['stretch'])} ({ts['margin']:g})" if "stretch" in ts
                      else f"refused: {ts.get('error', '')[:60]}"), fmt(nominal)]
            lines.append(f"| {a} | {law} | " + " | ".join(cells) + " |")
            checks["default"].append(rms(a, law, default) <= clip * (1 + 1e-9))
            if law in BETTER:
                checks["better"].append(rms(a, law, default) <= 0.8 * clip)
            checks["scaled"].append(ts.get("rms", math.inf) <= NOMINAL_FACTOR * nominal)
    claims = [("default", "No law's default QP is worse than clipping"),
              ("better", "Computed torque and passivity (default QP) are at least 20 % better "
                         "than clipping"),
              ("scaled", f"With time scaling (TS) every law stays within "
                         f"{NOMINAL_FACTOR:g}x its own nominal RMS")]
    lines += ["", CLAIMS_HEADING, "|---|---:|---|"]
    passed = 0
    for key, text in claims:
        ok = all(checks[key])
        passed += ok
        lines.append(f"| {text} | {sum(checks[key])}/{len(checks[key])} | {verdict(ok)} |")
    return lines, passed, len(claims)


INPUTS = ("test/unit/saturation_claims.py", "src/torque_control/torque_control/time_scaling.py")


def fingerprint() -> str:
    """claims.py's fingerprint (the sources its runs depend on, the library versions) and the
    code of this file and of the time scaling."""
    import claims

    h = hashlib.sha256(claims.fingerprint().encode())
    for rel in INPUTS:
        with open(os.path.join(claims.ROOT, rel), encoding="utf-8") as f:
            h.update(rel.encode() + b"\0" + claims._code(f.read()).encode() + b"\0")
    return h.hexdigest()


def claim_rows(text: str) -> list[str]:
    """The claim table of a docs/saturation.md text (heading, rule, rows), or []."""
    lines = text.splitlines()
    if CLAIMS_HEADING not in lines:
        return []
    start = lines.index(CLAIMS_HEADING)
    end = start
    while end < len(lines) and lines[end].startswith("|"):
        end += 1
    return lines[start:end]


def summary() -> list[str]:
    """docs/claims.md's section: the claim rows of docs/saturation.md (run before claims.py)."""
    path = os.path.join(os.path.dirname(os.path.dirname(HERE)), "docs", "saturation.md")
    text = open(path, encoding="utf-8").read() if os.path.exists(path) else ""
    return ["", "## Saturation: time scaling and the torque QP", "",
            "Measured in [saturation.md](saturation.md) (iiwa, Panda, arm3; every law; 5 s: "
            "clipping, each QP metric, the default, time scaling alone and with the default "
            "QP, the stretch):", "", *(claim_rows(text) or ["(not measured: run `make docs`)"])]


def main() -> int:
    from torque_control.laws import law_names

    todo = cases(law_names())
    with ProcessPoolExecutor(2) as pool:
        results = dict(zip(todo, pool.map(run, todo)))

    def fmt(x, spec=".3g"):
        return "n/a" if x is None or not math.isfinite(x) else format(x, spec)

    lines, _, _ = markdown(results, law_names(), fmt,
                           lambda ok: "pass" if ok else "**fail**")
    lines[1] = "# Saturation: time scaling and the torque QP, measured"
    lines.insert(2, "\nGenerated by `make docs` (`test/unit/saturation_claims.py`); "
                    "`test/unit/test_saturation_doc.py` fails when its inputs changed since.")
    sys.stdout.write("\n".join(lines[1:] + ["", f"<!-- inputs: {fingerprint()} -->", ""]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
