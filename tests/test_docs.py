"""The user-facing documents: the README stays a short entry point whose quick start
works on a fresh clone, every relative link in README.md and docs/ points at a file
that exists, every code block is run or loaded by a test, and no user-facing text
names a tracker's issue."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import doc_blocks

REPO = Path(__file__).resolve().parent.parent
README = REPO / "README.md"
DOCS = sorted((REPO / "docs").glob("*.md"))
MAX_README_LINES = 400


def _blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"```{language}\n(.*?)```", text, flags=re.S)


def test_the_readme_is_short():
    lines = README.read_text(encoding="utf-8").count("\n")
    assert lines <= MAX_README_LINES, f"README.md has {lines} lines (at most {MAX_README_LINES})"


def test_the_quick_start_goes_from_a_clone_to_the_tests():
    text = README.read_text(encoding="utf-8")
    section = text.split("\n## Quick start\n", 1)[1].split("\n## ", 1)[0]
    (block,) = _blocks(section, "sh")
    steps = ["git clone ", "cd rendezvous-fmi", "python3 -m venv .venv", ". .venv/bin/activate",
             "pip install .", "rendezvous run", 'pip install ".[test]"', "pytest"]
    at = [block.find(step) for step in steps]
    assert -1 not in at, dict(zip(steps, at))
    assert at == sorted(at), "the quick start's steps are out of order"


def test_ci_runs_the_readmes_test_command():
    """.ci/run ends in the quick start's test line, as written there (its comment aside)."""
    section = README.read_text(encoding="utf-8").split("\n## Quick start\n", 1)[1]
    (block,) = _blocks(section.split("\n## ", 1)[0], "sh")
    (readme_line,) = [line.split("#", 1)[0].strip() for line in block.splitlines()
                      if "pytest" in line]
    ci = (REPO / ".ci" / "run").read_text(encoding="utf-8").rstrip().splitlines()
    assert ci[-1].strip() == readme_line, (ci[-1], readme_line)


def test_the_quick_starts_venv_is_ignored_by_git():
    ignored = (REPO / ".gitignore").read_text(encoding="utf-8").split("\n")
    assert ".venv/" in ignored, ".venv/ is not in .gitignore"


@pytest.mark.parametrize("doc", [README, *DOCS], ids=lambda p: p.name)
def test_relative_links_point_at_files(doc):
    text = doc.read_text(encoding="utf-8")
    for target in re.findall(r"\]\(([^)#:\s]+)(?:#[^)]*)?\)", text):
        assert (doc.parent / target).exists(), f"{doc.name} links to {target}, which is missing"


# ------------------------------------------------ user-facing text: the product only
#: What a user reads (docs/contributing.md, "User-facing text"): the README and the
#: guidance README, docs/, the shipped scenario and campaign files, every command's
#: --help, and the FMUs' model descriptions.  None of it names a tracker's issues.
ISSUE_REFERENCE = re.compile(r"\bissues?\s*#?\s*\d+|(?<![\w/&#])#\d+\b", re.I)
USER_FILES = sorted({README, REPO / "guidance_fmu" / "README.md", *DOCS,
                     *(REPO / "cosim" / "scenarios").glob("*.toml"),
                     *(REPO / "cosim" / "campaigns").glob("*.toml")})


def _issue_references(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if ISSUE_REFERENCE.search(line)]


def test_the_issue_pattern_finds_what_it_should():
    for hit in ("the targets of issue 14", "(Issue 18; calibrated)", "see #27", "issues 3"):
        assert _issue_references(hit), hit
    for miss in ("[speed](results.md#speed)", "case_0012", "Eq. (14)", "&#124;", "tissue 5"):
        assert not _issue_references(miss), miss


@pytest.mark.parametrize("path", USER_FILES, ids=lambda p: str(p.relative_to(REPO)))
def test_no_user_facing_file_mentions_an_issue(path):
    assert _issue_references(path.read_text(encoding="utf-8")) == []


def _commands(group, prefix=()):
    import click
    yield prefix, group
    if isinstance(group, click.Group):
        for name, command in group.commands.items():
            yield from _commands(command, prefix + (name,))


def test_no_help_text_mentions_an_issue():
    from click.testing import CliRunner
    from cosim.cli import main
    seen = 0
    for path, _ in _commands(main):
        res = CliRunner().invoke(main, [*path, "--help"])
        assert res.exit_code == 0, (path, res.output)
        assert _issue_references(res.output) == [], path
        seen += 1
    assert seen >= 10       # the top level and every command


def test_no_model_description_mentions_an_issue(fmus):
    import zipfile
    for name, built in fmus.items():
        with zipfile.ZipFile(built.path) as zf:
            text = zf.read("modelDescription.xml").decode("utf-8")
        assert _issue_references(text) == [], name


# --------------------------------------------------------- every code block is used
#: Each python block of README.md and docs/, and the test that runs it as written.
PYTHON_BLOCKS = {
    ("README.md", 0): "tests/test_api.py::test_the_readme_python_example_runs_as_written",
    ("docs/interop.md", 0): "tests/test_ssp_ecos.py::test_the_documented_python_example_runs",
    ("docs/interop.md", 1):
        "tests/test_toolbox_container.py::test_the_container_flies_the_masters_flight_with_the_containers_initialization",
    ("docs/initialization.md", 0):
        "tests/test_initialization_mode.py::test_the_documented_example_drives_the_guidance_fmu_alone",
}


def test_every_python_block_is_run_by_a_test():
    found = {(str(doc.relative_to(REPO)), i)
             for doc in [README, *DOCS] for i, _ in enumerate(doc_blocks.blocks(doc, "python"))}
    assert found == set(PYTHON_BLOCKS)
    for test in PYTHON_BLOCKS.values():
        module, name = test.split("::")
        assert f"def {name}(" in (REPO / module).read_text(encoding="utf-8"), test


def _toml_blocks():
    for doc in [README, *DOCS]:
        for i, block in enumerate(doc_blocks.blocks(doc, "toml")):
            yield pytest.param(block, id=f"{doc.name}[{i}]")


@pytest.mark.parametrize("block", list(_toml_blocks()))
def test_every_toml_block_is_a_valid_file_or_section(block, tmp_path):
    """A whole scenario or campaign loads as it is; a section loads in the shipped
    fig2 scenario (an own aircraft FMU's section names a file of the reader's, so it
    is only parsed)."""
    import tomllib

    from cosim import scenario
    from cosim.campaigns import campaign

    data = tomllib.loads(block)
    if "base" in data:
        path = tmp_path / "campaign.toml"
        path.write_text(block, encoding="utf-8")
        assert campaign.load(path).n_cases > 0
    elif "receiver" in data and "tanker" in data:
        assert scenario.parse(data).case.name
    elif "fmu" not in data.get("receiver", {}):
        base = tomllib.loads((scenario.SCENARIO_DIR / "fig2.toml").read_text(encoding="utf-8"))
        assert scenario.parse({**base, **data}).case.name == "Fig. 2"
