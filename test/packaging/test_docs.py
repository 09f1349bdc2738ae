# Copyright 2026 The quad_ros authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""The documentation says what the package does, and its links lead somewhere.

* The README's table of nodes and topics, its diagram, and the topic table of
  ``docs/interface.md`` are the node registry's (:mod:`quad_ros.ros.registry`),
  read from it rather than copied.
* Every relative link of ``README.md``, ``ARCHITECTURE.md`` and ``docs/*.md``
  resolves to a file or folder of the repository, and a link to a heading
  (``#anchor``) to a heading of that file.
* The headings the code's comments name exist, and so does every document and
  heading a comment in ``quad_ros/`` or ``config/`` points to.
* No document cites sections of a contract the repository does not carry.
* The README stays a front page: at most 300 lines.
"""

from __future__ import annotations

import re
from collections import Counter
from pathlib import Path

import pytest

from quad_ros.ros import registry

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
ARCHITECTURE = ROOT / "ARCHITECTURE.md"
DOCS = ROOT / "docs"
#: The documents these tests own: the front page, the architecture and the docs
#: folder's own pages (the generated report under docs/report/ is not among them).
DOCUMENTS = [README, ARCHITECTURE, *sorted(DOCS.glob("*.md"))]

#: The level-2 headings other files point to, by document (exact text).
HEADINGS = {
    "docs/model.md": ["The vehicle", "Corrections to the source", "Wind", "Sensors", "Paths"],
    "docs/interface.md": ["Nodes and topics", "QoS", "Time and lockstep", "Outputs"],
    "docs/faults.md": ["Bad input", "Sensor faults"],
    "docs/sweeps.md": ["Many runs"],
    "docs/install.md": ["In a Jazzy workspace", "From a pip venv"],
    "docs/results.md": ["Scenarios", "Tuning"],
    "docs/performance.md": ["quad-ros bench"],
}

FENCE = re.compile(r"^```.*?^```[ \t]*$", re.MULTILINE | re.DOTALL)
INLINE_CODE = re.compile(r"`[^`\n]*`")
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
HEADING = re.compile(r"^(#{1,6})[ \t]+(.+?)[ \t]*#*[ \t]*$", re.MULTILINE)
TICKED = re.compile(r"`([^`]+)`")


def text_of(path: Path) -> str:
    return path.read_text(encoding="utf-8")


def without_fences(text: str) -> str:
    """The Markdown with its fenced code blocks blanked (their lines kept empty)."""
    return FENCE.sub(lambda m: "\n" * m.group(0).count("\n"), text)


def fenced_blocks(text: str) -> list[str]:
    return [m.group(0) for m in FENCE.finditer(text)]


def section(text: str, heading: str) -> str:
    """The text under the level-2 ``heading``, up to the next level-2 heading."""
    lines = text.splitlines()
    start = lines.index(f"## {heading}") + 1
    end = next((i for i in range(start, len(lines)) if lines[i].startswith("## ")), len(lines))
    return "\n".join(lines[start:end])


def table_after(text: str, header: list[str]) -> list[list[str]]:
    """The body rows of the Markdown table whose header row has these cells."""
    lines = without_fences(text).splitlines()
    for i, line in enumerate(lines):
        if line.startswith("|") and cells(line) == header:
            rows = []
            for row in lines[i + 2:]:
                if not row.startswith("|"):
                    break
                rows.append(cells(row))
            return rows
    raise AssertionError(f"no table with the header {header}")


def cells(row: str) -> list[str]:
    return [cell.strip() for cell in row.strip().strip("|").split("|")]


def ticked(cell: str) -> list[str]:
    """The names in backticks of a table cell."""
    return TICKED.findall(cell)


def slug(heading: str) -> str:
    """The anchor GitHub gives a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = INLINE_CODE.sub(lambda m: m.group(0)[1:-1], heading).strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def anchors(path: Path) -> set[str]:
    """Every heading anchor of a Markdown file, duplicates numbered as GitHub does."""
    seen: Counter[str] = Counter()
    found = set()
    for match in HEADING.finditer(without_fences(text_of(path))):
        base = slug(match.group(2))
        found.add(base if not seen[base] else f"{base}-{seen[base]}")
        seen[base] += 1
    return found


def level_two_headings(path: Path) -> list[str]:
    return [m.group(2) for m in HEADING.finditer(without_fences(text_of(path)))
            if len(m.group(1)) == 2]


# --- the node registry ---------------------------------------------------------------------


def registry_topics() -> dict[str, dict[str, set[str]]]:
    """Per topic of the registry: its types, QoS kinds, publishing and reading roles."""
    topics: dict[str, dict[str, set[str]]] = {}
    for role, entry in registry.NODES.items():
        for side, endpoints in (("publishers", entry.publishes), ("readers", entry.subscribes)):
            for endpoint in endpoints:
                topic = topics.setdefault(endpoint.topic, {
                    "types": set(), "qos": set(), "publishers": set(), "readers": set()})
                topic["types"].add(endpoint.type_name)
                topic["qos"].add(endpoint.qos)
                topic[side].add(role)
    return topics


def test_the_readme_table_lists_every_node_of_the_registry_in_its_order():
    rows = table_after(text_of(README), ["node", "publishes", "subscribes"])
    roles = [ticked(row[0]) for row in rows]
    assert all(len(names) == 1 for names in roles), roles
    assert [names[0] for names in roles] == list(registry.NODES)


@pytest.mark.parametrize("role", list(registry.NODES))
def test_the_readme_table_gives_each_node_the_topics_of_its_registry_entry(role):
    rows = {ticked(row[0])[0]: row for row in
            table_after(text_of(README), ["node", "publishes", "subscribes"])}
    entry = registry.NODES[role]
    _, publishes, subscribes = rows[role]
    assert sorted(ticked(publishes)) == sorted(e.topic for e in entry.publishes), role
    assert sorted(ticked(subscribes)) == sorted(e.topic for e in entry.subscribes), role


def test_the_readme_diagram_names_every_topic_of_the_registry():
    block = "\n".join(fenced_blocks(section(text_of(README), "Nodes and topics")))
    assert block, "no diagram under 'Nodes and topics'"
    missing = [topic for topic in registry_topics()
               if not re.search(rf"(?<![\w/]){re.escape(topic)}(?![\w/])", block)]
    assert not missing, missing


def test_the_interface_table_gives_each_topic_its_type_qos_publishers_and_readers():
    rows = table_after(text_of(DOCS / "interface.md"),
                       ["topic", "type", "QoS", "published by", "read by"])
    listed = {}
    for topic, type_name, qos, publishers, readers in rows:
        (name,) = ticked(topic)
        listed[name] = {"types": set(ticked(type_name)), "qos": set(qos.split()),
                        "publishers": set(ticked(publishers)), "readers": set(ticked(readers))}
    expected = registry_topics()
    assert sorted(listed) == sorted(expected)
    for name, facts in expected.items():
        assert listed[name] == facts, name


# --- links and headings --------------------------------------------------------------------


def relative_links(path: Path) -> list[str]:
    text = INLINE_CODE.sub("", without_fences(text_of(path)))
    return [target for target in LINK.findall(text)
            if not re.match(r"^[a-z][a-z0-9+.-]*:", target, re.IGNORECASE)]


@pytest.mark.parametrize("document", DOCUMENTS, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves_in_the_repository(document):
    broken = []
    for target in relative_links(document):
        file_part, _, anchor = target.partition("#")
        resolved = (document.parent / file_part).resolve() if file_part else document
        if ROOT not in (resolved, *resolved.parents) or not resolved.exists():
            broken.append(f"{target}: no such file in the repository")
        elif anchor and resolved.suffix == ".md" and anchor not in anchors(resolved):
            broken.append(f"{target}: no heading '{anchor}' in {resolved.relative_to(ROOT)}")
    assert not broken, broken


def test_the_link_checker_sees_links_and_images_but_not_code():
    text = "[a](x.md) ![b](y.png#z) `[c](no.md)` [d](https://example.org) [e](#f)"
    found = [t for t in LINK.findall(INLINE_CODE.sub("", text))
             if not re.match(r"^[a-z][a-z0-9+.-]*:", t)]
    assert found == ["x.md", "y.png#z", "#f"]
    assert slug("Over seeds 0–99") == "over-seeds-099"
    assert slug("Many runs: `quad-ros sweep`") == "many-runs-quad-ros-sweep"


@pytest.mark.parametrize("document, headings", HEADINGS.items())
def test_the_headings_the_code_points_to_exist(document, headings):
    present = level_two_headings(ROOT / document)
    missing = [heading for heading in headings if heading not in present]
    assert not missing, f"{document} lacks the level-2 headings {missing}"


def test_the_corrections_to_the_source_are_numbered_from_one():
    text = section(text_of(DOCS / "model.md"), "Corrections to the source")
    items = re.findall(r"^(\d+)\. (.*(?:\n {3}.*)*)", text, re.MULTILINE)
    assert [int(number) for number, _ in items] == list(range(1, len(items) + 1))
    first = [body for _, body in items[:4]]
    assert "mg/(4k)" in first[0]
    assert "v_rel = v_wind − ṗ" in first[1] and "½ρC_D A |v_rel| v_rel" in first[1]
    assert "1.225 kg/m³" in first[2]
    assert "x̂ ← x̂⁻ + L(y − C x̂⁻)" in first[3]


def code_references() -> list[tuple[Path, str, str | None]]:
    """``(file, document, heading or None)`` of every ``docs/….md`` a comment in the
    package or the parameter files names, with the heading quoted after it."""
    found = []
    sources = [*sorted((ROOT / "quad_ros").rglob("*.py")),
               *sorted((ROOT / "config").rglob("*.yaml"))]
    for path in sources:
        text = re.sub(r"\s+", " ", text_of(path))  # a reference may wrap onto the next line
        for match in re.finditer(r"(docs/[\w/.-]*?\.md)(?:, \"([^\"]+)\")?", text):
            found.append((path, match.group(1), match.group(2)))
    return found


def test_every_document_and_heading_a_comment_names_exists():
    broken = []
    for path, document, heading in code_references():
        target = ROOT / document
        where = path.relative_to(ROOT)
        if not target.is_file():
            broken.append(f"{where}: {document} does not exist")
        elif heading is not None and heading not in level_two_headings(target):
            broken.append(f"{where}: no heading '{heading}' in {document}")
    assert not broken, broken


def test_every_correction_a_comment_names_is_in_the_list():
    text = section(text_of(DOCS / "model.md"), "Corrections to the source")
    count = len(re.findall(r"^\d+\. ", text, re.MULTILINE))
    for path in sorted((ROOT / "quad_ros").rglob("*.py")):
        for number in re.findall(r"correction (\d+) of docs/model\.md",
                                 re.sub(r"\s+", " ", text_of(path))):
            assert 1 <= int(number) <= count, f"{path.relative_to(ROOT)}: correction {number}"


def test_the_readme_links_every_page_of_the_docs_folder():
    linked = {(README.parent / target.partition("#")[0]).resolve()
              for target in relative_links(README)}
    unlinked = [p.name for p in sorted(DOCS.glob("*.md")) if p.resolve() not in linked]
    assert not unlinked, unlinked


# --- what the documents say ----------------------------------------------------------------


def test_no_document_cites_sections_of_a_contract_the_repository_does_not_carry():
    documents = [README, ARCHITECTURE, *sorted(p for p in DOCS.rglob("*") if p.is_file()
                                               and p.suffix in (".md", ".json", ".txt"))]
    citing = [str(p.relative_to(ROOT)) for p in documents
              if re.search(r"SPEC\s*(§|section\b)", text_of(p))]
    assert not citing, citing


def test_the_readme_is_a_front_page_of_at_most_300_lines():
    assert len(text_of(README).splitlines()) <= 300
