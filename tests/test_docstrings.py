"""The documentation is checked: every public name has a docstring, and every parameter of a
public function is documented in it."""

import enum
import inspect
import re
import typing

import pytest

import shoal

PUBLIC = [name for name in shoal.__all__ if not name.startswith("__") and name != "graph"]


@pytest.mark.parametrize("name", PUBLIC)
def test_public_name_has_a_docstring(name):
    obj = getattr(shoal, name)
    doc = inspect.getdoc(obj)
    assert doc and len(doc.splitlines()[0]) > 10, f"{name} lacks a summary line"


@pytest.mark.parametrize("name", [n for n in PUBLIC if inspect.isfunction(getattr(shoal, n))])
def test_every_parameter_is_documented(name):
    func = getattr(shoal, name)
    doc = inspect.getdoc(func)
    assert "Parameters" in doc or not inspect.signature(func).parameters, name
    for param in inspect.signature(func).parameters:
        assert re.search(rf"\b{param}\b", doc), f"{name}: parameter {param!r} undocumented"


def test_graph_functions_document_the_receiver_row_convention():
    from shoal import graph

    for func in (
        graph.Topology.from_adjacency,
        graph.Topology.from_edges,
        graph.Topology.from_networkx,
        graph.cycle,
    ):
        doc = inspect.getdoc(func)
        assert re.search(r"hears|receiver", doc), func.__qualname__


# ------------------------------------------------- every public object, as python-control
SECTION_HEADERS = ("Parameters", "Attributes", "Other Parameters")


def documented_names(doc: str) -> set[str]:
    """The names of the numpydoc entries (``name : type`` lines, or a bare ``name``) in the
    Parameters, Attributes and Other Parameters sections; ``a, b : type`` gives both."""
    names: set[str] = set()
    lines = doc.splitlines()
    section = None
    for k, line in enumerate(lines):
        if k + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[k + 1].strip()):
            section = line.strip()
            continue
        if section in SECTION_HEADERS and line and not line[0].isspace() and line[0] != "-":
            head = line.split(" : ")[0]
            names.update(part.strip().lstrip("*") for part in head.split(","))
    return names


#: A method -> the parameters its bases document (filled by :func:`public_objects`).
INHERITED: dict = {}


def inherited_names(owner: type, attr: str) -> set[str]:
    """The parameters the bases of ``owner`` document for its method ``attr``.

    An interface's parameters are documented once, on the base (``Channel.heard``); an
    implementation refers to it and need not repeat them.
    """
    names: set[str] = set()
    for base in owner.__mro__[1:]:
        member = vars(base).get(attr)
        function = getattr(member, "__func__", member)
        if inspect.isfunction(function):
            names |= documented_names(inspect.getdoc(function) or "")
    return names


def public_objects():
    """(qualified name, object) of every public module, class, function and method."""
    import importlib
    import pkgutil

    for info in pkgutil.walk_packages(shoal.__path__, "shoal."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        module = importlib.import_module(info.name)
        yield info.name, module
        for name, obj in vars(module).items():
            target = getattr(obj, "py_func", obj)  # a numba function's Python source
            if name.startswith("_") or getattr(target, "__module__", None) != info.name:
                continue
            if inspect.isfunction(target):
                yield f"{info.name}.{name}", target
            elif inspect.isclass(obj):
                yield f"{info.name}.{name}", obj
                for attr, member in vars(obj).items():
                    function = getattr(member, "__func__", member)  # class/static methods
                    if not attr.startswith("_") and inspect.isfunction(function):
                        INHERITED[function] = inherited_names(obj, attr)
                        yield f"{info.name}.{name}.{attr}", function


def _cli_help(function, name: str) -> bool:
    """Whether ``name`` is a typer option or argument with a help text (an alias too)."""
    try:
        hint = typing.get_type_hints(function, include_extras=True).get(name)
    except Exception:  # annotations that do not resolve here: not a CLI option
        return False
    return any(getattr(m, "help", None) for m in getattr(hint, "__metadata__", ()))


def undocumented(qualname: str, obj) -> list[str]:
    from pydantic import BaseModel

    doc = inspect.getdoc(obj) or ""
    if len(doc.splitlines()[0] if doc else "") < 10:
        return [f"{qualname}: no summary line"]
    if inspect.ismodule(obj) or (inspect.isclass(obj) and issubclass(obj, BaseModel)):
        return []  # the schema's fields are the scenario keys, documented in docs/scenarios.md
    if inspect.isclass(obj) and issubclass(obj, enum.Enum):
        return []  # an enum is called with one of its values, which its docstring lists
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):  # a C-level constructor: nothing to document
        return []
    have = documented_names(doc) | INHERITED.get(obj, set())
    missing = []
    for parameter in signature.parameters.values():
        if (
            parameter.name in ("self", "cls")
            or parameter.name.startswith("_")
            or parameter.kind in (parameter.VAR_POSITIONAL, parameter.VAR_KEYWORD)
            or parameter.name in have
            or "help=" in str(parameter.annotation)  # a CLI option: its --help documents it
            or _cli_help(obj, parameter.name)
        ):
            continue
        missing.append(f"{qualname}: parameter {parameter.name!r} has no `name : type` entry")
    return missing


def test_every_public_object_documents_every_parameter():
    objects = list(public_objects())
    assert len(objects) > 350  # the walk reached the whole package (398 objects today)
    problems = [line for name, obj in objects for line in undocumented(name, obj)]
    assert not problems, "\n".join(problems)


def test_the_docstring_check_catches_a_missing_entry():
    def sample(alpha: int, beta: float) -> None:
        """A sample with one parameter documented.

        Parameters
        ----------
        alpha : int
            The documented one (beta is mentioned here but has no entry).
        """

    assert undocumented("sample", sample) == ["sample: parameter 'beta' has no `name : type` entry"]
    assert documented_names("x\n\nAttributes\n----------\na, b : float\n    Two.\n") == {"a", "b"}


def test_an_implementation_may_refer_to_its_base_for_parameters():
    class Base:
        def heard(self, ex: float, t: float) -> None:
            """What is heard.

            Parameters
            ----------
            ex : float
                An error.
            t : float
                A time.
            """

    class Kind(Base):
        def heard(self, ex: float, t: float, extra: int = 0) -> None:
            """The kind's answer (:meth:`Base.heard`)."""

    INHERITED[Kind.heard] = inherited_names(Kind, "heard")
    # ex and t come from the base; extra is the kind's own and must be documented
    assert undocumented("Kind.heard", Kind.heard) == [
        "Kind.heard: parameter 'extra' has no `name : type` entry"
    ]
