"""The committed notebooks carry no outputs or execution counts (CI executes them;
git keeps only their source), and they import nothing private from fisher."""
import ast
import json
from pathlib import Path

import pytest

NOTEBOOKS = sorted((Path(__file__).resolve().parent.parent / "notebooks").glob("*.ipynb"))


def dirt(nb: dict) -> list[str]:
    """What makes a notebook unclean: outputs or execution counts left in its code cells."""
    problems = []
    for i, cell in enumerate(nb.get("cells", [])):
        if cell.get("cell_type") != "code":
            continue
        if cell.get("outputs"):
            problems.append(f"cell {i}: has outputs")
        if cell.get("execution_count") is not None:
            problems.append(f"cell {i}: has execution_count {cell['execution_count']}")
    return problems


def private_imports(nb: dict) -> list[str]:
    """Imports of fisher names or modules that start with an underscore (not public API)."""
    bad = []
    for i, cell in enumerate(nb.get("cells", [])):
        if cell.get("cell_type") != "code":
            continue
        src = "".join(cell["source"]) if isinstance(cell["source"], list) else cell["source"]
        # IPython magics (%matplotlib) are not Python.
        tree = ast.parse("\n".join(line for line in src.splitlines() if not line.lstrip().startswith(("%", "!"))))
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "fisher":
                names = [a.name for a in node.names]
                parts = node.module.split(".")
            elif isinstance(node, ast.Import):
                mods = [a.name.split(".") for a in node.names]
                names, parts = [], [p for m in mods if m[0] == "fisher" for p in m]
            else:
                continue
            bad += [f"cell {i}: {n}" for n in parts + names if n.startswith("_")]
    return bad


def _load(path: Path) -> dict:
    return json.loads(path.read_text(encoding="utf-8"))


def test_there_are_notebooks():
    assert len(NOTEBOOKS) >= 2, NOTEBOOKS


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_notebook_is_stripped(path):
    problems = dirt(_load(path))
    assert not problems, f"{path.name}: strip it before committing (nbstripout {path.name}):\n" + "\n".join(problems)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_uses_only_public_api(path):
    assert not private_imports(_load(path))


def test_the_checks_see_dirt():
    nb = {"cells": [{"cell_type": "markdown", "source": "# x"},
                    {"cell_type": "code", "execution_count": 3, "source": "from fisher.sim.env import _private\n",
                     "outputs": [{"output_type": "stream", "name": "stdout", "text": "hi"}]},
                    {"cell_type": "code", "execution_count": None, "source": ["%matplotlib inline\n",
                                                                              "import fisher._hidden\n"],
                     "outputs": []}]}
    assert dirt(nb) == ["cell 1: has outputs", "cell 1: has execution_count 3"]
    assert private_imports(nb) == ["cell 1: _private", "cell 2: _hidden"]
