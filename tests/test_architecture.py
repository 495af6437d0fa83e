"""The package's architecture, checked from its source.

* imports (lazy ones included) go only downward through the layers of
  ``quadctl._architecture.LAYERS``, and there is no import cycle;
* channel names and aliases are written in one place, ``quadctl/channels.py``;
* every submodule imports as a module, and no exported function shadows it.
"""

from __future__ import annotations

import ast
import importlib
import pkgutil
import types
import warnings
from pathlib import Path

import pytest

import quadctl
from quadctl._architecture import LAYERS, layer_of
from quadctl.channels import aliases

ROOT = Path(quadctl.__file__).parent


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted(ROOT.rglob("*.py")):
        rel = path.relative_to(ROOT.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _package_of(module: str, path: Path) -> str:
    return module if path.name == "__init__.py" else module.rsplit(".", 1)[0]


def _imports(module: str, path: Path) -> set[str]:
    """quadctl modules imported anywhere in a file (module level or inside functions)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    pkg = _package_of(module, path)
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "quadctl" or a.name.startswith("quadctl."):
                    found.add(a.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = pkg.split(".")
                if node.level > 1:
                    base_parts = base_parts[: -(node.level - 1)]
                base = ".".join(base_parts)
                if node.module:
                    base = f"{base}.{node.module}"
            else:
                base = node.module or ""
                if not (base == "quadctl" or base.startswith("quadctl.")):
                    continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                found.add(sub if sub in MODULES else base)
    found.discard(module)
    return found


GRAPH = {m: _imports(m, p) for m, p in MODULES.items()}


def test_every_module_has_a_layer():
    for m in MODULES:
        layer_of(m)  # raises for a module outside every layer


def _rank(module: str) -> int:
    # the package root re-exports everything: it sits above every layer
    r = layer_of(module)
    return len(LAYERS) if r is None else r


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "quadctl"))
def test_imports_follow_the_layers(module):
    mine = _rank(module)
    bad = sorted(t for t in GRAPH[module] if _rank(t) > mine)
    assert not bad, (f"{module} (layer {LAYERS[mine][0]!r}) imports from higher layers: "
                     + ", ".join(f"{t} ({LAYERS[_rank(t)][0] if _rank(t) < len(LAYERS) else 'quadctl'})"
                                 for t in bad))


def _cycle():
    """A cycle among the module-level and lazy imports between modules, if any."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m):
        state[m] = 1
        stack.append(m)
        for t in GRAPH.get(m, ()):
            if t == "quadctl" or t not in GRAPH:
                continue
            # a package's __init__ importing its own submodules is not a cycle
            if t.startswith(m + "."):
                continue
            if m.startswith(t + ".") and t in MODULES and MODULES[t].name == "__init__.py":
                continue
            if state.get(t) == 1:
                return stack[stack.index(t):] + [t]
            if t not in state:
                c = visit(t)
                if c:
                    return c
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(GRAPH):
        if m != "quadctl" and m not in state:
            c = visit(m)
            if c:
                return c
    return None


def test_no_import_cycle():
    c = _cycle()
    assert c is None, "import cycle: " + " -> ".join(c)


def test_the_layer_check_catches_a_violation(tmp_path):
    """The checker itself: an upward import in a low layer is reported."""
    src = tmp_path / "fake.py"
    src.write_text("def f():\n    from .simulation import simulate\n")
    found = _imports("quadctl.params", src)
    assert "quadctl.simulation" in found
    assert _rank("quadctl.simulation") > _rank("quadctl.params")


# -----------------------------------------------------------------------------
# channel vocabulary
# -----------------------------------------------------------------------------
NAMES = set(aliases())


def _docstring_nodes(tree):
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            body = getattr(node, "body", [])
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                ids.add(id(body[0].value))
    return ids


def _is_str(n):
    return isinstance(n, ast.Constant) and isinstance(n.value, str)


def _channel_literals(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    hits = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.Tuple, ast.List, ast.Set)):
            elts = node.elts
            if len(elts) >= 2 and all(_is_str(e) for e in elts) and all(
                    e.value in NAMES for e in elts):
                hits.append(f"line {node.lineno}: {ast.unparse(node)}")
        elif isinstance(node, ast.Dict):
            keys = [k for k in node.keys if k is not None and _is_str(k) and k.value in NAMES]
            if len(keys) < 2:
                continue

            def meta(v):
                if _is_str(v):
                    return True
                if isinstance(v, (ast.Tuple, ast.List)):
                    return any(_is_str(e) for e in v.elts)
                return False

            vals = [v for k, v in zip(node.keys, node.values)
                    if k is not None and _is_str(k) and k.value in NAMES]
            if all(meta(v) for v in vals):
                hits.append(f"line {node.lineno}: a per-channel name/label dict "
                            f"{ast.unparse(node)[:80]}")
    return hits


@pytest.mark.parametrize("module", sorted(m for m in MODULES if m != "quadctl.channels"))
def test_channel_names_live_in_the_channel_table(module):
    hits = _channel_literals(MODULES[module])
    assert not hits, (f"{module}: channel tuples or alias maps outside quadctl/channels.py "
                      "(derive them from quadctl.channels):\n" + "\n".join(hits))


def test_the_literal_check_catches_an_alias_map(tmp_path):
    src = tmp_path / "fake.py"
    src.write_text('A = {"roll": "phi", "pitch": "theta"}\nB = ("phi", "theta", "psi", "z")\n'
                   'C = {"roll": (6, 1.1, 4.5), "pitch": (15, 0.9, 2.3)}\n')
    hits = _channel_literals(src)
    assert len(hits) == 2 and "line 1" in hits[0] and "line 2" in hits[1]


# -----------------------------------------------------------------------------
# modules import as modules
# -----------------------------------------------------------------------------
def _all_submodules():
    names = []
    for info in pkgutil.walk_packages(quadctl.__path__, prefix="quadctl."):
        names.append(info.name)
    return sorted(names)


@pytest.mark.parametrize("name", _all_submodules())
def test_every_submodule_imports_as_a_module(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)
        mod = importlib.import_module(name)
    assert isinstance(mod, types.ModuleType)
    parent, _, leaf = name.rpartition(".")
    attr = getattr(importlib.import_module(parent), leaf, None)
    assert attr is None or attr is mod, (
        f"{parent}.{leaf} is {attr!r}, not the module {name}: a name exported by {parent} "
        f"shadows the submodule")


def test_public_modules_define_all():
    missing = []
    for name in _all_submodules():
        if name.rsplit(".", 1)[-1].startswith("_"):
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DeprecationWarning)
            mod = importlib.import_module(name)
        if not hasattr(mod, "__all__"):
            missing.append(name)
    assert not missing, f"modules without __all__: {missing}"
