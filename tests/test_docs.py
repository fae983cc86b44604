"""The README and docs/ as they are read: every shell and Python block runs as written, in order, in an empty
folder with the environment's commands on PATH; a block that cannot run says why (``<!-- no-run: reason -->``
on the line before it), and a block that neither runs nor says why fails. The blocks check their own claims
(assertions in the Python blocks, as ratios and orderings, never times); the fmpy example is compared with
the offline engine, a second path to the same numbers."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from syncobs import SyncObserver, paper_2dof
from syncobs.fmi.build import build_fmus

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
RUN = {"sh": "shell", "bash": "shell", "console": "shell", "python": "python"}
PARSED = {"toml"}
FENCE = re.compile(r"^```(\S*)(.*)$")
NO_RUN = re.compile(r"^<!--\s*no-run:\s*(\S.*?)\s*-->$")
CITATION = re.compile(r"(?:DESIGN|design\.md)\)? §(\d+)(?:\.(\d+))?")


@dataclass(frozen=True)
class Block:
    page: Path
    line: int          # 1-based line of the opening fence
    language: str
    text: str
    no_run: str | None  # the stated reason, if the block is not run

    def __str__(self) -> str:
        return f"{_name(self.page)}:{self.line} ({self.language or 'no language'})"


def _name(page: Path) -> str:
    return str(page.relative_to(ROOT)) if page.is_relative_to(ROOT) else str(page)


def blocks(page: Path) -> list[Block]:
    """The fenced blocks of a markdown page, with the no-run reason of the line before each."""
    lines = page.read_text(encoding="utf-8").splitlines()
    found, k = [], 0
    while k < len(lines):
        fence = FENCE.match(lines[k])
        if not fence:
            k += 1
            continue
        end = next((j for j in range(k + 1, len(lines)) if lines[j].startswith("```")), None)
        assert end is not None, f"{_name(page)}:{k + 1}: a code block that is never closed"
        before = next((lines[j] for j in range(k - 1, -1, -1) if lines[j].strip()), "")
        reason = NO_RUN.match(before.strip())
        found.append(Block(page, k + 1, fence.group(1), "\n".join(lines[k + 1:end]) + "\n",
                           reason.group(1) if reason else None))
        k = end + 1
    return found


ALL_BLOCKS = [b for page in PAGES for b in blocks(page)]
RUN_PAGES = [p for p in PAGES if any(b.language in RUN and b.no_run is None for b in blocks(p))]


def test_every_block_is_run_parsed_or_says_why_not():
    unaccounted = [str(b) for b in ALL_BLOCKS if b.no_run is None and b.language not in RUN and b.language not in PARSED]
    assert not unaccounted, f"blocks neither run nor parsed, without a <!-- no-run: reason --> line: {unaccounted}"
    ran = [b for b in ALL_BLOCKS if b.language in RUN and b.no_run is None]
    skipped = [b for b in ALL_BLOCKS if b.no_run is not None]
    # the pages are examples that run: the blocks that cannot stay few, and each says why
    assert len(ran) >= 15 and len(skipped) <= 6, (len(ran), [str(b) for b in skipped])


def test_the_block_reader_sees_tags_and_refuses_an_unclosed_block(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("text\n\n<!-- no-run: needs a lab -->\n```sh\nrig --go\n```\n\n```python\nx = 1\n```\n"
                    "```\nplain\n```\n", encoding="utf-8")
    found = blocks(page)
    assert [(b.line, b.language, b.no_run) for b in found] == [(4, "sh", "needs a lab"), (8, "python", None),
                                                               (11, "", None)]
    page.write_text("```sh\nls\n", encoding="utf-8")
    with pytest.raises(AssertionError, match="never closed"):
        blocks(page)


@pytest.mark.parametrize("block", [b for b in ALL_BLOCKS if b.language in PARSED], ids=str)
def test_toml_blocks_parse(block):
    tomllib.loads(block.text)


def test_ci_runs_the_readme_test_command():
    tests = [b for b in blocks(ROOT / "README.md") if "-m pytest" in b.text and "pip install" in b.text]
    assert len(tests) == 1, "README: one set-up-and-test command"
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").strip().splitlines()[-1]
    assert tests[0].text.strip() == ci


def test_readme_is_short():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 220


def test_pages_link_to_pages_that_exist():
    for page in PAGES:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", page.read_text(encoding="utf-8")):
            if "://" not in target:
                assert (page.parent / target).exists(), f"{page.relative_to(ROOT)}: a link to {target}"


def _cited_sections(text: str) -> set[str]:
    return {f"{m.group(1)}.{m.group(2)}" if m.group(2) else m.group(1) for m in CITATION.finditer(text)}


def test_every_cited_design_section_exists():
    headings = {m.group(1) for m in re.finditer(r"^#{2,3} (\d+(?:\.\d+)?)\. ", (ROOT / "docs" / "design.md")
                                                .read_text(encoding="utf-8"), flags=re.M)}
    files = [p for pattern in ("syncobs/**/*.py", "syncobs/native/*.[ch]", "tests/**/*.py", "fmu_src/*.py",
                               "benchmarks/**/*", "scenarios/**/*.toml", "build_fmu.py", "*.md", "docs/*.md")
             for p in ROOT.glob(pattern) if p.is_file() and "_build" not in p.parts]
    cited = {(str(p.relative_to(ROOT)), s) for p in files
             for s in _cited_sections(p.read_text(encoding="utf-8", errors="replace"))}
    assert {s for _, s in cited} >= {"1", "2", "3", "11"}, "the citations are found"
    missing = sorted((f, s) for f, s in cited if s not in headings)
    assert not missing, f"citations of sections docs/design.md does not have: {missing}"


def _tracked_text_files() -> list[Path]:
    """The project's own text files: sources, tests, benchmarks, scenarios, pages (not this test, not builds)."""
    skip = {".git", ".venv", "build", "_build", "node_modules", "__pycache__", "runs"}
    out = []
    for path in ROOT.rglob("*"):
        if (path.suffix in {".py", ".c", ".h", ".md", ".toml", ".mjs", ".json", ".txt", ".xml"} and path.is_file()
                and not skip.intersection(path.relative_to(ROOT).parts) and path != Path(__file__)
                and not path.relative_to(ROOT).parts[0].endswith(".egg-info")):
            out.append(path)
    return out


def test_nothing_cites_a_document_outside_the_repository():
    files = _tracked_text_files()
    assert set(PAGES) <= set(files) and any(p.suffix == ".c" for p in files)
    for path in files:
        text = path.read_text(encoding="utf-8", errors="replace")
        assert "DESIGN" not in text and "shared/" not in text, f"{path.relative_to(ROOT)} cites outside the repository"


def _shell(block: Block, cwd: Path, env: dict) -> None:
    done = subprocess.run(["bash", "-euo", "pipefail", "-c", block.text], cwd=cwd, env=env, capture_output=True,
                          text=True, timeout=900)
    assert done.returncode == 0, f"{block}: exit {done.returncode}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"


def test_a_failing_command_in_a_shell_block_fails(tmp_path):
    block = Block(tmp_path / "page.md", 1, "sh", "true\nfalse\ntrue\n", None)
    with pytest.raises(AssertionError, match="exit 1"):
        _shell(block, tmp_path, dict(os.environ))


@pytest.mark.slow
@pytest.mark.parametrize("page", RUN_PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_the_blocks_of_a_page_run_in_order(page, tmp_path, monkeypatch):
    env = dict(os.environ, PATH=os.pathsep.join([str(Path(sys.executable).parent), os.environ.get("PATH", "")]),
               MPLBACKEND="Agg")
    monkeypatch.chdir(tmp_path)
    scope: dict = {"__name__": "__docs__"}
    for block in blocks(page):
        if block.no_run is not None or block.language not in RUN:
            continue
        if RUN[block.language] == "shell":
            _shell(block, tmp_path, env)
        else:
            exec(compile(block.text, str(block), "exec"), scope)


def test_the_minimal_fmpy_example_runs_and_is_the_offline_observer(tmp_path, monkeypatch, capsys):
    example = [b for b in blocks(ROOT / "docs" / "fmus.md") if b.language == "python" and "simulate_fmu" in b.text]
    assert len(example) == 1, "docs/fmus.md: the minimal fmpy example"
    build_fmus(ROOT / "fmu_src", tmp_path / "fmus", native=True, only=("SyncObserver",))
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(example[0].text, str(example[0]), "exec"), scope)
    result, inputs = scope["result"], scope["inputs"]
    assert float(capsys.readouterr().out.split()[-1]) == result["q[1]"][-1]
    # fmpy hands no input derivatives: the FMU holds F over each step (zoh), as the offline engine with zoh
    offline = SyncObserver(paper_2dof(), 5e-5, input_hold="zoh").run(inputs["F[1]"], inputs["chi[1]"], q0=[1e-3, 0.0])
    np.testing.assert_array_equal(result["q[1]"], offline.q[: result.size, 0])
    np.testing.assert_array_equal(result["q[2]"], offline.q[: result.size, 1])
