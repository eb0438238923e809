"""The realtime plant's stepping (see `plant_node`'s docstring): the steps on their own
thread, asleep until each is due on the wall-clock schedule; a step whose command is stale
waits for the answer (`stale_command` wait, up to `max_wait`) or holds; a late tick takes at
most `max_catch_up` steps and the schedule restarts there. `RealtimeSteps` is a part of
`PlantNode`: it uses the node's plant, command, hold, counts and logger.
"""

from __future__ import annotations

import threading
import time

from . import plant_status


class RealtimeSteps:
    """The realtime mode of `PlantNode` (`start_schedule` from its constructor)."""

    def start_schedule(self, dt: float) -> None:
        """The schedule's state, the step thread (started by `run_steps`) and the timer
        that raises the thread's error in the executor."""
        self.dt = dt
        self.steps_due_from = None  # the wall-clock schedule: step k at + k dt
        self.steps_taken = 0
        self.schedule = plant_status.Schedule(self.dt)  # measured by the plant itself
        self._command_lock = threading.Lock()  # on_command (executor) vs the steps
        self._answered = threading.Event()  # a command came (wakes a waiting step)
        self._waiting = False  # the next step waits for an answer (counted once)
        self._wait_started = 0.0
        self._wait_ran_out = False  # holds, not waits, until a fresh command is applied
        self._stop = threading.Event()
        self._stepper = threading.Thread(target=self._run_schedule, name="plant steps",
                                         daemon=True)
        self._step_error = None
        self.create_timer(0.1, self._check_steps)

    def take_command(self, tau, state_ns) -> None:
        """A command from the executor: the three together, the step thread judges them
        as one; a waiting step wakes."""
        with self._command_lock:
            self.command, self.command_time, self.command_state_ns = (
                tau, time.monotonic(), state_ns)
        self._answered.set()

    def stop_schedule(self) -> None:
        self._stop.set()
        self._stepper.join(timeout=1.0)

    def _run_schedule(self) -> None:
        """Realtime: the steps on their own thread, asleep until the next step is due
        (clock_nanosleep), instead of an executor timer, whose callback waits behind the
        executor's other work (commands, /diagnostics) and its wait set."""
        try:
            while not self._stop.is_set():
                due = (time.monotonic() if self.steps_due_from is None else
                       self.steps_due_from + self.steps_taken * self.dt)
                delay = due - time.monotonic()
                if delay > 0.0:
                    time.sleep(delay)
                with self._command_lock:
                    self._answered.clear()
                    waiting = self._waits()
                    if not waiting:
                        self.realtime_tick()
                if waiting:  # until the answer comes, or a step later to look again
                    self._answered.wait(self.dt)
        except Exception as exc:  # raised in the executor (`_check_steps`) unless stopping
            if self.context.ok() and not self._stop.is_set():
                self._step_error = exc

    def _check_steps(self) -> None:
        if self._step_error is not None:
            raise self._step_error

    def _waits(self) -> bool:
        """Whether the next step waits for the answer to a newer state (`stale_command`):
        up to max_wait per wait; after a wait ran out, the steps hold until a fresh command
        is applied (a controller that keeps answering old states does not stop sim time)."""
        self.tick_state_ns = self.state_ns
        if self._wait_ran_out or not (self.wait_for_answer and self._stale()):
            self._waiting = False
            return False
        now = time.monotonic()
        if self._waiting and now - self._wait_started > self.max_wait:
            self._waiting, self._wait_ran_out = False, True
            self.get_logger().warn(f"no answer within max_wait {self.max_wait:g} s: holding "
                                   "the arm until a fresh command comes")
            return False
        if not self._waiting:
            self._waiting, self._wait_started = True, now
            self.counts["waited"] += 1
            if self._wait_log.due():
                self.get_logger().warn(
                    f"waiting for the controller: the latest command answers the state of "
                    f"{(self.state_ns - self.command_state_ns) * 1e-6:.0f} ms ago "
                    f"(command_max_age {self.command_max_age_ns * 1e-9:g} s); "
                    f"{self.counts['waited']} of {self.counts['steps']} steps waited so far")
        return True

    def realtime_tick(self) -> None:
        """The steps due by now on the wall-clock schedule: one, or after a late wake-up
        the ones missed while they are at most `max_catch_up` (default 1: none); further
        behind, the schedule restarts at this tick and sim time falls behind wall time."""
        # Step k is due at steps_due_from + k dt (the step thread wakes then); a tick before
        # the next step's due time moves the schedule there, so a step's lateness is its
        # wake-up's jitter plus the steps before it.
        now = time.monotonic()
        if self.steps_due_from is None or now < self.steps_due_from + self.steps_taken * self.dt:
            self.steps_due_from = now - self.steps_taken * self.dt
        due = int((now - self.steps_due_from) / self.dt) + 1 - self.steps_taken
        due_at = self.steps_due_from + self.steps_taken * self.dt  # the next step's
        if due > self.max_catch_up:  # too far behind: restart the schedule at this tick
            self.schedule.restart(due - 1)
            self.steps_due_from = now - self.steps_taken * self.dt
            due = 1  # its lateness is still taken against when it was due (due_at)
        # Catch-up steps follow each other at once: the controller cannot answer the states
        # between them, so a command's age is taken against the state this tick started from
        self.tick_state_ns = self.state_ns
        for k in range(due):
            if k:
                due_at = self.steps_due_from + self.steps_taken * self.dt
            self.steps_taken += 1
            self.realtime_step()
            self.schedule.step(now - due_at, time.monotonic() - due_at)
            now = time.monotonic()

    def realtime_step(self) -> None:
        self.counts["steps"] += 1
        _, q, v = self.plant.state()
        why = self._why_hold()
        if why is None:
            self.counts["applied"] += 1
            self.held = None
            self._wait_ran_out = False
            self.step(self.command)
            return
        self.counts[why] += 1
        if why == "timeout" and not self.holding:
            self.holding = True
            if not self._wait_ran_out:  # (else its warning named the cause)
                self.get_logger().warn(
                    f"no command for {self.command_timeout} s: holding the arm (gravity "
                    f"compensation + stiffness {self.hold.kp:g} 1/s^2, damping "
                    f"{self.hold.kd:g} 1/s)")
        elif why == "stale" and self._stale_log.due():
            self.get_logger().warn(
                f"holding: the latest command answers the state of "
                f"{(self.state_ns - self.command_state_ns) * 1e-6:.0f} ms ago (command_max_age"
                f" {self.command_max_age_ns * 1e-9:g} s); {self.counts['stale']} of "
                f"{self.counts['steps']} steps held so far")
        if self.held is None:
            self.hold.start(q)  # around where the arm is when the hold begins
        self.held = why
        self.step(self.hold.torque(q, v))

    def _why_hold(self) -> str | None:
        """None when the latest command is fresh (see the module docstring), else why not."""
        if time.monotonic() - self.command_time > self.command_timeout:
            return "timeout"
        return "stale" if self._stale() else None

    def _stale(self) -> bool:
        """The latest command answers a state more than command_max_age older than the
        tick's."""
        return self.command_state_ns is not None and not (
            0 <= self.tick_state_ns - self.command_state_ns <= self.command_max_age_ns)
