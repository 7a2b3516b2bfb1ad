"""Imports run one way only: base -> ocp -> linearize -> design -> validate -> report -> study
-> build -> campaign -> pipeline -> records/verbs -> benchmarks -> cli. The import graph is read from the
source (AST, every ``import`` including those inside functions) and any arrow against this
order fails the build."""

from __future__ import annotations

import ast
from collections import Counter
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FOLDERS = {"recoilctl": "recoilctl", "ocp": "recoilctl.ocp", "linearize": "recoilctl.linearize",
           "design": "recoilctl.design", "validate": "recoilctl.validate",
           "report": "recoilctl.report", "benchmarks": "recoilctl.benchmarks"}
LAYERS = (
    ("base", ("recoilctl.version", "recoilctl.io", "recoilctl.interrupts",
              "recoilctl.executors")),
    ("ocp", ("recoilctl.ocp",)),
    ("linearize", ("recoilctl.linearize",)),
    ("design", ("recoilctl.design",)),
    ("validate", ("recoilctl.validate",)),
    ("report", ("recoilctl.report",)),
    ("study", ("recoilctl.distributions", "recoilctl.study")),
    ("build", ("recoilctl.build",)),
    ("campaign", ("recoilctl.spreads", "recoilctl.campaign", "recoilctl.robustness",
                  "recoilctl.pareto", "recoilctl.sweep_space", "recoilctl.sweep")),
    ("pipeline", ("recoilctl.pipeline",)),
    ("records", ("recoilctl.records", "recoilctl.compare", "recoilctl.verbs",
                 "recoilctl.autopilot", "recoilctl.campaign_run", "recoilctl.sweep_run")),
    ("benchmarks", ("recoilctl.benchmarks",)),
    ("cli", ("recoilctl.text", "recoilctl.commands", "recoilctl.cli", "recoilctl.launch", "recoilctl")),
)
"""Layers in import order: a module may import from its own layer and those before it."""


def layer_of(module: str) -> int:
    """Index of the layer holding ``module`` (the longest matching prefix)."""
    best, length = None, -1
    for i, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and len(prefix) > length:
                best, length = i, len(prefix)
    assert best is not None, module
    return best


def modules() -> dict[str, Path]:
    """Every project module by dotted name."""
    out = {}
    for folder, package in FOLDERS.items():
        for path in (ROOT / folder).rglob("*.py"):
            parts = path.relative_to(ROOT / folder).with_suffix("").parts
            name = ".".join((package,) + parts)
            out[name.removesuffix(".__init__")] = path
    return out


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


def test_every_import_runs_down_the_stages():
    arrows = edges()
    against = [(a, b) for a, b in arrows
               if a != "recoilctl" and layer_of(b) > layer_of(a)]
    assert not against, "\n".join(f"{a} -> {b} (layer {LAYERS[layer_of(a)][0]} imports "
                                  f"{LAYERS[layer_of(b)][0]})" for a, b in against)
    counts = Counter((LAYERS[layer_of(a)][0], LAYERS[layer_of(b)][0]) for a, b in arrows
                     if a != "recoilctl")
    print(f"\n{len(arrows)} import arrows between {len(modules())} modules, none upward:")
    for (a, b), n in sorted(counts.items(), key=lambda kv: (layer_of_name(kv[0][0]),
                                                            layer_of_name(kv[0][1]))):
        print(f"  {a:<10} -> {b:<10} {n:>3}")
    assert len(arrows) > 100


def layer_of_name(name: str) -> int:
    return [n for n, _ in LAYERS].index(name)


def test_the_package_root_loads_its_api_lazily():
    """``recoilctl/__init__.py`` imports only the version at import time (the API on use)."""
    root = imports(ROOT / "recoilctl" / "__init__.py", set(modules()))
    assert root == {"recoilctl.version"}


def test_the_checker_sees_an_upward_arrow(tmp_path):
    """The graph reader catches imports inside functions and ``from`` imports of modules."""
    source = tmp_path / "probe.py"
    source.write_text("def f():\n    from recoilctl.validate import simulate\n"
                      "    import recoilctl.cli\n")
    found = imports(source, set(modules()))
    assert found == {"recoilctl.validate.simulate", "recoilctl.cli"}
    assert layer_of("recoilctl.validate.simulate") > layer_of("recoilctl.design.tuning")
