"""The house of ``docs/design.md``: the arrows that must never be, and records that travel."""

from __future__ import annotations

import ast
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sb3_cheetah"
TOOLS = {"sweep", "report", "tune", "bench"}
COMMANDS = {"train", "enjoy", "plot", "zoo"}


def imported(path: Path) -> set[str]:
    """The top-level modules of ``sb3_cheetah`` that a file imports (``"study"`` for the lab)."""
    names: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        modules = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom) and node.module:
            parts = node.module.split(".")
            modules = [f"{node.module}.{a.name}" for a in node.names] if parts == ["sb3_cheetah"] else [node.module]
        for module in modules:
            parts = module.split(".")
            if parts[0] == "study":
                names.add("study")
            elif parts[0] == "sb3_cheetah" and len(parts) > 1:
                names.add(parts[1])
    return names


def test_the_library_imports_no_command_or_tool_and_no_tool_imports_another() -> None:
    wrong = {}
    for path in PACKAGE.rglob("*.py"):
        module = path.relative_to(PACKAGE).parts[0].removesuffix(".py")
        # a tool may import the commands and the library, a command the library and no other command
        forbidden = {"study"} | (TOOLS | (set() if module in TOOLS else COMMANDS)) - {module}
        if bad := imported(path) & forbidden:
            wrong[str(path.relative_to(ROOT))] = sorted(bad)
    assert not wrong


def test_the_import_check_sees_a_forbidden_import(tmp_path: Path) -> None:
    source = tmp_path / "x.py"
    source.write_text("from sb3_cheetah import tune\nfrom sb3_cheetah.bench import main\nimport study.holdout\n")
    assert imported(source) == {"tune", "bench", "study"}


# An absolute path of a machine: a home, a work or temporary folder, an interpreter outside the repository.
MACHINE_PATH = re.compile(r"(?<![\w.~])/(?:work|root|home|tmp|Users|opt|var|private)/[\w.]")


def test_no_committed_file_holds_an_absolute_machine_path() -> None:
    try:
        listed = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    found = []
    for name in listed.splitlines():
        path = ROOT / name
        if name.startswith("tests/") or not path.is_file():
            continue  # the tests name temporary folders on purpose
        try:
            text = path.read_text()
        except UnicodeDecodeError:
            continue  # a model's zip, a figure
        found += [f"{name}: {m.group(0)}" for m in MACHINE_PATH.finditer(text)]
    assert not found, found[:10]
    venv_python = "/".join(["", "root", ".venv", "bin", "python"])  # built, so that this file holds no such path
    assert MACHINE_PATH.search(f'"python": "{venv_python}"') and not MACHINE_PATH.search("/usr/bin/time")
