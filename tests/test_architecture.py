"""The layout's rules (docs/architecture.md): one import name, and imports that point one way."""

import ast
import subprocess
import sys
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
AREAS = ("pipeline", "annotate", "train", "eval", "models", "reward", "serve")
# area -> the other areas it may import (every area may import the core: grm/*.py, contracts, video, frame_store)
ALLOWED = {
    "core": set(),
    "models": set(),
    "reward": {"models"},
    "pipeline": set(),
    "annotate": {"pipeline"},
    "train": {"models"},
    "eval": {"models", "reward"},
    "serve": {"models", "reward", "eval"},
}


def area_of(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in AREAS else "core"


def imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node.lineno, alias.name) for alias in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.append((node.lineno, node.module))
    return found


def module_name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts)


def test_every_import_points_the_allowed_way():
    broken = []
    for path in sorted((ROOT / "grm").rglob("*.py")):
        source = module_name(path)
        if source in ("grm.cli", "grm.__main__"):  # the root command mounts every area
            continue
        own = area_of(source)
        for line, target in imports(path):
            if not target.startswith("grm."):
                continue
            if target == "grm.cli" or (target.endswith(".cli") and area_of(target) != own):
                broken.append(f"{path.relative_to(ROOT)}:{line} imports the command line {target}")
            other = area_of(target)
            if other != own and other != "core" and other not in ALLOWED[own]:
                broken.append(f"{path.relative_to(ROOT)}:{line} ({own}) imports {target} ({other})")
    assert not broken, "\n".join(broken)


def test_nothing_imports_a_bare_area_name():
    bare = {"pipeline", "annotate", "train", "eval", "models", "reward"}
    offenders = [
        f"{path.relative_to(ROOT)}:{line} imports {target}"
        for folder in ("grm", "tests", "bench")
        for path in sorted((ROOT / folder).rglob("*.py"))
        for line, target in imports(path)
        if target.split(".")[0] in bare
    ]
    assert not offenders, "\n".join(offenders)


def test_the_wheel_installs_only_the_grm_name(tmp_path):
    built = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path),
         str(ROOT)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr
    [wheel] = tmp_path.glob("grm-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    top = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert top == {"grm"}
    for package in AREAS:
        assert f"grm/{package}/__init__.py" in names
    assert "grm/train/configs/fsdp.yaml" in names  # data folders ship inside the package
    assert {"grm/annotate/web/static/review.js", "grm/annotate/web/templates/episode.html"} <= set(names)
    unpacked = tmp_path / "site"
    zipfile.ZipFile(wheel).extractall(unpacked)
    check = "import grm, grm.pipeline, grm.train, grm.eval, grm.annotate, grm.cli; print(grm.__file__)"
    ran = subprocess.run([sys.executable, "-c", check], capture_output=True, text=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(unpacked), "PATH": "/usr/bin:/bin"})  # fmt: skip
    assert ran.returncode == 0, ran.stderr
    assert Path(ran.stdout.strip()).is_relative_to(unpacked)
