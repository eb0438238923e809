"""Plausibility checks of `torque-control` arguments, as argparse types and path checks.

A number is checked for its type, for being finite and for its range; a path for what the
command does with it (an input must be a readable file, an output's directory must exist
and be writable). Each check raises `argparse.ArgumentTypeError` (argparse names the
argument) or `TorqueControlError`, one line either way.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import struct

from torque_control.errors import TorqueControlError

from .params_file import did_you_mean

MCAP_MAGIC = b"\x89MCAP0\r\n"
_CODECS = ("zstandard", "lz4")  # a damaged chunk's decompressor errors (not imported here)
MAX_SIM_DURATION = 24 * 3600.0  # [s] of sim time: a day at 1 kHz is already 86 M steps
MIN_SIM_DURATION = 1e-3         # [s]: one step of the 1 kHz plant
MAX_SEED = 2**32 - 1            # numpy's legacy seeding range, the narrowest in use
MAX_TOLERANCE = 1e6             # [N m]: above any actuator's torque, so no check at all


def number(lower: float, upper: float = math.inf, lower_inclusive: bool = True,
           unit: str = ""):
    """argparse type: a finite float in [lower, upper] ((lower, upper] if not inclusive)."""
    low = "[" if lower_inclusive else "("
    rule = f"a finite number in {low}{lower:g}, {upper:g}]{' ' + unit if unit else ''}"

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {rule}, got {text!r}") from None
        inside = (value >= lower if lower_inclusive else value > lower) and value <= upper
        if not (math.isfinite(value) and inside):
            raise argparse.ArgumentTypeError(f"expected {rule}, got {text}")
        return value
    parse.__name__ = "number"
    return parse


def integer(lower: int, upper: int):
    """argparse type: an integer in [lower, upper] (no float, no bool spelling)."""
    def parse(text: str) -> int:
        try:
            value = int(text, 10)
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected an integer in [{lower}, {upper}], got {text!r}") from None
        if not lower <= value <= upper:
            raise argparse.ArgumentTypeError(
                f"expected an integer in [{lower}, {upper}], got {value}")
        return value
    parse.__name__ = "integer"
    return parse


def choice(kind: str, valid):
    """argparse type: one of the registry's names; an unknown one lists them."""
    names = tuple(valid)

    def parse(text: str) -> str:
        if text not in names:
            raise argparse.ArgumentTypeError(
                f"unknown {kind} {text!r}{did_you_mean(text, names)}; valid names: "
                f"{', '.join(names)}")
        return text
    parse.__name__ = kind
    return parse


def input_file(path: str, what: str = "a file") -> str:
    """An existing, readable regular file."""
    if not os.path.lexists(path):
        raise TorqueControlError(f"{path}: no such file (expected {what})")
    if os.path.isdir(path):
        raise TorqueControlError(f"{path}: is a directory, expected {what}")
    if not os.path.isfile(path):
        raise TorqueControlError(f"{path}: not a regular file (expected {what})")
    if not os.access(path, os.R_OK):
        raise TorqueControlError(f"{path}: not readable (permission denied)")
    return path


def mcap_file(path: str) -> str:
    """An existing readable file that starts with the MCAP magic."""
    input_file(path, "an MCAP file")
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC:
        what = "empty" if not head else "no MCAP magic at its start"
        raise TorqueControlError(f"{path}: not an MCAP file ({what})")
    return path


def _writable_dir(directory: str, option: str, path: str) -> None:
    if not os.path.isdir(directory):
        raise TorqueControlError(f"{option} {path}: directory {directory} does not exist")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise TorqueControlError(f"{option} {path}: directory {directory} is not writable")


def output_file(path: str, option: str) -> str:
    """A file to write: not a directory, in an existing writable directory."""
    if os.path.isdir(path):
        raise TorqueControlError(f"{option} {path}: is a directory, expected a file name")
    _writable_dir(os.path.dirname(os.path.abspath(path)), option, path)
    if os.path.exists(path) and not os.access(path, os.W_OK):
        raise TorqueControlError(f"{option} {path}: exists and is not writable")
    return path


def output_dir(path: str, option: str) -> str:
    """A directory to write into (created here if missing): not an existing file; its
    parent must exist (a typo in a path does not silently create a tree)."""
    if os.path.exists(path) and not os.path.isdir(path):
        raise TorqueControlError(f"{option} {path}: exists and is not a directory")
    if os.path.isdir(path):
        _writable_dir(path, option, path)
    else:
        _writable_dir(os.path.dirname(os.path.abspath(path)), option, path)
        try:  # what the command would do first: fail here, in its words
            os.mkdir(path)
        except OSError as exc:
            raise TorqueControlError(f"{option} {path}: cannot create the directory: "
                                     f"{exc.strerror}") from None
    return path


def load_checked(path: str, load, *args):
    """`load(path, *args)` of a file checked first (a readable MCAP file); what the reader
    cannot parse is one line naming the file (see `reading`)."""
    mcap_file(path)
    with reading(path):
        return load(path, *args)


@contextlib.contextmanager
def reading(path: str):
    """What the reader cannot parse while the block streams `path` (a damaged chunk: CRC,
    decompression, records that decode into nonsense) is one line naming the file."""
    from mcap.exceptions import McapError

    try:
        yield
    except TorqueControlError:
        raise
    except (McapError, EOFError, struct.error, UnicodeDecodeError, ValueError, KeyError,
            IndexError) as exc:
        raise _corrupted(path, exc) from None
    except Exception as exc:
        if not type(exc).__module__.startswith(_CODECS):
            raise
        raise _corrupted(path, exc) from None


def _corrupted(path: str, exc: Exception) -> TorqueControlError:
    return TorqueControlError(f"{path}: corrupted MCAP run ({type(exc).__name__}: "
                              f"{_first_line(exc)})")


def _first_line(exc: BaseException) -> str:
    lines = [x for x in str(exc).splitlines() if x.strip()]
    return lines[0].strip() if lines else "no detail"
