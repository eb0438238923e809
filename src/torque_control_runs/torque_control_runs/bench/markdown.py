"""docs/benchmarks.md from the benchmark results: the machine, then each figure beside its limit."""

from __future__ import annotations

import os
import platform


def machine() -> dict:
    cpu = "unknown"
    try:
        with open("/proc/cpuinfo", encoding="ascii", errors="replace") as f:
            cpu = next((line.split(":", 1)[1].strip() for line in f
                        if line.startswith("model name")), cpu)
    except OSError:
        pass
    mem_gib = os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    return {"cpu": cpu, "cores": os.cpu_count(), "memory_gib": round(mem_gib, 1),
            "python": platform.python_version(), "kernel": platform.release(),
            "load_average_1min": os.getloadavg()[0]}


def _table(header: list[str], rows: list[list]) -> list[str]:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return out + [""]


def render(results: dict) -> str:
    m = results["machine"]
    lines = ["# Benchmarks", "",
             "Written by `make bench` (`torque-control bench`); every figure is measured in the "
             "same run as the limit beside it. Absolute times on a shared 2-core machine are "
             "noisy: read the ratios.", "",
             f"Machine: {m['cpu']}, {m['cores']} cores, {m['memory_gib']} GiB, Python "
             f"{m['python']}, Linux {m['kernel']}, load average at start "
             f"{m['load_average_1min']:.2f}.",
             ""]
    if "compute" in results:
        c = results["compute"]
        lines += [f"## 1. Control-step compute time ({c['steps']} steps of a saturating run "
                  "per arm)", "",
                  "Targets: p99 <= 50x one pinocchio RNEA call's p99 without the torque QP, "
                  "<= 100x with it, the RNEA call timed on the same states in the same run. "
                  f"Each sequence is timed {c.get('passes', 1)} times (a fresh law each "
                  "time); a step's time is its minimum over the passes (its own cost: the "
                  "host's interruptions rarely hit the same step twice), for the RNEA call "
                  "and the laws alike. \"raw p99\" is the median of the passes' own p99s. "
                  "Repairs / frozen: the adaptive laws' certificate refusals and steps whose "
                  "tracking gradient was frozen (the states are another law's: its command "
                  "was not applied), in one pass:"]
        lines += [f"- {arm}: RNEA p50 {r['p50_us']:.1f} us, p99 {r['p99_us']:.1f} us (median "
                  "of the passes before each law: "
                  f"{', '.join(f'{p:.1f}' for p in r.get('p99_us_passes', []))} us) "
                  f"(targets: p99 <= {50 * r['p99_us']:.0f} us without QP, "
                  f"<= {100 * r['p99_us']:.0f} us with)" for arm, r in c["rnea"].items()]
        lines += [""]
        rows = []
        for r in c["laws"]:
            adaptive = f"{r['repairs']} / {r['frozen_steps']}" if "repairs" in r else ""
            rows.append([r["robot"], r["law"], r["qp"], f"{r['p50_us']:.1f}",
                         f"{r['p99_us']:.1f}", f"{r.get('cpu_p99_us', float('nan')):.1f}",
                         f"{r.get('raw_p99_us', float('nan')):.1f}", adaptive,
                         f"{c['rnea'][r['robot']]['p99_us']:.1f}",
                         f"{r['p99_over_rnea_p99']:.0f}x",
                         f"p99 <= {r['target_ratio']:.0f}x RNEA p99",
                         "yes" if r["met"] else "**no**"])
        lines += _table(["arm", "law", "torque QP", "p50 [us]", "p99 [us]",
                         "p99 thread CPU [us]", "raw p99 [us]", "repairs / frozen",
                         "RNEA p99 [us]",
                         "p99 / RNEA p99", "target", "met"], rows)
        own = c.get("own_runs")
        if own and own["laws"]:
            lines += [f"The adaptive laws on their own closed-loop {own['scenario']} run "
                      "(the same passes and minima; there the consistency repairs act):", ""]
            lines += _table(
                ["arm", "law", "p50 [us]", "p99 [us]", "raw p99 [us]", "repairs / frozen",
                 "p99 / RNEA p99", "met"],
                [[r["robot"], r["law"], f"{r['p50_us']:.1f}", f"{r['p99_us']:.1f}",
                  f"{r['raw_p99_us']:.1f}", f"{r['repairs']} / {r['frozen_steps']}",
                  f"{r['p99_over_rnea_p99']:.0f}x", "yes" if r["met"] else "**no**"]
                 for r in own["laws"]])
    for key in ("closed_loop", "realtime", "recorder", "replay", "memory", "sweeps"):
        if key in results:
            section = results[key]
            lines += [f"## {section['title']}", ""]
            lines += section.get("text", [])
            if section.get("rows"):
                lines += _table(section["header"], section["rows"])
    lines += ["Why the misses, with the profiles that show it: "
              "[benchmarks_analysis.md](benchmarks_analysis.md) (written by hand for the run "
              "it names).", ""]
    return "\n".join(lines) + "\n"
