"""The documentation: README.md and docs/*.md stay in sync with the code and with each other.

docs/config.md is what `flexarm config-doc` writes; every relative link resolves to a file (and a
heading, when it names one); the README stays a front door; nothing cites a file outside the
repository; no dated log in the docs.
"""

import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
README = ROOT / "README.md"
DOCS = ROOT / "docs"
PAGES = [README, *sorted(DOCS.glob("*.md"))]
README_MAX_LINES = 200

LINK = re.compile(r"(?<!!)\[[^\]]*\]\(([^)\s]+)\)|!\[[^\]]*\]\(([^)\s]+)\)")
FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
# a page of this repository named anywhere in the tree, with an optional heading anchor
DOC_REF = re.compile(r"\b((?:docs/)?[\w.-]+\.md)#([\w-]+)")


def _prose_lines(path: Path):
    """The lines of a Markdown file outside fenced code blocks."""
    inside = False
    for line in path.read_text().splitlines():
        if FENCE.match(line):
            inside = not inside
            continue
        if not inside:
            yield line


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]|\[([^\]]*)\]\([^)]*\)", lambda m: m.group(1) or "", heading)
    return re.sub(r"[^\w\- ]", "", text.strip().lower()).replace(" ", "-")


def anchors(path: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for line in _prose_lines(path):
        m = HEADING.match(line)
        if not m:
            continue
        base = slug(m.group(2))
        n = seen.get(base, 0)
        seen[base] = n + 1
        out.add(base if n == 0 else f"{base}-{n}")
    return out


def links(path: Path):
    for line in _prose_lines(path):
        line = re.sub(r"`[^`]*`", "", line)          # code spans are not links
        for m in LINK.finditer(line):
            yield m.group(1) or m.group(2)


def test_config_page_is_what_config_doc_writes(tmp_path):
    out = tmp_path / "config.md"
    r = subprocess.run([sys.executable, "-m", "flexarm.cli", "config-doc", "--out", str(out)],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    assert out.read_text() == (DOCS / "config.md").read_text(), "docs/config.md is stale: run `make docs`"
    stdout = subprocess.run([sys.executable, "-m", "flexarm.cli", "config-doc"],
                            capture_output=True, text=True, cwd=ROOT).stdout
    assert stdout == out.read_text()


def test_config_page_documents_every_field_of_every_kind():
    from flexarm import config
    page = (DOCS / "config.md").read_text()
    for schema in config.SCHEMAS.values():
        assert f'kind = "{schema.kind}"' in page
        for section in schema.sections:
            for field in section.fields:
                assert f"| `{field.name}` |" in page, (schema.kind, section.name, field.name)


def test_readme_is_a_front_door():
    lines = README.read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, f"README.md has {len(lines)} lines; reference material goes to docs/"


def test_readme_names_every_subcommand_and_every_source_folder():
    from flexarm import cli
    readme = README.read_text()
    for name in cli.COMMANDS:
        assert f"`flexarm {name.rstrip('_').replace('_', '-')}" in readme, name
    folders = {Path(name).parent.as_posix() for name in _tracked()} - {"."}
    missing = sorted(f for f in folders if f"`{f}/`" not in readme and f"`{f}`" not in readme)
    assert not missing, f"folders missing from the README's layout table: {missing}"


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_every_relative_link_resolves(page):
    bad = []
    for target in links(page):
        if re.match(r"[a-z][a-z0-9+.-]*:", target):          # http:, https:, mailto:
            continue
        file, _, anchor = target.partition("#")
        dest = (page.parent / file).resolve() if file else page
        if not dest.exists():
            bad.append(f"{target}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in anchors(dest):
            bad.append(f"{target}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not bad, bad


def _tracked() -> list[str]:
    listed = subprocess.run(["git", "ls-files"], capture_output=True, text=True, cwd=ROOT)
    assert listed.returncode == 0, listed.stderr
    return listed.stdout.splitlines()


def _tracked_text_files():
    for name in _tracked():
        path = ROOT / name
        if path.is_file() and path.suffix not in {".png", ".hex", ".elf"}:
            try:
                yield name, path.read_text()
            except UnicodeDecodeError:
                continue


def test_nothing_cites_a_file_outside_the_repository():
    outside = "DESIGN" + ".md"       # the project's design is docs/design.md
    hits = [name for name, text in _tracked_text_files() if outside in text]
    assert not hits, hits


def test_references_to_doc_pages_in_the_tree_resolve():
    """A docs page with a heading anchor, named in a comment or docstring, has that heading."""
    bad = []
    for name, text in _tracked_text_files():
        for m in DOC_REF.finditer(text):
            file, anchor = m.groups()
            base = ROOT / name
            dest = (ROOT / file) if file.startswith("docs/") else (base.parent / file)
            if not dest.exists():
                if file.startswith("docs/") or name.startswith(("docs/", "README")):
                    bad.append(f"{name}: {m.group(0)} (no such page)")
                continue
            if anchor not in anchors(dest):
                bad.append(f"{name}: {m.group(0)} (no such heading)")
    assert not bad, bad


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_docs_are_not_a_dated_log(page):
    text = page.read_text()
    for pattern in (r"\b\d{1,2}:\d{2}(:\d{2})?\s*(UTC|h\b)", r"\bthis (shared )?machine\b",
                    r"\bthe default until\b", r"\bon an idle machine\b", r"\bmeasured here\b"):
        m = re.search(pattern, text, re.IGNORECASE)
        assert m is None, f"{page.name}: {m.group(0)!r}: give the command that reproduces a figure instead"


# a repository path in a code span: `host/flexarm/beam/inverse.py`, `tests/firmware/`, ...
REPO_PATH = re.compile(r"`((?:host|firmware|tests|tables|docs|\.ci)/[\w./-]*?)`")


@pytest.mark.parametrize("page", PAGES, ids=[p.relative_to(ROOT).as_posix() for p in PAGES])
def test_repository_paths_named_in_the_docs_exist(page):
    """A module or folder a page names in a code span is there (renames leave no stale paths).
    Generated outputs (build/...) and glob patterns are not checked."""
    missing = []
    for line in _prose_lines(page):
        for m in REPO_PATH.finditer(line):
            path = m.group(1).rstrip(".")
            if any(c in path for c in "*?<>") or path.endswith("NAME.py"):
                continue
            if not (ROOT / path).exists():
                missing.append(path)
    assert not missing, f"{page.name} names paths that do not exist: {missing}"
