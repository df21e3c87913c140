"""Architecture boundary: the rig code knows nothing of the learning code or scikit-learn."""

import ast
from pathlib import Path

RIG_PACKAGE = Path(__file__).resolve().parents[2] / "host" / "rig"
FORBIDDEN = ("host.learn", "sklearn")


def imported_modules(path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            yield node.module


def test_rig_package_imports_no_learning_code():
    offenders = [
        f"{path.name} imports {module}"
        for path in sorted(RIG_PACKAGE.glob("*.py"))
        for module in imported_modules(path)
        if any(module == f or module.startswith(f + ".") for f in FORBIDDEN)
    ]
    assert offenders == []
