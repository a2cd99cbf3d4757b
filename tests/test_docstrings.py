"""The documentation is checked: every public name has a docstring, and every parameter of a
public function is documented in it."""

import inspect
import re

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
