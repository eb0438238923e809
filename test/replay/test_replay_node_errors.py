"""The `replay` node on a file it cannot read: one line and exit 2, whether the reader finds it
at the start (not MCAP, missing, a directory) or while the steps stream (a damaged chunk)."""

import os
import shutil
import subprocess

import pytest
from mcap.reader import make_reader

FIXTURE = os.path.join(os.path.dirname(__file__), "..", "fixtures", "pd_gravity.mcap")


def damaged(tmp_path) -> str:
    """The fixture with bytes inside its middle chunk's compressed records changed (its
    decompression or CRC fails; the summary, read at the start, is intact)."""
    with open(FIXTURE, "rb") as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    middle = chunks[len(chunks) // 2]
    data = bytearray(open(FIXTURE, "rb").read())
    at = middle.chunk_start_offset + middle.chunk_length // 2
    data[at:at + 64] = bytes(64)
    path = tmp_path / "damaged.mcap"
    path.write_bytes(bytes(data))
    return str(path)


@pytest.mark.parametrize("case", ["damaged chunk", "not mcap", "missing", "directory"])
def test_each_unreadable_file_is_one_line(ros_env, tmp_path, case):
    path = {"damaged chunk": lambda: damaged(tmp_path),
            "not mcap": lambda: str(tmp_path / "x.mcap") if (tmp_path / "x.mcap").write_bytes(
                os.urandom(4096)) else "",
            "missing": lambda: str(tmp_path / "nothing.mcap"),
            "directory": lambda: str(tmp_path)}[case]()
    out = subprocess.run([shutil.which("replay", path=ros_env["PATH"]), path], env=ros_env,
                         capture_output=True, text=True, timeout=120)
    lines = [line for line in out.stderr.splitlines() if line.strip()]
    assert out.returncode == 2, out.stderr
    assert len(lines) == 1 and "Traceback" not in out.stderr, out.stderr
    assert path in lines[0]
