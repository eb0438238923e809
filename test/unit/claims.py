"""docs/claims.md: every claim of the reference text, measured on every law x arm x scenario.

`make docs` runs this file (`python test/unit/claims.py > docs/claims.md`). Each run is what
`torque-control sim --robot ARM --controller LAW --scenario S --duration 10` runs
(`torque_control_sim.experiment.prepare_run`: the default gains designed from the model, 1 kHz,
the standard sinusoid); the arms are the iiwa, the Panda and the generated arms of
`arms.py`. The file ends with a fingerprint of the inputs (the sources the runs depend on and
the library versions); `test_claims.py` fails when it no longer matches (rerun `make docs`).
"""

from __future__ import annotations

import ast
import hashlib
import math
import os
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, HERE)

import arms  # noqa: E402
import saturation_claims  # noqa: E402
import vendor_claims  # noqa: E402
from claims_checks import (DURATION, HIGH_FREQUENCY, LYAPUNOV_OFFSET,  # noqa: E402
                           LYAPUNOV_TIME, SET_POINT_ERROR, SET_POINT_OFFSET, SET_POINT_TIME,
                           chattering, id_check, robot_path, run_lyapunov, run_set_point)

SCENARIOS = ("nominal", "payload")
ARMS = ("iiwa", "panda", *arms.GENERATED_ARMS)
ROBUST = ("robust_inverse_dynamics", "passivity_robust")
ADAPTIVE = ("adaptive_inverse_dynamics", "passivity_adaptive")
EXACT_RMS = 1e-3      # [rad] computed torque and passivity on the exact model
# The sources whose change can change a figure (the fingerprint's inputs).
INPUTS = ["test/unit/claims.py", "test/unit/claims_checks.py", "test/unit/arms.py",
          "test/unit/vendor_arms.py", "test/unit/vendor_claims.py"] + [
    f"src/torque_control/torque_control/{f}" for f in (
        "bounds.py", "design.py", "design_basis.py", "value_rules.py", "gains.py",
        "inertia_param.py", "lyapunov.py", "metrics.py", "model.py", "robots.py",
        "torque_qp.py", "trajectories.py", "urdf_edit.py")] + [
    f"src/torque_control_sim/torque_control_sim/{f}" for f in (
        "effects.py", "harness.py", "plant.py", "experiment.py", "scenarios.py",
        "generated_arms.py", "pybullet_urdf.py")]
LAWS_DIR = "src/torque_control/torque_control/laws"


def _code(source: str) -> str:
    """The code of a module without comments and docstrings (they change no figure)."""
    tree = ast.parse(source)
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if (isinstance(body, list) and body and isinstance(body[0], ast.Expr)
                and isinstance(body[0].value, ast.Constant)
                and isinstance(body[0].value.value, str)):
            node.body = body[1:] or [ast.Pass()]
    return ast.dump(tree)


def fingerprint() -> str:
    """sha256 of the inputs' code (`_code`) and the versions of numpy, pinocchio and pybullet."""
    import pinocchio
    import pybullet

    h = hashlib.sha256()
    files = INPUTS + sorted(os.path.join(LAWS_DIR, f) for f in os.listdir(
        os.path.join(ROOT, LAWS_DIR)) if f.endswith(".py"))
    for rel in files:
        with open(os.path.join(ROOT, rel)) as f:
            h.update(rel.encode() + b"\0" + _code(f.read()).encode() + b"\0")
    h.update(f"numpy {np.__version__} pinocchio {pinocchio.__version__} "
             f"pybullet {pybullet.getAPIVersion()}".encode())
    return h.hexdigest()


@dataclass(frozen=True)
class Case:
    arm: str
    scenario: str
    law: str
    changes: tuple = ()        # gain changes, e.g. (("robust_term", "boundary_layer"),)
    torque_qp: str | None = None


def run_case(case: Case) -> dict:
    """One `torque-control sim` run: metrics, chattering, time on the surface."""
    from torque_control_sim.experiment import prepare_run
    from torque_control_sim.scenarios import build_scenario

    with tempfile.TemporaryDirectory() as tmp:
        scenario = build_scenario(case.scenario, robot_path(case.arm, tmp))
        try:
            run = prepare_run(case.law, scenario, DURATION, case.torque_qp, **dict(case.changes))
        except Exception as exc:  # noqa: BLE001 (a refused design is a figure too)
            return {"error": f"{type(exc).__name__}: {exc}"}
        try:
            result = run.simulate()
        finally:
            run.close()
    m = result.metrics
    out = dict(rms=m.rms_error, final=m.final_rms_error, max_torque=m.max_abs_torque,
               violations=m.limit_violations, finite=bool(np.all(np.isfinite(result.tau_cmd))))
    out.update(chattering(result.tau_cmd, result.t[1] - result.t[0]))
    inside = result.signals.get("in_boundary_layer")
    out["inside"] = None if inside is None else float(np.mean(inside))
    if case.law == "robust_inverse_dynamics":
        g = run.law.gains
        out["M_hat"] = "M(q)" if g.mass_model == "nominal" else f"{g.mass_scale:.3g} I"
        out["alpha"] = g.alpha
    return out


def cases() -> list[Case]:
    from torque_control.laws import law_names

    out = [Case(a, s, law) for a in ARMS for s in SCENARIOS for law in law_names()]
    out += [Case(a, "payload", law, (("robust_term", "boundary_layer"),))
            for a in ARMS for law in ROBUST]
    out += [Case(a, "saturation", "computed_torque", (), qp)
            for a in ARMS for qp in (None, "mass_inverse")]
    return out + vendor_claims.cases(Case, law_names())


def measure(workers: int = 2) -> tuple[dict, dict]:
    todo = cases()
    from torque_control.laws import law_names

    holds = [(a, s) for a in ARMS for s in SCENARIOS]
    lyapunov = [(a, law) for a in ARMS for law in law_names() if law != "pd_gravity"]
    with ProcessPoolExecutor(workers) as pool:
        results = dict(zip(todo, pool.map(run_case, todo)))
        checks = dict(zip(ARMS, pool.map(id_check, ARMS)))
        results.update(zip(holds, pool.map(run_set_point, *zip(*holds))))
        results.update({("V",) + k: r for k, r in
                        zip(lyapunov, pool.map(run_lyapunov, *zip(*lyapunov)))})
    return results, checks


def _f(x, fmt=".3g") -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else \
        format(x, fmt)


def markdown(results: dict, checks: dict) -> str:
    from torque_control.laws import law_names

    def get(arm, scenario, law, changes=(), qp=None):
        return results[Case(arm, scenario, law, changes, qp)]

    def e0(arm, scenario):
        return get(arm, scenario, "computed_torque").get("rms")

    lines = ["# Claims of the reference text, measured", "",
             "Generated by `make docs` (`test/unit/claims.py`); `test/unit/test_claims.py` "
             "fails when its inputs changed since. Every run is `torque-control sim --robot "
             f"ARM --controller LAW --scenario S --duration {DURATION:g}`: default gains "
             "designed from the model (`torque_control.design`), 1 kHz, the standard "
             "sinusoid, PyBullet. E0 = computed torque's RMS error on the same arm and "
             "scenario. Arms: the KUKA iiwa, the Franka Panda (7 joints each) and three arms "
             "generated from parameters by `test/unit/arms.py`: `planar2` (2 revolute "
             "joints in a vertical plane), `arm3` (3 revolute), `arm6` (6 joints, the third "
             "prismatic). Payload: an unknown 3 kg point mass 5 cm beyond the last joint "
             "(the robust and adaptive laws are told 0 ... 3 kg).", "",
             "## The arms: pinocchio == PyBullet", "",
             "| arm | joints | max abs(tau_pinocchio - tau_pybullet) [N m], 20 random states |",
             "|---|---:|---:|"]
    joints = {"iiwa": 7, "panda": 7, **{a: len(j) for a, j in arms.GENERATED_ARMS.items()}}
    lines += [f"| {a} | {joints[a]} | {checks[a]:.1e} |" for a in ARMS]

    def verdict(ok):
        return "pass" if ok else "**fail**"

    passed, total = 0, 0
    lines += ["", "## Every law runs", "",
              "RMS tracking error [rad] (final-20 % RMS in brackets); a run passes when it "
              "completes with finite torques.", "",
              "| law | " + " | ".join(f"{a} {s}" for a in ARMS for s in SCENARIOS) + " |",
              "|---|" + "---:|" * (len(ARMS) * len(SCENARIOS))]
    for law in law_names():
        cells = []
        for a in ARMS:
            for s in SCENARIOS:
                r = get(a, s, law)
                ok = "error" not in r and r["finite"]
                passed, total = passed + ok, total + 1
                cells.append(f"{_f(r.get('rms'))} ({_f(r.get('final'))})" if ok
                             else f"**{r.get('error', 'non-finite')}**")
        lines.append(f"| {law} | " + " | ".join(cells) + " |")
    lines += ["", f"{passed} of {total} runs ran.", ""]

    def claim_table(title, text, rows):
        """rows: (law, arm, scenario, figure, bound, ok)."""
        out = [f"## {title}", "", text, "",
               "| law | arm | scenario | figure [rad] | E0 [rad] | claim | result |",
               "|---|---|---|---:|---:|---|---|"]
        for law, arm, scenario, figure, bound_text, ok in rows:
            out.append(f"| {law} | {arm} | {scenario} | {_f(figure)} | "
                       f"{_f(e0(arm, scenario))} | {bound_text} | {verdict(ok)} |")
        return out + [""]

    def claim_rows(laws, scenario, key, bound_text, bound):
        """(law, arm, scenario, figure, bound text, ok) of each law on each arm, the figure
        `key` of the run against `bound(arm)`."""
        return [(law, a, scenario, get(a, scenario, law).get(key), bound_text,
                 get(a, scenario, law).get(key, math.inf) < bound(a))
                for law in laws for a in ARMS]

    lines += claim_table("Exact model: computed torque and passivity track",
                         "docs/math.md sections 1 and 4: with an exact model the error obeys "
                         "edd + Kv ed + Kp e = 0 (computed torque), M r_dot + C r + Kv r = 0 "
                         "(passivity); the 1 kHz loop leaves a floor of about "
                         "(2 zeta / w) dt/2 a_d.",
                         claim_rows(("computed_torque", "passivity"), "nominal", "rms",
                                    f"RMS < {EXACT_RMS:g}", lambda a: EXACT_RMS))
    lines += claim_table("Robust laws under the payload: RMS < E0/3",
                         "docs/math.md sections 2 and 5: the robust term bounds the error the "
                         "uncertainty leaves (uniform ultimate boundedness); measured with the "
                         "default implicit robust term.",
                         claim_rows(ROBUST, "payload", "rms", "RMS < E0/3",
                                    lambda a: e0(a, "payload") / 3.0))
    lines += claim_table("Adaptive laws under the payload: final-20 % RMS < E0/10",
                         "docs/math.md sections 3 and 6: the estimate adapts and the error "
                         "converges (composite update: tracking gradient + normalized "
                         "prediction error).",
                         claim_rows(ADAPTIVE, "payload", "final", "final-20 % RMS < E0/10",
                                    lambda a: e0(a, "payload") / 10.0))

    lines += ["## PD + gravity converges to a set point", "",
              "docs/math.md section 8: with an exact gravity model V = 1/2 v^T M v + 1/2 e^T Kp e "
              f"has V_dot = -v^T Kv v, so q -> q_d. Start {SET_POINT_OFFSET:g} rad (m) from "
              f"the motion's centre on every joint, hold it {SET_POINT_TIME:g} s (default gains). "
              "Under the payload the premise (exact g) does not hold: the arm settles where "
              "Kp e balances the unmodelled gravity torque, e = Kp^-1 g~, so the claim is not "
              "expected there.", "",
              "| arm | scenario | norm(g~(q_d)) [N m] | final norm(e) [rad] | claim | result |",
              "|---|---|---:|---:|---|---|"]
    for a in ARMS:
        for s in SCENARIOS:
            final, g_error = results[a, s]["final"], results[a, s]["g_error"]
            claim = (f"< {SET_POINT_ERROR:g}" if s == "nominal"
                     else "none (gravity model wrong)")
            result = verdict(final < SET_POINT_ERROR) if s == "nominal" else (
                "offset, as predicted" if final >= SET_POINT_ERROR else
                "converged (no gravity error at this posture)" if g_error < 1e-9 else
                "converged")
            lines.append(f"| {a} | {s} | {_f(g_error)} | {_f(final)} | {claim} | {result} |")
    lines += ["", "## Lyapunov functions decrease on the exact model", "",
              "docs/math.md sections 1-6: each law's V (zeta^T P zeta, "
              "1/2 r^T M r + e^T Kp e, plus "
              "pi~^T Gamma pi~ for the adaptive laws) decreases along its closed loop. "
              f"{LYAPUNOV_TIME:g} s of the standard motion from a start up to "
              f"{LYAPUNOV_OFFSET:g} rad (m) off, default gains; claim: no step raises V by "
              "more than 1e-6 V_0 (the 1 kHz floor) and V ends below V_0 / 2.", "",
              "| law | " + " | ".join(ARMS) + " |", "|---|" + "---|" * len(ARMS)]
    for law in law_names():
        if law == "pd_gravity":
            continue
        cells = []
        for a in ARMS:
            r = results["V", a, law]
            ok = r["rise"] <= 1e-6 and r["end"] < 0.5
            cells.append(f"rise {_f(r['rise'], '.1e')}, end {_f(r['end'], '.1e')}: "
                         f"{verdict(ok)}")
        lines.append(f"| {law} | " + " | ".join(cells) + " |")
    lines += [""]

    lines += ["## Robust inverse dynamics: which M^", "",
              "Where the nominal M^ gives alpha = sup ||M^-1 M^ - I|| >= 1 the design takes "
              "M^ = 2/(M_M + M_m) I from the bounds of M^-1 (alpha = (M_M - M_m)/(M_M + M_m) "
              "< 1).", "", "| arm | scenario | M^ | alpha |", "|---|---|---|---:|"]
    for a in ARMS:
        for s in SCENARIOS:
            r = get(a, s, "robust_inverse_dynamics")
            lines.append(f"| {a} | {s} | {r.get('M_hat', 'n/a')} | {_f(r.get('alpha'), '.4g')} |")

    lines += ["", "## Robust term: implicit vs boundary layer (payload)", "",
              "Same runs, only `robust_term` differs. Inside = share of the steps inside the "
              "boundary layer (boundary_layer) or on the discrete sliding surface, w+ = 0 "
              "(implicit). Chattering: total variation of the commanded torque per second, "
              "sum_k ||tau_k+1 - tau_k||_1 / T, and the RMS of its spectrum above "
              f"{HIGH_FREQUENCY:g} Hz.", "",
              "| law | arm | term | RMS [rad] | E0/3 [rad] | inside | TV [N m/s] | "
              f"> {HIGH_FREQUENCY:g} Hz RMS [N m] |",
              "|---|---|---|---:|---:|---:|---:|---:|"]
    for law in ROBUST:
        for a in ARMS:
            for term, changes in (("implicit", ()),
                                  ("boundary_layer", (("robust_term", "boundary_layer"),))):
                r = get(a, "payload", law, changes)
                lines.append(f"| {law} | {a} | {term} | {_f(r.get('rms'))} | "
                             f"{_f(e0(a, 'payload') / 3.0)} | {_f(r.get('inside'), '.1%')} | "
                             f"{_f(r.get('tv'))} | {_f(r.get('hf_rms'))} |")

    lines += ["", "## Torque QP under saturation (computed torque)", "",
              "docs/math.md section 7: the QP keeps every commanded torque within the limits; the "
              "mass-inverse metric tracks no worse than clipping.", "",
              "| arm | clipping RMS [rad] | violations (clipping) | mass_inverse RMS [rad] | "
              "violations (QP) | result |", "|---|---:|---:|---:|---:|---|"]
    for a in ARMS:
        clip = get(a, "saturation", "computed_torque")
        qp = get(a, "saturation", "computed_torque", (), "mass_inverse")
        ok = qp.get("violations") == 0 and qp.get("rms", math.inf) <= clip.get("rms", 0.0)
        lines.append(f"| {a} | {_f(clip.get('rms'))} | {clip.get('violations')} | "
                     f"{_f(qp.get('rms'))} | {qp.get('violations')} | {verdict(ok)} |")
    lines += ["", "The saturation scenario limits the two most loaded joints. On an arm with two "
              "joints (`planar2`) that is every joint: no joint is left that \"can still "
              "follow\" (the premise of the mass-inverse metric, docs/math.md section 7), "
              "so the QP only "
              "picks another point of the saturated box than clipping does, which need not "
              "track better. The claim needs at least one unsaturated joint."]
    layer = (("robust_term", "boundary_layer"),)
    worst = max(ARMS, key=lambda a: get(a, "payload", "robust_inverse_dynamics", layer)
                .get("rms", 0.0))
    lines += ["", "On the robust-term comparison: with the boundary layer, robust inverse "
              "dynamics under the payload must use M^ = c I (the nominal M^ gives alpha >= 1), "
              "and (rho/eps) w is then a torque gain c rho/eps, capped by the 1 kHz loop on the "
              "lightest joint and far too small on the heavy ones (worst: "
              f"{worst} {_f(get(worst, 'payload', 'robust_inverse_dynamics', layer).get('rms'))}"
              " rad RMS); the implicit term predicts w+ with the nominal M and is not "
              "capped. Passivity robust's layer is capped at dt (rho/eps) lambda_max(M^-1 Y "
              "Y^T) < 2 (the design takes a fifth of it), the weakness the implicit term "
              "removes."]
    lines += vendor_claims.markdown(lambda a, s, law: results[Case(a, s, law)], _f, law_names())
    lines += saturation_claims.summary()
    lines += ["", f"<!-- inputs: {fingerprint()} -->", ""]
    return "\n".join(lines)


def main() -> int:
    results, checks = measure()
    sys.stdout.write(markdown(results, checks))
    return 0


if __name__ == "__main__":
    sys.exit(main())
