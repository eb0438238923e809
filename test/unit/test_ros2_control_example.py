"""config/ros2_control_example.yaml's ros2_control side (commented: the robot's
controller_manager reads it, not this package) is valid YAML and matches the controller's
section: a forward_command_controller/ForwardCommandController on the effort interface
(`joints` and `interface_name` are its required parameters in ros2_controllers), whose
/<name>/commands is the controller's command_topic and whose `joints` are its
command_joints."""

import os

import yaml

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
CONFIG = os.path.join(ROOT, "config", "ros2_control_example.yaml")


def _commented_side() -> dict:
    """The commented block from `# controller_manager:` to the first shell line."""
    lines, inside = [], False
    with open(CONFIG, encoding="utf-8") as f:
        for line in f:
            text = line.rstrip("\n")
            inside = inside or text == "# controller_manager:"
            if inside and text.startswith("#   ros2 "):
                break
            if inside:
                lines.append(text[2:] if text.startswith("# ") else text[1:])
    return yaml.safe_load("\n".join(lines))


def test_the_ros2_control_side_is_a_forward_command_controller_on_effort():
    controller = yaml.safe_load(open(CONFIG, encoding="utf-8"))["controller"]["ros__parameters"]
    side = _commented_side()
    name = controller["command_topic"].strip("/").split("/")[0]
    assert controller["command_topic"] == f"/{name}/commands"
    manager = side["controller_manager"]["ros__parameters"]
    assert manager[name]["type"] == "forward_command_controller/ForwardCommandController"
    assert manager["joint_state_broadcaster"]["type"] == \
        "joint_state_broadcaster/JointStateBroadcaster"
    effort = side[name]["ros__parameters"]
    assert effort["interface_name"] == "effort"
    assert effort["joints"] == controller["command_joints"]
