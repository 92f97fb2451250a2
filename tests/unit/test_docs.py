"""The project documents itself: no file points outside the repository for its design
notes, and every pointer into ``docs/design.md`` names a section that exists.

A user who clones the project has only the repository. The design notes live in
``docs/design.md``; references to them read "docs/design.md section N" (or
"sections N and M", "sections N-M").
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOTES = ROOT / "docs" / "design.md"

# spelled in pieces so that this file does not match itself
FORBIDDEN = ("DES" + "IGN" + ".md", ".." + "/shared", "/work" + "/shared", "ENV_" + "NOTES")
SCANNED_DIRS = ("morphgym", "tests", "bench", "scripts", "docs")
SCANNED_FILES = ("README.md", "pyproject.toml", "Makefile")
TEXT_SUFFIXES = {".py", ".md", ".toml", ".txt", ".cfg", ".yml", ".yaml", ".rst", ".json"}

# "docs/design.md section 5", "docs/design.md, sections 5 and 6", "... sections 4-5";
# a docstring or comment may wrap between the parts
_WRAP = r"[\s#*>`\"']+"
REF = re.compile(
    r"docs/design\.md`?,?" + _WRAP + r"sections?" + _WRAP
    + r"(\d+(?:\s*(?:-|,|and|to)\s*\d+)*)"
)  # fmt: skip
HEADING = re.compile(r"^## (\d+)\. \S", re.MULTILINE)


def project_files() -> list[Path]:
    files = [ROOT / f for f in SCANNED_FILES if (ROOT / f).is_file()]
    for d in SCANNED_DIRS:
        for p in sorted((ROOT / d).rglob("*")):
            if p.is_file() and p.suffix in TEXT_SUFFIXES and "__pycache__" not in p.parts:
                files.append(p)
    return files


def forbidden_hits(text: str) -> list[str]:
    return [s for s in FORBIDDEN if s in text]


def section_refs(text: str) -> list[tuple[str, list[int]]]:
    """(matched text, section numbers) of every docs/design.md section reference."""
    out = []
    for m in REF.finditer(text):
        nums = [int(x) for x in re.findall(r"\d+", m.group(1))]
        if "-" in m.group(1) or " to " in m.group(1):  # a range: every section in it
            nums = list(range(min(nums), max(nums) + 1))
        out.append((m.group(0), nums))
    return out


def design_sections() -> set[int]:
    return {int(n) for n in HEADING.findall(NOTES.read_text(encoding="utf-8"))}


def test_design_notes_exist_with_numbered_sections():
    secs = design_sections()
    assert secs, "docs/design.md has no '## N. Title' sections"
    assert secs == set(range(1, max(secs) + 1)), f"section numbers not 1..N: {sorted(secs)}"


def test_scanner_catches_what_it_should():
    """The checks below can fail: planted references are found, good ones parsed."""
    assert forbidden_hits("see " + ".." + "/sha" + "red/" + "DES" + "IGN.md section 5")
    assert not forbidden_hits("a shared 2-core machine; docs/design.md section 5")
    text = (
        "docs/design.md section 6; (docs/design.md sections 5 and 6)\n"
        "    # see docs/design.md\n    # section 9\n docs/design.md sections 4-6"
    )
    assert [n for _, n in section_refs(text)] == [[6], [5, 6], [9], [4, 5, 6]]


@pytest.mark.parametrize("path", project_files(), ids=lambda p: str(p.relative_to(ROOT)))
def test_no_reference_outside_the_repository(path):
    hits = forbidden_hits(path.read_text(encoding="utf-8", errors="replace"))
    assert not hits, f"{path.relative_to(ROOT)} refers to {hits}: point to docs/design.md"


def test_design_section_references_exist():
    secs = design_sections()
    bad, n_refs = [], 0
    for path in project_files():
        for text, nums in section_refs(path.read_text(encoding="utf-8", errors="replace")):
            n_refs += 1
            missing = [n for n in nums if n not in secs]
            if missing:
                bad.append(f"{path.relative_to(ROOT)}: {text!r} (no section {missing})")
    assert n_refs > 0, "no docs/design.md section references found: is the pattern right?"
    assert not bad, "references to missing sections:\n" + "\n".join(bad)
