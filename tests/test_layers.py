"""No import runs upward: dynamics <- sim <- data <- experts / learn <- eval <- policies <- experiments <- cli."""
import ast
from pathlib import Path

import fisher

ROOT = Path(fisher.__file__).parent
# Rank of each layer; a module may import its own layer and lower ranks.  experts and
# learn share a rank but must not import each other.
RANK = {"dynamics": 0, "sim": 1, "data": 2, "experts": 3, "learn": 3, "eval": 4, "policies": 5, "experiments": 6,
        "cli": 7}
# The package root (version), the policy protocol and Table I's values: modules of constants
# and types that import nothing of fisher, so any layer may use them.
ALWAYS_ALLOWED = {"fisher", "fisher.protocol", "fisher.table1"}


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "fisher" else None


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                yield a.name
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module
            for a in node.names:  # "from fisher import eval" style
                if node.module == "fisher":
                    yield f"fisher.{a.name}"


def test_no_import_runs_upward():
    bad = []
    for path in ROOT.rglob("*.py"):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        here = _layer(".".join(rel.parts))
        if here not in RANK:
            continue
        for mod in _imports(path):
            there = _layer(mod)
            if mod in ALWAYS_ALLOWED or there is None or there == here or there not in RANK:
                continue
            if RANK[there] > RANK[here] or (RANK[there] == RANK[here]):
                bad.append(f"{rel}: imports {mod}")
    assert not bad, "upward or sideways imports:\n" + "\n".join(sorted(bad))


def test_the_checker_sees_an_upward_import(tmp_path):
    # The walk above must find imports inside functions too (lazy imports are still dependencies).
    f = tmp_path / "m.py"
    f.write_text("def g():\n    from fisher.eval.rollout import rollout\n")
    assert "fisher.eval.rollout" in set(_imports(f))
