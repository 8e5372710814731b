"""Docs stay true: the CLI reference is the parser's, and every relative link resolves."""

from __future__ import annotations

import re
from pathlib import Path

from mavmission.cli import build_parser
from mavmission.cli.reference import reference_markdown

ROOT = Path(__file__).resolve().parent.parent
CLI_DOC = ROOT / "docs" / "cli.md"


def test_cli_reference_matches_the_parser(update_golden: bool) -> None:
    text = reference_markdown(build_parser())
    if update_golden:
        CLI_DOC.write_text(text)
    assert CLI_DOC.read_text() == text, "docs/cli.md is stale: run pytest --update-golden"


def test_every_command_is_documented() -> None:
    doc = CLI_DOC.read_text()
    for name in (
        "demo",
        "validate",
        "plan",
        "convert",
        "show",
        "upload",
        "download",
        "clear",
        "fake-autopilot",
        "batch",
        "check",
        "reroute",
    ):
        assert f"## `mavmission {name}`" in doc


def test_relative_links_resolve() -> None:
    for page in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        for target in re.findall(r"\]\(([^)#]+)(?:#[^)]*)?\)", page.read_text()):
            if "://" in target:
                continue
            assert (page.parent / target).exists(), f"{page.name}: broken link {target}"
