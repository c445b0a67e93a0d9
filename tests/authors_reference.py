"""The authors' reference files (docs: /work/shared/reference/official-robo-dopamine/ABOUT.md), loaded by tests."""

import ast
import importlib.util
from pathlib import Path

REFERENCE = Path("/work/shared/reference/official-robo-dopamine")


def reference_module(relative: str):
    spec = importlib.util.spec_from_file_location(relative.replace("/", "_"), REFERENCE / relative)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def reference_function(relative: str, name: str, **namespace):
    """One function of a reference file that cannot be imported whole (its imports are not installed here)."""
    tree = ast.parse((REFERENCE / relative).read_text())
    node = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == name)
    exec(compile(ast.Module([node], []), relative, "exec"), namespace)
    return namespace[name]


def reference_constant(relative: str, name: str):
    tree = ast.parse((REFERENCE / relative).read_text())
    return next(
        ast.literal_eval(n.value)
        for n in tree.body
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", None) == name
    )
