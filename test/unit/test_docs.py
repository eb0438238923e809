"""docs/controllers.md is what the registry says, docs/parameters.md what the settings tables
say (regenerate both with `make docs`)."""

import os

from torque_control import settings, trajectory_settings
from torque_control.laws import _catalog, law_names
from torque_control_runs import parameters_doc
from torque_control_runs.plant_settings import PLANT

DOCS = os.path.join(os.path.dirname(__file__), "..", "..", "docs")


def read(name: str) -> str:
    with open(os.path.join(DOCS, name), encoding="utf-8") as f:
        return f.read()


def test_controllers_doc_is_generated_from_the_registry():
    assert read("controllers.md") == _catalog.markdown(), \
        "docs/controllers.md is stale: run `make docs`"


def test_every_registered_law_is_documented():
    text = _catalog.markdown()
    assert all(f"## `{name}`" in text for name in law_names())


def test_parameters_doc_is_generated_from_the_settings():
    assert read("parameters.md") == parameters_doc.markdown(), \
        "docs/parameters.md is stale: run `make docs`"


def test_every_setting_is_documented_once_per_node():
    sections = parameters_doc.markdown().split("\n## ")
    for title, table in (("controller", settings.CONTROLLER), ("plant", PLANT),
                         ("trajectory", trajectory_settings.TRAJECTORY)):
        (text,) = [s for s in sections if s.startswith(title)]
        assert all(text.count(f"| `{s.name}` |") == 1 for s in table), title
