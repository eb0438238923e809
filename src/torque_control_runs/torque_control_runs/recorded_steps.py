"""The step stream's output (ROS-free): a control `Step` as recorded (state, command,
reference, the events before it), a located `Loss`, and a pass's `StreamStats`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .contract import COMMAND_TOPIC, REFERENCE_TOPIC
from .recorded_messages import read_array


@dataclass
class Step:
    stamp_ns: int
    q: np.ndarray | None            # None: a hole (the state is lost, not recoverable)
    v: np.ndarray | None
    tau: np.ndarray | None          # recorded command [N m]; None: lost
    reference: tuple | None         # recorded (q_d, v_d, a_d); None: lost
    state_data: bytes | None        # the recorded JointState (CDR); None: rebuilt or lost
    # before this step: ("trajectory", msg, CDR), ("parameters", {name: value}, None) from
    # /parameter_events (placed by the replay), ("applied", {name: value}, None) from the
    # controller's ~/applied_parameters (exactly here)
    events: list = field(default_factory=list)
    estimate_message: object = None  # the recorded pi^ after this step: (Channel, CDR),
    #                                  decoded on use
    sequence: int = 0

    @property
    def estimate(self) -> np.ndarray | None:
        """The recorded pi^ after this step, or None."""
        m = self.estimate_message
        if m is not None and not isinstance(m, np.ndarray):
            m = self.estimate_message = read_array(*m)
        return m


@dataclass
class Loss:
    topic: str
    sequence: int        # the publisher's number of the lost message (= the step)
    t: float | None      # [s] stamp of the step it belonged to, where known
    what: str

    def line(self) -> str:
        at = f"t = {self.t:.3f} s" if self.t is not None else "t unknown"
        return f"{self.topic} #{self.sequence} ({at}): {self.what}"


@dataclass
class StreamStats:
    steps: int = 0
    reconstructed: int = 0       # states rebuilt from the tracking error
    inferred: int = 0            # steps whose reference was lost, state found by stamp
    holes: int = 0               # steps without any state
    trailing: int = 0            # commands at the end whose reference was not recorded
    losses: list = field(default_factory=list)
    references: int = 0

    @property
    def unpaired(self) -> int:
        """Commands or references recorded without their companion."""
        return sum(1 for loss in self.losses if loss.topic in (COMMAND_TOPIC,
                                                               REFERENCE_TOPIC))

