"""Imports run one way only, down the folders: every module's layer is the folder it sits in,
and the folders' order is the README's layout table (base, the stages ocp -> linearize ->
design -> validate -> report, then study -> campaign -> sweep -> job -> benchmarks -> cli).
The import graph is read from the source (AST, every ``import`` including those inside
functions) and any arrow against this order fails the build."""

from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGES = ("ocp", "linearize", "design", "validate", "report", "benchmarks")
"""The stage folders at the repository root, installed as ``recoilctl.<stage>``."""


def layers() -> tuple[str, ...]:
    """The layer folders in import order, as the README's layout table lists them."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    table = readme.split("## The pipeline, in reading order", 1)[1].split("\n## ", 1)[0]
    rows = (m.group(1) for m in re.finditer(r"^\| `([\w/]+)/` \|", table, re.M))
    return tuple(r for r in rows if r in STAGES or re.fullmatch(r"recoilctl/\w+", r))


def package_of(folder: str) -> str:
    """The package a layer folder installs as (``recoilctl/base`` -> ``recoilctl.base``)."""
    return "recoilctl." + folder.removeprefix("recoilctl/")


def modules() -> dict[str, Path]:
    """Every project module by dotted name."""
    out = {"recoilctl": ROOT / "recoilctl" / "__init__.py"}
    for stage in STAGES:
        for path in (ROOT / stage).rglob("*.py"):
            parts = path.relative_to(ROOT / stage).with_suffix("").parts
            name = ".".join(("recoilctl", stage) + parts)
            out[name.removesuffix(".__init__")] = path
    for path in (ROOT / "recoilctl").rglob("*.py"):
        name = ".".join(("recoilctl",) + path.relative_to(ROOT / "recoilctl").with_suffix("").parts)
        out[name.removesuffix(".__init__")] = path
    return out


def layer_of(module: str) -> int:
    """Index of the layer (folder) holding ``module``."""
    top = ".".join(module.split(".")[:2])
    packages = [package_of(f) for f in layers()]
    assert top in packages, f"{module} sits in no layer folder of the README's table"
    return packages.index(top)


def imports(path: Path, known: set[str]) -> set[str]:
    """The project modules ``path`` imports (``from a import b`` counts ``a.b`` when it is a
    module)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.split(".")[0] == "recoilctl"}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0 \
                and node.module.split(".")[0] == "recoilctl":
            subs = {f"{node.module}.{a.name}" for a in node.names} & known
            found |= subs or {node.module}
    return found


def edges() -> list[tuple[str, str]]:
    """Every import arrow ``(importer, imported)`` between project modules."""
    known = modules()
    return [(name, target) for name, path in sorted(known.items())
            for target in sorted(imports(path, set(known))) if target != name]


def test_every_folder_is_a_layer_of_the_readme():
    """The README's table names every package folder once, and no module sits outside one."""
    folders = layers()
    assert folders[0] == "recoilctl/base" and folders[-1] == "recoilctl/cli", folders
    on_disk = set(STAGES) | {f"recoilctl/{p.name}" for p in (ROOT / "recoilctl").iterdir()
                             if (p / "__init__.py").is_file()}
    assert sorted(folders) == sorted(on_disk)
    loose = [p.name for p in (ROOT / "recoilctl").glob("*.py") if p.name != "__init__.py"]
    assert not loose, f"modules outside a layer folder: {loose}"


def test_every_import_runs_down_the_layers():
    arrows = [(a, b) for a, b in edges() if a != "recoilctl"]
    against = [(a, b) for a, b in arrows if layer_of(b) > layer_of(a)]
    names = layers()
    assert not against, "\n".join(f"{a} -> {b} ({names[layer_of(a)]} imports "
                                  f"{names[layer_of(b)]})" for a, b in against)
    counts = Counter((layer_of(a), layer_of(b)) for a, b in arrows)
    print(f"\n{len(arrows)} import arrows between {len(modules())} modules, none upward:")
    for (a, b), n in sorted(counts.items()):
        print(f"  {names[a]:<18} -> {names[b]:<18} {n:>3}")
    assert len(arrows) > 100


def test_no_two_modules_share_a_name():
    """A module's file name says which idea it holds, wherever it is imported from."""
    seen: dict[str, list[str]] = {}
    for name, path in modules().items():
        if path.name != "__init__.py":
            seen.setdefault(path.stem, []).append(name)
    twins = {stem: names for stem, names in seen.items() if len(names) > 1}
    assert not twins, twins


def test_the_package_root_loads_its_api_lazily():
    """``recoilctl/__init__.py`` imports only the version at import time (the API on use)."""
    root = imports(ROOT / "recoilctl" / "__init__.py", set(modules()))
    assert root == {"recoilctl.base.version"}


def test_the_checker_sees_an_upward_arrow(tmp_path):
    """The graph reader catches imports inside functions and ``from`` imports of modules."""
    source = tmp_path / "probe.py"
    source.write_text("def f():\n    from recoilctl.validate import simulate\n"
                      "    import recoilctl.cli.command_line\n")
    found = imports(source, set(modules()))
    assert found == {"recoilctl.validate.simulate", "recoilctl.cli.command_line"}
    assert layer_of("recoilctl.validate.simulate") > layer_of("recoilctl.design.analogy.tuning")
    assert layer_of("recoilctl.base.io") == 0


def test_every_module_is_short():
    """A module holds one idea: none is over 500 lines."""
    long = {name: n for name, path in modules().items()
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > 500}
    assert not long, long
