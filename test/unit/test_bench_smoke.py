"""`torque-control bench` keeps running (speed itself is measured by `make bench`, not here)."""

import json
import subprocess


def test_compute_section_writes_markdown_and_json(tmp_path):
    md, js = tmp_path / "b.md", tmp_path / "b.json"
    result = subprocess.run(["torque-control", "bench", "--only", "compute", "--steps", "100",
                             "--markdown", str(md), "--json", str(js)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    data = json.loads(js.read_text())
    laws = {row["law"] for row in data["compute"]["laws"]}
    from torque_control.laws import law_names
    assert laws == set(law_names())
    assert all(row["p99_us"] > 0 for row in data["compute"]["laws"])
    assert "## 1. Control-step compute time" in md.read_text()
    own = data["compute"]["own_runs"]["laws"]  # the adaptive laws on their own payload run
    assert {row["law"] for row in own} == {"adaptive_inverse_dynamics", "passivity_adaptive"}
    assert all(row["p99_us"] > 0 and row["repairs"] >= 0 for row in own)
    assert "own closed-loop payload run" in md.read_text()


def test_the_timer_floor_is_measured_in_a_child_process():
    """The real-time section's limit: a bare thread's wake-ups against 1 ms deadlines."""
    from torque_control_ros.bench import timer_floor

    floor = timer_floor.run(0.3, priority=0)
    assert floor["policy"] == "normal" and floor["periods"] == 300
    assert 0.0 <= floor["late_p50_us"] <= floor["late_p99_us"] <= floor["late_max_us"]
    assert 0.0 <= floor["too_late_percent"] <= 100.0
    # busy for the whole period, every wake-up after the first is too late to finish
    busy = timer_floor.run(0.1, priority=0, work=2e-3)
    assert busy["too_late_percent"] > 90.0
