"""`import pybullet` without its 'pybullet build time: ...' line on stderr (it would be the
first line of every command's output, and of every one-line error)."""

import os
import sys

sys.stderr.flush()
_saved = os.dup(2)
try:
    with open(os.devnull, "w") as _null:
        os.dup2(_null.fileno(), 2)
        import pybullet  # noqa: F401  (cached in sys.modules for the real import)
finally:
    os.dup2(_saved, 2)
    os.close(_saved)
