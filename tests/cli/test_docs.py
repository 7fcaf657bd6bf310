"""The documentation builds without a warning, and every example in it (pages and docstrings) runs.

The same two Sphinx builds as ``make docs``; ``-W`` turns a warning (a broken reference, a malformed
docstring section, an argparse option the CLI page cannot render) into a failure.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

import pytest
from conftest import ROOT
from sphinx.cmd.build import build_main

from flexbase.cli import parser

DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def doctrees(tmp_path_factory) -> Path:
    """One parsed environment for both builds (as ``make docs``): the second build reads no page again."""
    return tmp_path_factory.mktemp("doctrees")


def _build(builder: str, out: Path, doctrees: Path) -> int:
    return build_main(["-W", "--keep-going", "-q", "-b", builder, "-d", str(doctrees), str(DOCS), str(out)])


def test_docs_build_without_warnings(tmp_path, doctrees):
    assert _build("html", tmp_path, doctrees) == 0
    pages = {p.relative_to(tmp_path).as_posix() for p in tmp_path.rglob("*.html")}
    assert {"index.html", "getting-started.html", "formats.html", "cli.html", "api.html",
            "howto/own-robot.html", "howto/identify-mount.html", "howto/controller-in-your-loop.html",
            "howto/sweep-on-a-cluster.html"} <= pages
    cli = (tmp_path / "cli.html").read_text()
    subcommands = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction)).choices
    for command in subcommands:
        assert f'id="flexbase-{command}"' in cli, f"the CLI page lacks a section for flexbase {command}"


def test_docs_examples_run(tmp_path, doctrees):
    status = _build("doctest", tmp_path, doctrees)
    report = (tmp_path / "output.txt").read_text()
    assert status == 0, report
    in_pages = sum(line.lstrip().startswith(">>>") for p in DOCS.rglob("*.rst") for line in p.read_text().splitlines())
    ran = int(re.search(r"^\s*(\d+) tests$", report, re.M)[1])
    assert ran >= in_pages > 0 and re.search(r"^\s*0 failures in tests$", report, re.M), report
