"""The layout holds (issue 22): no import circle, no module over 400 lines.

Every import is read from the source, at module level and inside functions (and under
``TYPE_CHECKING``: a type-only circle is still a circle for a reader), and resolved to the
shoal module it names; ``from shoal import graph`` is an import of ``shoal.graph``.
"""

import ast
import re
from collections import defaultdict
from pathlib import Path

import shoal

SOURCE = Path(shoal.__file__).parent
#: Modules allowed past the size limit, each with its reason (none today). A module that
#: grows past the limit fails; one listed here that has shrunk below it fails too, so the
#: list stays true.
LONG_MODULES: dict[str, str] = {}
MAX_LINES = 400


def modules() -> dict[str, Path]:
    found = {}
    for path in SOURCE.rglob("*.py"):
        parts = ("shoal", *path.relative_to(SOURCE).with_suffix("").parts)
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        found[name] = path
    return found


def import_statements(found: dict[str, Path]):
    """Every import in the package: (module, node, the absolute module a from-import names)."""
    for name, path in found.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                yield name, node, None
            elif isinstance(node, ast.ImportFrom):
                if node.level:
                    base = package.split(".")[: len(package.split(".")) - node.level + 1]
                    yield name, node, ".".join(base + ([node.module] if node.module else []))
                else:
                    yield name, node, node.module or ""


def imports(found: dict[str, Path]) -> dict[str, set[str]]:
    """module -> the shoal modules it imports (anywhere in its file)."""
    graph: dict[str, set[str]] = defaultdict(set)
    for name, node, prefix in import_statements(found):
        if prefix is None:
            targets = [alias.name for alias in node.names]
        else:
            subs = (f"{prefix}.{alias.name}" for alias in node.names)
            targets = [sub if sub in found else prefix for sub in subs]
        for target in targets:
            while target not in found and "." in target:
                target = target.rpartition(".")[0]
            if target in found and target != name:
                graph[name].add(target)
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (Tarjan, iteratively)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is None:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    group = []
                    while True:
                        member = stack.pop()
                        on_stack.discard(member)
                        group.append(member)
                        if member == node:
                            break
                    if len(group) > 1:
                        found.append(sorted(group))
            elif child not in index:
                index[child] = low[child] = len(index)
                stack.append(child)
                on_stack.add(child)
                work.append((child, iter(sorted(graph.get(child, ())))))
            elif child in on_stack:
                low[node] = min(low[node], index[child])
    return found


def test_the_reader_finds_a_circle_it_is_shown():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert circles({"a": {"b"}, "b": set()}) == []


def test_no_import_circle():
    assert circles(imports(modules())) == []


def test_no_module_over_400_lines():
    long = {
        name: len(path.read_text(encoding="utf-8").splitlines()) for name, path in modules().items()
    }
    over = {name: n for name, n in long.items() if n > MAX_LINES and name not in LONG_MODULES}
    assert over == {}, over
    shrunk = [name for name in LONG_MODULES if long.get(name, 0) <= MAX_LINES]
    assert shrunk == [], f"no longer over {MAX_LINES} lines: drop from LONG_MODULES {shrunk}"


def test_every_import_inside_a_function_names_what_its_module_has():
    # a lazy import is only run when its function is: a name that moved away fails here,
    # not in a user's run (shoal.output.plots lost FigureWarning to a move once)
    import importlib

    found = modules()
    missing = []
    for name, node, target in import_statements(found):
        if target is None or not target.startswith("shoal"):
            continue
        module = importlib.import_module(target)
        for alias in node.names:
            if not hasattr(module, alias.name) and f"{target}.{alias.name}" not in found:
                missing.append(f"{name}: from {target} import {alias.name}")
    assert missing == [], missing


#: The layers, bottom first (docs/architecture.md draws them): a module may import its own
#: layer and those below it, never one above. The base modules at the package root sit at 0.
LAYERS = {
    "base": 0,
    "graph": 1,
    "formation": 1,
    "certify": 2,
    "channels": 3,
    "vehicles": 3,
    "sim": 4,
    "scenario": 5,
    "mission": 6,
    "output": 7,
    "runtime": 7,
    "reproduce": 8,
    "sweep": 8,
    "cli": 9,
    "shoal": 10,
}
#: What the certificates may never import: the engine, the channels' run paths, the
#: vehicles' simulation code, output, the CLI and everything above them. The loss and range
#: models (``channels.packet_loss``) are plain values the channel and the certificate share.
CERTIFY_MAY_READ = {"shoal.channels.packet_loss"}


def layer_of(module: str) -> str:
    parts = module.split(".")
    if module == "shoal":
        return "shoal"
    return parts[1] if parts[1] in LAYERS else "base"


def test_every_module_sits_in_a_layer():
    # a new package must be given its place: an unknown one would count as base
    packages = {path.parent.name for path in SOURCE.rglob("__init__.py") if path.parent != SOURCE}
    assert packages <= set(LAYERS), packages - set(LAYERS)


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import from a module to one in a higher layer."""
    upward = []
    for module, targets in graph.items():
        for target in targets:
            allowed = layer_of(module) == "certify" and target in CERTIFY_MAY_READ
            higher = target != "shoal" and LAYERS[layer_of(target)] > LAYERS[layer_of(module)]
            if higher and not allowed:
                upward.append(f"{module} -> {target}")
    return upward


def test_imports_run_down_the_layers():
    assert upward_imports(imports(modules())) == []


def test_the_layer_reader_sees_an_upward_import():
    graph = {
        "shoal.certify.channel": {"shoal.sim.engine", "shoal.errors", "shoal.graph.topology"},
        "shoal.certify.loss_estimate": {"shoal.channels.packet_loss"},
        "shoal.vehicles.torpedo": {"shoal.channels.packet_loss", "shoal.output.plots"},
    }
    assert upward_imports(graph) == [
        "shoal.certify.channel -> shoal.sim.engine",
        "shoal.vehicles.torpedo -> shoal.output.plots",
    ]


#: A probe of a kind's members: getattr/hasattr on a vehicle, channel, integrator, loop or
#: formation (or on ``self`` inside one). Their contracts are types; a member is declared.
PROBE = re.compile(
    r"\b(?:getattr|hasattr)\(\s*(?:self\b|[\w.]*(?:vehicle|channel|integrator|loop|formation)[\w.]*\s*,)"
)


def probes(text: str) -> list[str]:
    return [line.strip() for line in text.splitlines() if PROBE.search(line)]


def test_no_kind_is_probed_for_its_members():
    found = {name: probes(path.read_text(encoding="utf-8")) for name, path in modules().items()}
    assert {name: lines for name, lines in found.items() if lines} == {}


def test_the_probe_reader_sees_a_probe():
    assert probes('x = getattr(scenario.vehicle, "limits", None)\nok = getattr(spec, key)') == [
        'x = getattr(scenario.vehicle, "limits", None)'
    ]
    assert probes("kind = getattr(self, 'kind', 'hull')") == [
        "kind = getattr(self, 'kind', 'hull')"
    ]
    assert probes("fast = getattr(loop.channel, 'fast_path', None)") != []
    assert probes('cache = getattr(formation, "_cache", None)') != []


#: Functions allowed past the length limit, each with its reason. A compiled kernel is one
#: loop body that numba inlines whole; splitting it would cost a call per stage and agent.
LONG_FUNCTIONS: dict[str, str] = {}
MAX_FUNCTION_LINES = 80


def function_lengths(text: str) -> dict[str, int]:
    """Each function's lines of code, its docstring left out (a docstring documents, it
    does not branch)."""
    lengths = {}
    for node in ast.walk(ast.parse(text)):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            first = node.body[0]
            documented = isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
            start = first.end_lineno + 1 if documented and len(node.body) > 1 else first.lineno
            lengths[node.name] = max(lengths.get(node.name, 0), node.end_lineno - start + 1)
    return lengths


def test_no_function_over_80_lines():
    long = {
        f"{name}.{function}": n
        for name, path in modules().items()
        for function, n in function_lengths(path.read_text(encoding="utf-8")).items()
    }
    over = {k: n for k, n in long.items() if n > MAX_FUNCTION_LINES and k not in LONG_FUNCTIONS}
    assert over == {}, over
    shrunk = [k for k in LONG_FUNCTIONS if long.get(k, 0) <= MAX_FUNCTION_LINES]
    assert shrunk == [], f"no longer over {MAX_FUNCTION_LINES} lines: {shrunk}"


def test_the_length_reader_leaves_out_the_docstring():
    text = 'def f(x):\n    """Doc.\n\n    More.\n    """\n    y = x\n    return y\n'
    assert function_lengths(text) == {"f": 2}
