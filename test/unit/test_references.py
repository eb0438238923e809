"""Every reference in code and docs points inside the repository: "docs/math.md section N"
names a section that docs/math.md has, nothing cites a MATH.md or a shared/ folder that a
clone does not have, and every relative markdown link of README.md and docs/*.md resolves to
a file (and heading) of the repository."""

from __future__ import annotations

import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
MATH = os.path.join(ROOT, "docs", "math.md")
SCANNED_DIRS = ("src", "test", "docs", "scripts", "config", "docker", "requirements")
SCANNED_TOP = ("README.md", "Makefile")
TEXT_SUFFIXES = (".py", ".md", ".txt", ".yaml", ".yml", ".sh", ".cfg", ".toml", ".json")
SKIP_DIRS = {"__pycache__", "fixtures"}  # fixtures: binary recordings and their generator's data
OUTSIDE = re.compile(r"MATH\.md|shared/reference|\.\./shared")
SECTION_REF = re.compile(r"docs/math\.md,? (?:section )?(\d+)")
LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")


def scanned_files() -> list[str]:
    """Repository-relative paths of the text files of code, tests, docs and configuration."""
    out = [name for name in SCANNED_TOP if os.path.isfile(os.path.join(ROOT, name))]
    for top in SCANNED_DIRS:
        for base, dirs, files in os.walk(os.path.join(ROOT, top)):
            dirs[:] = [d for d in dirs if d not in SKIP_DIRS and not d.startswith(".")]
            out += [os.path.relpath(os.path.join(base, f), ROOT) for f in files
                    if f.endswith(TEXT_SUFFIXES) or f == "Dockerfile"]
    return sorted(out)


def read(relpath: str) -> str:
    with open(os.path.join(ROOT, relpath), encoding="utf-8") as f:
        return f.read()


def math_sections() -> set[int]:
    return {int(m) for m in re.findall(r"^## (\d+)\. ", read("docs/math.md"), re.M)}


def slug(heading: str) -> str:
    """GitHub's anchor of a markdown heading."""
    text = re.sub(r"[^\w\- ]", "", heading.strip().lower())
    return text.replace(" ", "-")


def anchors(relpath: str) -> set[str]:
    return {slug(h) for h in re.findall(r"^#+ (.+)$", read(relpath), re.M)}


def test_docs_math_keeps_the_section_numbers_code_cites():
    assert math_sections() >= set(range(1, 8)), sorted(math_sections())


def test_no_reference_points_outside_the_repository():
    stale = [f"{path}: {m.group(0)}" for path in scanned_files()
             if path != "test/unit/test_references.py"
             for m in OUTSIDE.finditer(read(path))]
    assert not stale, "cite docs/math.md (section N) instead:\n" + "\n".join(stale)


def test_every_cited_section_exists():
    sections, cited = math_sections(), 0
    for path in scanned_files():
        for m in SECTION_REF.finditer(read(path)):
            cited += 1
            assert int(m.group(1)) in sections, f"{path}: {m.group(0)}: no such section"
    assert cited >= 3  # torque_qp, bounds, test_theory at least


def markdown_files() -> list[str]:
    return ["README.md"] + sorted(os.path.join("docs", f) for f in os.listdir(
        os.path.join(ROOT, "docs")) if f.endswith(".md"))


@pytest.mark.parametrize("doc", markdown_files())
def test_markdown_links_resolve_inside_the_repository(doc):
    for m in LINK.finditer(read(doc)):
        target = m.group(1) or m.group(2)
        if re.match(r"^[a-z]+:", target):  # http:, https:, mailto: are not files
            continue
        file_part, _, anchor = target.partition("#")
        resolved = (os.path.normpath(os.path.join(ROOT, os.path.dirname(doc), file_part))
                    if file_part else os.path.join(ROOT, doc))
        assert os.path.commonpath([resolved, ROOT]) == ROOT, f"{doc}: {target} leaves the repo"
        assert os.path.exists(resolved), f"{doc}: {target} does not exist"
        if anchor and resolved.endswith(".md"):
            assert anchor in anchors(os.path.relpath(resolved, ROOT)), f"{doc}: {target}"


def test_the_link_check_sees_links():
    """The architecture doc links docs/math.md: the link pattern finds it."""
    links = [m.group(1) for m in LINK.finditer(read("docs/architecture.md"))]
    assert "math.md" in links
