"""docs/claims.md is current: it was generated (`make docs`) from the sources it depends on.

Measuring every run takes minutes, so this test checks the fingerprint of the inputs the file
was measured with (`claims.fingerprint`: the sources the runs depend on and the library
versions) and the file's shape; the figures themselves come only from `claims.py`'s runs."""

import os
import re

import claims

DOC = os.path.join(claims.ROOT, "docs", "claims.md")


def read():
    with open(DOC, encoding="utf-8") as f:
        return f.read()


def test_claims_doc_matches_its_inputs():
    found = re.search(r"<!-- inputs: ([0-9a-f]{64}) -->", read())
    assert found, "docs/claims.md has no inputs fingerprint: run `make docs`"
    assert found.group(1) == claims.fingerprint(), \
        "docs/claims.md is stale (the laws, the design, the plant or the arms changed): " \
        "run `make docs`"


def test_claims_doc_covers_every_law_arm_and_scenario():
    from torque_control.laws import law_names

    text = read()
    header = next(line for line in text.splitlines() if line.startswith("| law | iiwa nominal"))
    assert header.count("|") - 2 == len(claims.ARMS) * len(claims.SCENARIOS)
    for law in law_names():
        assert re.search(rf"^\| {law} \|", text, re.M), f"{law} has no row"
    total = len(law_names()) * len(claims.ARMS) * len(claims.SCENARIOS)
    assert re.search(rf"\b\d+ of {total} runs ran\.", text)
