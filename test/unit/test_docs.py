"""docs/controllers.md is what the registry says (regenerate with `make docs`)."""

import os

from torque_control.laws import _catalog, law_names

DOC = os.path.join(os.path.dirname(__file__), "..", "..", "docs", "controllers.md")


def test_controllers_doc_is_generated_from_the_registry():
    with open(DOC, encoding="utf-8") as f:
        assert f.read() == _catalog.markdown(), "docs/controllers.md is stale: run `make docs`"


def test_every_registered_law_is_documented():
    text = _catalog.markdown()
    assert all(f"## `{name}`" in text for name in law_names())
