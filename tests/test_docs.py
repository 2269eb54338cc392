"""The documentation stays true: docs/numbers.md is what benchmarks/docs_numbers.py renders
from benchmarks/results/*.json, the README stays short, every relative link in the docs
resolves (anchors included), and the code cites docs/design.md, not a spec outside the
repository."""

from __future__ import annotations

import importlib.util
import json
import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
NUMBERS = ROOT / "docs" / "numbers.md"
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SOURCE_FOLDERS = ["agents", "sim", "kernel", "protocol", "coordinator", "benchmarks", "tests", "scenarios"]


def _generator():
    spec = importlib.util.spec_from_file_location("docs_numbers", ROOT / "benchmarks" / "docs_numbers.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


gen = _generator()


def test_numbers_md_is_generated_from_the_results():
    assert gen.render(RESULTS) == NUMBERS.read_text(), (
        "docs/numbers.md disagrees with benchmarks/results/*.json: run python benchmarks/docs_numbers.py")


def test_check_mode_agrees():
    assert gen.main(["--check", "--results", str(RESULTS), "--out", str(NUMBERS)]) == 0


@pytest.mark.parametrize("name, path, planted, shown", [
    ("case4.json", ["coverage"], 0.5, "| case4 | 0.500 |"),
    ("families.json", ["families", "E", "coverage_median"], 0.75, "| 0.750 |"),
    ("mesh.json", ["plan_bytes"], 1234, "1234 bytes"),
])
def test_a_planted_disagreement_is_caught(tmp_path, name, path, planted, shown):
    results = tmp_path / "results"
    shutil.copytree(RESULTS, results)
    data = json.loads((results / name).read_text())
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = planted
    (results / name).write_text(json.dumps(data))
    rendered = gen.render(results)
    assert shown in rendered
    assert rendered != NUMBERS.read_text()
    out = tmp_path / "numbers.md"
    out.write_text(NUMBERS.read_text())
    assert gen.main(["--check", "--results", str(results), "--out", str(out)]) == 1


def test_an_unknown_results_file_is_listed_not_lost(tmp_path):
    results = tmp_path / "results"
    shutil.copytree(RESULTS, results)
    (results / "new_study.json").write_text("{}")
    assert "`new_study.json`" in gen.render(results)


def test_readme_is_short():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= 250, f"README.md has {n} lines; the details belong in docs/"


def _slug(heading: str) -> str:
    """GitHub's anchor for a heading: lower case, punctuation dropped, spaces to hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {_slug(m.group(1)) for m in re.finditer(r"^#{1,6}\s+(.+)$", text, flags=re.M)}


def _links(page: Path) -> list[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return [m.group(1) for m in re.finditer(r"\]\(([^)\s]+)\)", text)]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_relative_links_resolve(page):
    broken = []
    for link in _links(page):
        if re.match(r"^[a-z]+:", link):
            continue  # http(s), mailto: not checked offline
        target, _, anchor = link.partition("#")
        dest = (page.parent / target).resolve() if target else page
        if not dest.exists():
            broken.append(f"{link}: no such file")
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{link}: no heading #{anchor} in {dest.relative_to(ROOT)}")
    assert not broken, f"{page.relative_to(ROOT)}: " + "; ".join(broken)


def test_the_code_cites_the_docs_not_the_spec():
    needle = "SPEC" + " §"  # spelled apart so this file does not match itself
    files = [p for folder in SOURCE_FOLDERS for p in (ROOT / folder).rglob("*") if p.suffix in {".py", ".toml"}]
    files += sorted((ROOT / "cloverleaf").glob("*.py"))
    left = [f"{p.relative_to(ROOT)}:{i}" for p in files
            for i, line in enumerate(p.read_text().splitlines(), 1) if needle in line]
    assert not left, "cite docs/design.md §n instead: " + ", ".join(left)


def test_cited_design_sections_exist():
    sections = {m.group(1) for m in re.finditer(r"^## (\d+)\. ", (ROOT / "docs" / "design.md").read_text(), re.M)}
    files = [p for folder in SOURCE_FOLDERS for p in (ROOT / folder).rglob("*") if p.suffix in {".py", ".toml"}]
    files += [*sorted((ROOT / "cloverleaf").glob("*.py")), *PAGES]
    cited = {(str(p.relative_to(ROOT)), m.group(1)) for p in files
             for m in re.finditer(r"design\.md §(\d+)", p.read_text())}
    missing = sorted(f"{f} cites §{n}" for f, n in cited if n not in sections)
    assert cited and not missing, "; ".join(missing)


@pytest.mark.parametrize("page, after", [("README.md", "## Using it"), ("docs/design.md", "## 11.")])
def test_the_scenario_examples_load(tmp_path, page, after):
    from cloverleaf.kernel.scenario import load_scenario

    text = (ROOT / page).read_text()
    block = text[text.index("```toml", text.index(after)) + len("```toml"):]
    path = tmp_path / "example.toml"
    path.write_text(block[: block.index("```")])
    assert load_scenario(path).name == "case4"


def test_license_is_mit():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License") and "the cloverleaf authors" in text
