"""docs/saturation.md is current (`make docs`): the fingerprint of its inputs (claims.py's and
saturation_claims.py's) matches, one row per arm and law, and claims.md holds its claim rows
(as claims.py copies them)."""

import os
import re

import claims
import saturation_claims

DOC = os.path.join(claims.ROOT, "docs", "saturation.md")


def read(name: str = DOC) -> str:
    with open(name, encoding="utf-8") as f:
        return f.read()


def test_saturation_doc_matches_its_inputs():
    found = re.search(r"<!-- inputs: ([0-9a-f]{64}) -->", read())
    assert found, "docs/saturation.md has no inputs fingerprint: run `make docs`"
    assert found.group(1) == saturation_claims.fingerprint(), \
        "docs/saturation.md is stale: run `make docs`"


def test_saturation_doc_has_every_arm_and_law_and_the_claims():
    from torque_control.laws import law_names

    text = read()
    for arm in saturation_claims.ARMS:
        for law in law_names():
            assert text.count(f"| {arm} | {law} |") == 1, (arm, law)
    rows = saturation_claims.claim_rows(text)
    assert len(rows) == 2 + 3
    summary = read(os.path.join(claims.ROOT, "docs", "claims.md"))
    assert all(row in summary for row in rows), "docs/claims.md: run `make docs`"
