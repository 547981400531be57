"""The package's import rules, checked statically (ast only: nothing here imports the package).

Every ``import`` and ``from ... import`` in every module of ``reach_rl_ros`` is read, at module
level, inside functions and under ``if TYPE_CHECKING:`` alike, relative or absolute. A
``from package import name`` whose ``name`` is a submodule counts as an import of that
submodule; the implicit import of a package's ``__init__`` when one of its submodules is
imported is not counted (it would make every package a cycle with its own modules).

Rules (docs/ARCHITECTURE.md):

(a) no import cycles between modules;
(b) imports point down the layer order (or stay within a layer), never up;
(c) ``config`` imports nothing of the package outside ``config``; ``config`` and ``core`` import
    only the standard library and numpy besides the package; only ``robot/kinematics.py``
    imports Pinocchio; only ``nodes/`` and ``demo.py`` import rclpy or ROS message packages;
    only ``gym/`` and the package's ``__init__`` import gymnasium; only
    ``experiments/backends.py`` imports ray; nothing imports torch or Stable-Baselines3 but
    ``bench/peers/run_peers.py`` and ``run_her.py``, and they only inside functions (the main
    suite and the main install have neither: they are the ``[peers]`` extra);
(d) no module imports a private (``_name``) name from another module or reads a private
    attribute of another module (``module._name``); ``bench/`` and ``scripts/`` use the
    package's public names only as well.
"""

from __future__ import annotations

import ast
import itertools
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = "reach_rl_ros"

LAYERS = ("config", "core", "robot", "envs", "learners", "experiments", "gym", "coaching",
          "node_logic", "nodes", "top")
"""Lowest first. A module may import from its own layer and the layers before it."""

TOP_MODULES = {PACKAGE, f"{PACKAGE}.cli", f"{PACKAGE}.demo"}
PINOCCHIO_MODULES = {f"{PACKAGE}.robot.kinematics"}
RAY_MODULES = {f"{PACKAGE}.experiments.backends"}
PEERS_PACKAGES = {"torch", "stable_baselines3"}
PEERS_MODULES = {"bench.peers.run_peers", "bench.peers.run_her"}
"""The ``[peers]`` extra's packages, and the modules that may import them (in functions)."""
GYMNASIUM_LAYERS = {"gym"}
GYMNASIUM_MODULES = {PACKAGE}
"""The package's ``__init__`` registers the Gymnasium ids (through gym.registration)."""
ROS_MODULES = {f"{PACKAGE}.demo"}  # and everything in nodes/
ROS_PACKAGES = {"rclpy", "rosidl_runtime_py", "rosidl_parser", "ament_index_python", "launch",
                "launch_ros", "rosbag2_py", "message_filters", "tf2_ros", "tf2_py"}
"""Top-level names of ROS 2 Python packages besides the message packages (``*_msgs``,
``*_srvs``, ``*_interfaces`` and anything imported as ``<pkg>.msg``, ``.srv``, ``.action``)."""


@dataclass(frozen=True)
class Import:
    """One imported thing: ``target`` is a module's dotted name; ``name`` is set when a
    non-module name was taken from it (``from target import name``)."""

    importer: str
    line: int
    target: str
    name: str | None
    typing_only: bool

    def where(self) -> str:
        extra = ", under TYPE_CHECKING" if self.typing_only else ""
        return f"{self.importer} (line {self.line}{extra})"


@dataclass(frozen=True)
class Source:
    module: str
    path: Path
    tree: ast.Module

    @property
    def is_package(self) -> bool:
        return self.path.name == "__init__.py"


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def parse(path: Path, root: Path) -> Source:
    return Source(module_name(path, root), path,
                  ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))


def package_sources() -> list[Source]:
    return [parse(p, ROOT) for p in sorted((ROOT / PACKAGE).rglob("*.py"))]


def client_sources() -> list[Source]:
    """bench/ (with bench/peers/) and scripts/: not part of the layers, but users of the
    public API."""
    paths = sorted([*(ROOT / "bench").rglob("*.py"), *(ROOT / "scripts").glob("*.py")])
    return [parse(p, ROOT) for p in paths]


def is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _typing_only_nodes(tree: ast.Module) -> set[int]:
    """ids of the statements under ``if TYPE_CHECKING:`` / ``if typing.TYPE_CHECKING:``."""
    inside: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If):
            test = node.test
            name = (test.id if isinstance(test, ast.Name)
                    else test.attr if isinstance(test, ast.Attribute) else None)
            if name == "TYPE_CHECKING":
                for stmt in node.body:
                    inside.update(id(n) for n in ast.walk(stmt))
    return inside


def resolve_relative(source: Source, module: str | None, level: int) -> str:
    """The absolute module named by ``from <level dots><module> import ...`` in ``source``."""
    if level == 0:
        return module or ""
    package = source.module.split(".")
    if not source.is_package:
        package = package[:-1]
    if level - 1 > len(package) - 1:
        raise ValueError(f"{source.path}: relative import beyond the top-level package")
    base = package[:len(package) - (level - 1)]
    return ".".join(base + ([module] if module else []))


def imports_of(source: Source, known_modules: set[str]) -> Iterator[Import]:
    """Every import in ``source`` (any depth), with submodules taken by ``from`` resolved."""
    typing_only = _typing_only_nodes(source.tree)
    for node in ast.walk(source.tree):
        flag = id(node) in typing_only
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield Import(source.module, node.lineno, alias.name, None, flag)
        elif isinstance(node, ast.ImportFrom):
            base = resolve_relative(source, node.module, node.level)
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                if alias.name != "*" and sub in known_modules:
                    yield Import(source.module, node.lineno, sub, None, flag)
                else:
                    name = None if alias.name == "*" else alias.name
                    yield Import(source.module, node.lineno, base, name, flag)


def module_bindings(source: Source, known_modules: set[str]) -> dict[str, str]:
    """Names in ``source`` bound to modules by its imports (scope ignored): name → module."""
    bound: dict[str, str] = {}
    for node in ast.walk(source.tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.asname:
                    bound[alias.asname] = alias.name
                else:
                    top = alias.name.split(".")[0]
                    bound[top] = top
        elif isinstance(node, ast.ImportFrom):
            base = resolve_relative(source, node.module, node.level)
            for alias in node.names:
                if f"{base}.{alias.name}" in known_modules:
                    bound[alias.asname or alias.name] = f"{base}.{alias.name}"
    return bound


def private_module_attributes(source: Source, known_modules: set[str]) -> Iterator[str]:
    """``module._name`` reads in ``source``, as "line N: module._name"."""
    bound = module_bindings(source, known_modules)
    modules = set(known_modules)
    for node in ast.walk(source.tree):  # external modules this file imports, with parents
        if isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                modules.update(".".join(parts[:i]) for i in range(1, len(parts) + 1))
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            modules.add(node.module)
    for node in ast.walk(source.tree):
        if not (isinstance(node, ast.Attribute) and is_private(node.attr)):
            continue
        chain: list[str] = []
        value: ast.expr = node.value
        while isinstance(value, ast.Attribute):
            chain.append(value.attr)
            value = value.value
        if not (isinstance(value, ast.Name) and value.id in bound):
            continue
        owner = ".".join([bound[value.id], *reversed(chain)])
        if owner in modules and owner != source.module:
            yield f"line {node.lineno}: {owner}.{node.attr}"


def layer_of(module: str) -> str:
    if module in TOP_MODULES:
        return "top"
    parts = module.split(".")
    if len(parts) >= 2 and parts[1] in LAYERS:
        return parts[1]
    raise AssertionError(f"{module} belongs to no layer: add it to LAYERS in {__file__} and "
                         f"to docs/ARCHITECTURE.md")


def top_level(name: str) -> str:
    return name.split(".")[0]


def is_ros(name: str) -> bool:
    parts = name.split(".")
    return (parts[0] in ROS_PACKAGES or parts[0].endswith(("_msgs", "_srvs", "_interfaces"))
            or (len(parts) > 1 and parts[1] in {"msg", "srv", "action"}))


def is_internal(name: str) -> bool:
    return name == PACKAGE or name.startswith(PACKAGE + ".")


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (as a closed path of modules) per strongly connected component with one."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[set[str]] = []

    def visit(v: str) -> None:  # Tarjan; the package is small enough for recursion
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.add(w)
                if w == v:
                    break
            components.append(component)

    for v in sorted(graph):
        if v not in index:
            visit(v)

    cycles = []
    for component in components:
        start = min(component)
        if len(component) == 1 and start not in graph.get(start, ()):
            continue
        # breadth-first from start back to start, inside the component
        previous: dict[str, str] = {}
        frontier = [start]
        found = None
        while frontier and found is None:
            nxt = []
            for v in frontier:
                for w in sorted(graph.get(v, ()) & component):
                    if w == start:
                        found = v
                        break
                    if w not in previous:
                        previous[w] = v
                        nxt.append(w)
                if found is not None:
                    break
            frontier = nxt
        path = [start]
        v = found
        while v is not None and v != start:
            path.append(v)
            v = previous[v]
        cycles.append([start, *reversed(path[1:]), start])
    return cycles


# -- the package, read once ------------------------------------------------------------------

SOURCES = package_sources()
MODULES = {s.module for s in SOURCES}
IMPORTS = [imp for s in SOURCES for imp in imports_of(s, MODULES)]


def internal_imports() -> Iterable[Import]:
    return (i for i in IMPORTS if is_internal(i.target) and i.target != i.importer)


def report(title: str, lines: Iterable[str]) -> str:
    return title + "\n  " + "\n  ".join(sorted(set(lines)))


# -- the scanner itself ----------------------------------------------------------------------

def test_scanner_reads_every_kind_of_import(tmp_path: Path) -> None:
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from . import b\n")
    (pkg / "sub" / "b.py").write_text("X = 1\n_Y = 2\n")
    (pkg / "a.py").write_text(
        "from typing import TYPE_CHECKING\n"
        "import pkg.sub.b as bee\n"
        "if TYPE_CHECKING:\n    from pkg.sub import b\n"
        "def f():\n    from .sub.b import X, _Y\n    return bee._Y + bee.X\n")
    sources = [parse(p, tmp_path) for p in sorted(pkg.rglob("*.py"))]
    known = {s.module for s in sources}
    assert known == {"pkg", "pkg.sub", "pkg.sub.b", "pkg.a"}
    a = next(s for s in sources if s.module == "pkg.a")
    found = {(i.target, i.name, i.typing_only) for i in imports_of(a, known)}
    assert found == {("typing", "TYPE_CHECKING", False), ("pkg.sub.b", None, False),
                     ("pkg.sub.b", None, True), ("pkg.sub.b", "X", False),
                     ("pkg.sub.b", "_Y", False)}
    init = next(s for s in sources if s.module == "pkg.sub")
    assert [i.target for i in imports_of(init, known)] == ["pkg.sub.b"]
    assert list(private_module_attributes(a, known)) == ["line 7: pkg.sub.b._Y"]
    assert find_cycles({"x": {"y"}, "y": {"z"}, "z": {"x"}, "w": {"x"}}) == [["x", "y", "z", "x"]]
    assert find_cycles({"x": {"y"}, "y": set()}) == []


def test_the_package_is_read() -> None:
    assert {f"{PACKAGE}.cli", f"{PACKAGE}.robot.kinematics", f"{PACKAGE}.nodes"} <= MODULES
    lazy = [i for i in IMPORTS if i.importer == f"{PACKAGE}.cli" and i.target == f"{PACKAGE}.demo"]
    assert lazy, "the scanner missed cli.py's function-level import of demo"
    for module in MODULES:
        layer_of(module)  # every module is in a layer


# -- (a) cycles ------------------------------------------------------------------------------

def test_no_import_cycles() -> None:
    graph: dict[str, set[str]] = {m: set() for m in MODULES}
    lines: dict[tuple[str, str], Import] = {}
    for imp in internal_imports():
        graph[imp.importer].add(imp.target)
        lines.setdefault((imp.importer, imp.target), imp)
    cycles = find_cycles(graph)
    described = [
        " → ".join(cycle) + "  [" + "; ".join(
            lines[(a, b)].where() for a, b in itertools.pairwise(cycle)) + "]"
        for cycle in cycles]
    assert not cycles, report("import cycles (each edge's import in brackets):", described)


# -- (b) layers ------------------------------------------------------------------------------

def test_imports_point_down_the_layers() -> None:
    order = {layer: i for i, layer in enumerate(LAYERS)}
    upward = [
        f"{imp.where()} → {imp.target}: {layer_of(imp.importer)} may not import "
        f"{layer_of(imp.target)}"
        for imp in internal_imports()
        if order[layer_of(imp.importer)] < order[layer_of(imp.target)]]
    assert not upward, report(
        "upward imports (layer order, lowest first: " + " < ".join(LAYERS) + "):", upward)


# -- (c) what each layer may use -------------------------------------------------------------

def test_config_imports_only_config() -> None:
    outside = [f"{imp.where()} → {imp.target}" for imp in internal_imports()
               if layer_of(imp.importer) == "config" and layer_of(imp.target) != "config"]
    assert not outside, report("config is the leaf: it imports nothing of reach_rl_ros outside "
                               "config/:", outside)


def test_config_and_core_use_only_the_standard_library_and_numpy() -> None:
    allowed = set(sys.stdlib_module_names) | {"numpy"}
    foreign = [f"{imp.where()} → {imp.target}" for imp in IMPORTS
               if layer_of(imp.importer) in {"config", "core"} and not is_internal(imp.target)
               and top_level(imp.target) not in allowed]
    assert not foreign, report("config/ and core/ import only the standard library and numpy:",
                               foreign)


def test_only_robot_kinematics_imports_pinocchio() -> None:
    users = [f"{imp.where()} → {imp.target}" for imp in IMPORTS
             if top_level(imp.target) == "pinocchio" and imp.importer not in PINOCCHIO_MODULES]
    assert not users, report("only reach_rl_ros/robot/kinematics.py imports pinocchio:", users)


def test_only_experiments_backends_imports_ray() -> None:
    users = [f"{imp.where()} → {imp.target}" for imp in IMPORTS
             if top_level(imp.target) == "ray" and imp.importer not in RAY_MODULES]
    assert not users, report("only reach_rl_ros/experiments/backends.py imports ray:", users)


def test_only_gym_imports_gymnasium() -> None:
    users = [f"{imp.where()} → {imp.target}" for imp in IMPORTS
             if top_level(imp.target) == "gymnasium" and imp.importer not in GYMNASIUM_MODULES
             and layer_of(imp.importer) not in GYMNASIUM_LAYERS]
    assert not users, report("only reach_rl_ros/gym/ imports gymnasium:", users)


def test_only_bench_peers_imports_torch_and_sb3_and_only_in_functions() -> None:
    sources = [*SOURCES, *client_sources()]
    assert {s.module for s in sources} >= PEERS_MODULES, "a bench/peers runner is gone"
    known = MODULES | {s.module for s in sources}
    users = [f"{imp.where()} → {imp.target}" for s in sources for imp in imports_of(s, known)
             if top_level(imp.target) in PEERS_PACKAGES and s.module not in PEERS_MODULES]
    assert not users, report("only bench/peers/run_peers.py and run_her.py import torch "
                             "or stable_baselines3:", users)
    top_level_users = [
        f"{s.module} (line {node.lineno})" for s in sources if s.module in PEERS_MODULES
        for node in s.tree.body if isinstance(node, ast.Import | ast.ImportFrom)
        for imp in imports_of(Source(s.module, s.path, ast.Module([node], [])), known)
        if top_level(imp.target) in PEERS_PACKAGES]
    assert not top_level_users, report("bench/peers/run_*.py import torch and SB3 inside "
                                       "functions only, so that they import without them:",
                                       top_level_users)


def test_only_nodes_and_demo_import_ros() -> None:
    users = [f"{imp.where()} → {imp.target}" for imp in IMPORTS
             if is_ros(imp.target) and imp.importer not in ROS_MODULES
             and layer_of(imp.importer) != "nodes"]
    assert not users, report("only nodes/ and demo.py import rclpy or ROS message packages:",
                             users)


# -- (d) private names -----------------------------------------------------------------------

@pytest.mark.parametrize("scope", ["package", "bench+scripts"])
def test_no_private_names_from_other_modules(scope: str) -> None:
    sources = SOURCES if scope == "package" else client_sources()
    known = MODULES | {s.module for s in sources}
    found = []
    for source in sources:
        for imp in imports_of(source, known):
            if imp.target == source.module:
                continue
            private = [part for part in imp.target.split(".") if is_private(part)]
            if imp.name is not None and is_private(imp.name):
                found.append(f"{imp.where()}: from {imp.target} import {imp.name}")
            elif private:
                found.append(f"{imp.where()}: imports the private module {imp.target}")
        found.extend(f"{source.module} ({where})"
                     for where in private_module_attributes(source, known))
    assert not found, report("private names used across modules (make them public, or keep "
                             "the use inside their module):", found)
