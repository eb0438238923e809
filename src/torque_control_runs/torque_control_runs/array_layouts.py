"""What each Float64MultiArray of a run holds, in its `layout.dim` (ROS-free): every dimension's
`label` lists the names of its entries, comma-separated, in data order, so a reader (Foxglove's
Raw Messages panel, a script) sees which value is which joint. The live nodes and the sim
recording write the same layouts (docs/recordings.md).

- commands: one dim, label "<joint_1>,...,<joint_n>", size n, stride n;
- tracking error: dim 0 "e,ed" (size 2, stride 2n), dim 1 the joint names (size n, stride n);
- parameter estimates pi^: dim 0 the joint names (size n, stride 10n), dim 1 pinocchio's ten
  dynamic parameters of the body each joint moves (size 10, stride 10), "m,mc_x,...,I_zz".
Strides follow std_msgs/MultiArrayLayout: dim[i].stride = the product of the sizes from i on.
"""

from __future__ import annotations

# pinocchio's Inertia.toDynamicParameters order: mass, first moments, rotational inertia
# about the joint frame's origin
DYNAMIC_PARAMETERS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz",
                      "I_zz")
ERROR_PARTS = ("e", "ed")


def _names(names) -> str:
    return ",".join(names)


def command_blocks(joints) -> tuple[tuple[str, int], ...]:
    """(label, size) of each dimension of a command: one torque per joint."""
    return ((_names(joints), len(joints)),)


def error_blocks(joints) -> tuple[tuple[str, int], ...]:
    """e = q_d - q, then ed = v_d - v, each in joint order."""
    return ((_names(ERROR_PARTS), 2), (_names(joints), len(joints)))


def estimate_blocks(joints, size: int) -> tuple[tuple[str, int], ...]:
    """pi^: ten dynamic parameters per joint's body (any other size: one unnamed dim)."""
    if size == len(DYNAMIC_PARAMETERS) * len(joints):
        return ((_names(joints), len(joints)), (_names(DYNAMIC_PARAMETERS), 10))
    return (("pi_hat", size),)


def dims(blocks) -> list[tuple[str, int, int]]:
    """(label, size, stride) per dimension, strides as MultiArrayLayout defines them."""
    out, stride = [], 1
    for label, size in reversed(tuple(blocks)):
        stride *= size
        out.append((label, size, stride))
    return out[::-1]


def layout(blocks) -> dict:
    """A std_msgs/MultiArrayLayout as a plain dict (for the MCAP writer)."""
    return {"dim": [{"label": label, "size": size, "stride": stride}
                    for label, size, stride in dims(blocks)], "data_offset": 0}


def labels(dim) -> list[list[str]]:
    """The names of each dimension's entries, from a decoded layout's `dim`."""
    return [d.label.split(",") if d.label else [] for d in dim]
