"""A recording's steps read in a forked child process (ROS-free) and handed over in
batches: on two cores the replay computes while the next steps are decompressed, decoded
and paired (the reading was a fifth of a replay's time).

A batch is a few numpy blocks (stamps, numbers; q, v, tau, q_d, v_d, a_d of each whole step;
the recorded estimates, decoded by the child) and the rare rest as objects (events, steps
with a lost or odd-sized part). The pipe holds a batch or two, so memory stays flat. The
steps are those of `Recording.iter_steps`, but for `state_data` (None: the offline replay
sends no states). After the last step the recording's `truncated`, `stats`, `types`,
`counts` are the child's pass's; an error of the pass is raised where it happened.
"""

from __future__ import annotations

import importlib
import os
import pickle
import signal
import threading
from multiprocessing import get_context

import numpy as np

from torque_control.errors import TorqueControlError

from .step_stream import Step

BATCH = 256  # steps per hand-over


def available() -> bool:
    """More than one core to run on, and no other Python thread (a fork copies only the
    calling thread: a lock another thread holds stays taken in the child; a process with
    an rclpy node spinning beside it, as the tests' probe, reads here): the command-line
    replay and report. Else the reading stays in this process."""
    return len(os.sched_getaffinity(0)) > 1 and threading.active_count() == 1


def steps(recording):
    """The steps of `recording.iter_steps()`, read by a child process."""
    context = get_context("fork")  # the loaded modules and the model come along
    receive, send = context.Pipe(duplex=False)
    child = context.Process(target=_read_into, args=(recording, send, receive), daemon=True)
    child.start()
    send.close()
    n = recording.model.n
    try:
        while True:
            try:
                kind, value = receive.recv()
            except EOFError:  # it died without a word (killed)
                child.join()
                raise TorqueControlError(f"{recording.path}: the step reader ended with exit "
                                         f"code {child.exitcode}") from None
            if kind == "steps":
                yield from _unpacked(value, n)
            elif kind == "end":
                recording.truncated, recording.stats, recording.types, recording.counts = \
                    value
                return
            else:
                raise rebuilt(value)
    finally:  # also when the replay stops early: the reader is not waited for
        receive.close()
        if child.is_alive():
            child.terminate()
        child.join()


def _read_into(recording, pipe, parents_end) -> None:
    # the copy of the reading end closed: when the parent is gone, a send fails (EPIPE)
    # instead of waiting forever (holding the parent's stdout open)
    parents_end.close()
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's; it ends this
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    n = recording.model.n
    try:
        batch = []
        for step in recording.iter_steps():
            batch.append(step)
            if len(batch) == BATCH:
                pipe.send(("steps", _packed(batch, n)))
                batch = []
        if batch:
            pipe.send(("steps", _packed(batch, n)))
        message = ("end", (recording.truncated, recording.stats, recording.types,
                           recording.counts))
    except BaseException as exc:  # raised by the parent, at this point of the steps
        message = ("error", portable(exc))
    send_last(pipe, message)


def send_last(pipe, message) -> None:
    """A child's last message; a parent that is gone already (an error of its own) is not
    an error of the child's (no traceback on the command's stderr)."""
    try:
        pipe.send(message)
        pipe.close()
    except OSError:  # EPIPE: nobody reads any more
        pass


def portable(exc: BaseException) -> tuple:
    """An exception as another process rebuilds it (`rebuilt`): itself where it pickles
    back, else its class, args and attributes (mcap's CRCValidationError's __init__ wants
    other arguments than its args), else a RuntimeError with its line."""
    try:
        pickle.loads(pickle.dumps(exc))
        return ("exception", exc)
    except Exception:
        pass
    parts = (type(exc).__module__, type(exc).__qualname__, exc.args, dict(vars(exc)))
    try:
        pickle.loads(pickle.dumps(parts))
        return ("parts", parts)
    except Exception:
        return ("exception", RuntimeError(f"{type(exc).__name__}: {exc}"))


def rebuilt(portable_exc: tuple) -> BaseException:
    kind, value = portable_exc
    if kind == "exception":
        return value
    module, name, args, attributes = value
    cls = getattr(importlib.import_module(module), name)
    exc = cls.__new__(cls)
    exc.args = args
    exc.__dict__.update(attributes)
    return exc


def _whole(step: Step, shape: tuple) -> bool:
    return (step.q is not None and step.tau is not None and step.reference is not None
            and step.q.shape == step.v.shape == step.tau.shape == step.reference[0].shape
            == step.reference[1].shape == step.reference[2].shape == shape)


def _packed(batch: list, n: int) -> tuple:
    """(stamps, numbers, values (6, W, n) of the W whole steps (q, v, tau, q_d, v_d, a_d),
    their estimates (W, p) or None, events {k: list}, the others {k: Step}), k the place
    in the batch: the whole steps' arrays in blocks, the others as they are."""
    whole = [s for s in batch if _whole(s, (n,))]
    estimates = [s.estimate for s in whole]  # decoded here: the channel is the child's
    sizes = {e.size for e in estimates if e is not None}
    block = None
    if len(sizes) == 1 and all(e is not None for e in estimates):
        block = np.stack(estimates)
    elif sizes:  # with and without estimates (a law switch): those with them as objects
        whole = [s for s, e in zip(whole, estimates) if e is None]
    values = np.stack([np.stack([s.q for s in whole]), np.stack([s.v for s in whole]),
                       np.stack([s.tau for s in whole]),
                       *(np.stack([s.reference[i] for s in whole]) for i in range(3))]) \
        if whole else np.empty((6, 0, n))
    regular, odd, events = {id(s) for s in whole}, {}, {}
    for k, s in enumerate(batch):
        if id(s) not in regular:
            s.estimate_message, s.state_data = s.estimate, None
            odd[k] = s
        elif s.events:
            events[k] = s.events
    return (np.array([s.stamp_ns for s in batch], dtype=np.int64),
            np.array([s.sequence for s in batch], dtype=np.int64), values, block, events,
            odd)


def _unpacked(batch: tuple, n: int):
    stamps, numbers, values, estimates, events, odd = batch
    rows = zip(*values, *(() if estimates is None else (estimates,)))
    for k, (stamp, number) in enumerate(zip(stamps.tolist(), numbers.tolist())):
        step = odd.get(k)
        if step is None:
            q, v, tau, q_d, v_d, a_d, *estimate = next(rows)
            step = Step(stamp, q, v, tau, (q_d, v_d, a_d), None, events.get(k) or [],
                        estimate[0] if estimate else None, number)
        yield step
