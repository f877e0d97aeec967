"""Layering: ``uuv_env`` never imports ``baselines``; no import circle inside a package."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_uuv_env_imports_nothing_from_baselines():
    """Catches the environment package depending on the baselines (e.g. a CLI inside uuv_env)."""
    code = ("import uuv_env, uuv_env.env, uuv_env.core, uuv_env.render, sys; "
            "bad = [m for m in sys.modules if m.startswith('baselines')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def _imports(package: str) -> dict[str, set[str]]:
    """Module -> modules of the same package it imports (module level or inside functions)."""
    out: dict[str, set[str]] = {}
    base = ROOT / package
    for path in base.rglob("*.py"):
        rel = path.relative_to(ROOT).with_suffix("")
        name = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        pkg = name if rel.name == "__init__" else name.rpartition(".")[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom):
                if node.level:
                    parts = pkg.split(".")
                    parent = ".".join(parts[:len(parts) - node.level + 1])
                    target = f"{parent}.{node.module}" if node.module else parent
                else:
                    target = node.module or ""
                names = [f"{target}.{a.name}" for a in node.names]
                deps.update([target, *names])
            elif isinstance(node, ast.Import):
                deps.update(a.name for a in node.names)
        out[name] = deps
    return {m: {d for d in deps if d in out and d != m} for m, deps in out.items()}


@pytest.mark.parametrize("package", ["uuv_env", "baselines"])
def test_no_import_circle(package):
    """Catches a module circle such as policies -> avoidance -> consensus -> policies (package
    __init__ modules are left out: importing a submodule always runs its package first)."""
    graph = {m: {d for d in deps if not (ROOT / Path(*d.split("."))).is_dir()}
             for m, deps in _imports(package).items() if not (ROOT / Path(*m.split("."))).is_dir()}
    state: dict[str, int] = {}

    def visit(m: str, stack: list[str]) -> None:
        state[m] = 1
        for d in sorted(graph.get(m, ())):
            if state.get(d) == 1:
                raise AssertionError(" -> ".join(stack[stack.index(d):] + [d]) if d in stack else d)
            if d not in state:
                visit(d, stack + [d])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


#: The trades of ``baselines`` from the bottom up; a package may import only those below it
#: (``docs/design.md``, "Import rules"). ``cli`` and the package ``__init__`` sit on top.
BASELINE_LAYERS = ("assignment", "scripted", "learning", "evaluation", "experiments")


def _trade(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 2 and parts[1] in BASELINE_LAYERS else None


def test_baselines_trades_import_only_downward():
    """Catches an upward import between the trades of ``baselines`` (e.g. ``learning`` reaching
    into ``evaluation`` for a metric list) and any import of ``cli`` or the one-off experiments."""
    bad = []
    for module, deps in _imports("baselines").items():
        own = _trade(module)
        for dep in deps:
            if dep == "baselines.cli" and module != "baselines.cli":
                bad.append(f"{module} -> {dep}")
            theirs = _trade(dep)
            if own is None or theirs is None or own == theirs:
                continue
            if BASELINE_LAYERS.index(theirs) > BASELINE_LAYERS.index(own):
                bad.append(f"{module} -> {dep}")
    assert not bad, bad


def test_every_baselines_module_belongs_to_a_trade():
    """Catches a new module dropped into the flat ``baselines/`` folder instead of its trade."""
    loose = sorted(p.name for p in (ROOT / "baselines").glob("*.py"))
    assert loose == ["__init__.py", "cli.py"], loose


def test_public_api_resolves_lazily():
    """Catches a name in ``baselines.__all__`` that no longer exists, and ``import baselines``
    pulling in torch."""
    code = ("import sys, baselines; assert 'torch' not in sys.modules; "
            "[getattr(baselines, n) for n in baselines.__all__]")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_make_env_reset_does_not_load_scipy_until_a_planner_needs_it():
    """Catches a module-level scipy import on the path of ``import uuv_env; make_env().reset()``
    (about 0.4 s of scipy.special and scipy.optimize); numba's own start-up loads scipy.linalg
    for its linear-algebra support, so on the default backend only our modules are checked."""
    ours = ("scipy.optimize", "scipy.special", "scipy.spatial")
    code = ("import sys, uuv_env; assert not [m for m in sys.modules if m.startswith('scipy')]; "
            "uuv_env.make_env(backend='numpy').reset(seed=0); "
            "assert not [m for m in sys.modules if m.startswith('scipy')]; "
            "uuv_env.make_env().reset(seed=0); "
            f"bad = [m for m in sys.modules if m.startswith({ours!r})]; assert not bad, bad; "
            "uuv_env.make_env('reform-v2').reset(seed=0); assert 'scipy.optimize' in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)
