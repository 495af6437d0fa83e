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


# -----------------------------------------------------------------------------
# the closed loop's vectors are read by the names of their layouts
# -----------------------------------------------------------------------------
_SIZES = {"nx", "nc", "nz", "ny", "ns", "nf", "nk"}
"""Names of vector sizes: arithmetic on them in an index is an offset into a vector."""
_VECTOR_READERS = ("quadctl.simulation.runs", "quadctl.simulation.results",
                   "quadctl.simulation.closedloop", "quadctl.simulation.rolls",
                   "quadctl.campaigns._engine", "quadctl.campaigns.monte_carlo",
                   "quadctl.campaigns.robust")
"""Modules that read the rolled state, the outputs, the scenario numbers or a
campaign's accumulators (the layouts live in quadctl.layout, and the steps
that lay the vectors out in quadctl.simulation.step and quadctl.stages)."""


def _numeric_offsets(path: Path, literals: bool) -> list:
    """Subscripts indexing by arithmetic on a vector size (``Z[:, nx + nc]``), and,
    with ``literals``, by an integer literal other than 0, 1 and -1 (``Y[:, 22:28]``)."""
    def arithmetic(node):  # the node's constants and names, through +, -, *, // only
        if isinstance(node, ast.BinOp):
            a, b = arithmetic(node.left), arithmetic(node.right)
            return a[0] + b[0], a[1] | b[1]
        if isinstance(node, ast.UnaryOp):
            return arithmetic(node.operand)
        if isinstance(node, ast.Constant) and type(node.value) is int:
            return [node.value], set()
        if isinstance(node, ast.Name):
            return [], {node.id}
        if isinstance(node, ast.Attribute):
            return [], {node.attr}
        return [], set()

    tree = ast.parse(path.read_text(), filename=str(path))
    hits = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.Subscript):
            continue
        parts = node.slice.elts if isinstance(node.slice, ast.Tuple) else [node.slice]
        bad = False
        for p in parts:
            for it in ([p.lower, p.upper, p.step] if isinstance(p, ast.Slice) else [p]):
                if it is None:
                    continue
                consts, names = arithmetic(it)
                if (isinstance(it, ast.BinOp) and names & _SIZES) or \
                        (literals and any(abs(c) > 1 for c in consts)):
                    bad = True
        if bad:
            hits.append(f"line {node.lineno}: {ast.unparse(node)}")
    return hits


@pytest.mark.parametrize("module", _VECTOR_READERS)
def test_closed_loop_vectors_are_read_by_name_not_by_offset(module):
    hits = _numeric_offsets(MODULES[module], literals=True)
    assert not hits, (f"{module} indexes a vector by a numeric offset; read it through its "
                      f"Layout (cl.state_layout, cl.output_layout, cl.scenario_layout...):\n"
                      + "\n".join(hits))


@pytest.mark.parametrize("module", sorted(m for m in MODULES
                                          if m not in ("quadctl.layout", "quadctl.stages",
                                                       "quadctl.simulation.step")))
def test_no_module_computes_offsets_from_vector_sizes(module):
    hits = _numeric_offsets(MODULES[module], literals=False)
    assert not hits, f"{module}: offsets computed from vector sizes:\n" + "\n".join(hits)


def test_the_offset_check_finds_the_offsets_it_forbids(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("a = Yv[:, 22:28]\nb = Z[-1, nx + nc + 1]\nc = zN[:, cl.nx + cl.nc]\n"
                   "d = Z[:, lay['x']]\ne = R[:, 0]\nf = y[-1]\n")
    hits = _numeric_offsets(src, literals=True)
    assert [h.split(":")[0] for h in hits] == ["line 1", "line 2", "line 3"]


# -----------------------------------------------------------------------------
# the model's structure key holds every option of the model
# -----------------------------------------------------------------------------
def _model_option_values():
    """For each constructor option of QuadrotorModel, two values that are both valid
    with the defaults of the others (found by trying each option's documented values)."""
    import inspect

    from quadctl.model import ACTUATIONS, ATTITUDES, FIDELITIES, QuadrotorModel

    from quadctl.airframes import RotorLayout

    candidates = {"actuation": ACTUATIONS, "fidelity": FIDELITIES,
                  "ideal_actuators": (False, True), "allocation": ("clip", "priority"),
                  "layout": (RotorLayout.plus(), RotorLayout.cross()),
                  "aerodynamics": (False, True), "motor_lag": (False, True),
                  "attitude": ATTITUDES}
    sig = inspect.signature(QuadrotorModel.__init__)
    options = [n for n in sig.parameters if n not in ("self", "params")]
    return options, candidates


def test_every_model_option_is_in_its_structure_key():
    """A model option missing from structure_key() would let two different models
    share (and silently reuse) one compiled closed loop."""
    from quadctl import QuadrotorParams
    from quadctl.model import QuadrotorModel

    options, candidates = _model_option_values()
    missing = [o for o in options if o not in candidates]
    assert not missing, (f"QuadrotorModel options {missing} have no test values here: add "
                         f"them to _model_option_values (and to structure_key)")
    base = QuadrotorModel()
    assert set(base.options()) == set(options), (
        f"QuadrotorModel.options() {sorted(base.options())} is not the constructor's "
        f"options {sorted(options)}")
    for o in options:
        for v in candidates[o]:
            if v == getattr(base, o):
                continue
            if o == "motor_lag":  # a lag needs its time constant
                m = QuadrotorModel(QuadrotorParams(tau_m=0.02), motor_lag=v)
                assert m.structure_key() != base.structure_key(), (o, v)
                continue
            try:
                m = QuadrotorModel(**{o: v})
            except ValueError:  # needs another option too: pair it with one that fits
                m = next(QuadrotorModel(**{o: v, p: w}) for p in options if p != o
                         for w in candidates[p] if _valid(o, v, p, w))
            assert m.structure_key() != base.structure_key(), (o, v)
            assert QuadrotorModel(m.params, **m.options()).structure_key() == m.structure_key()


def _valid(o, v, p, w):
    from quadctl.model import QuadrotorModel

    try:
        QuadrotorModel(**{o: v, p: w})
    except ValueError:
        return False
    return True


def test_the_closed_loop_cache_keys_on_the_model_structure():
    """Two models that differ in an option get two closed loops; equal ones share one."""
    from quadctl.model import QuadrotorModel

    sc = quadctl.Scenario.tilt(15, t_final=0.1)
    a = quadctl.closed_loop(QuadrotorModel(), quadctl.PID(), sc)
    b = quadctl.closed_loop(QuadrotorModel(quadctl.QuadrotorParams(mass=0.6)), quadctl.PID(), sc)
    c = quadctl.closed_loop(QuadrotorModel(fidelity="thesis"), quadctl.PID(), sc)
    assert a.structure is b.structure and a.structure is not c.structure
