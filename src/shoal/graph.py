"""Communication graphs: :class:`Topology` and the families users build (paper §2.1).

What a user imports: ``shoal.graph.Topology`` (defined in :mod:`shoal.topology`) and
``shoal.graph.cycle``, ``path``, ``star``, ``complete`` and ``random`` (in
:mod:`shoal.graph_families`). Inside shoal, modules import :mod:`shoal.topology` directly,
so this module sits above both and no import runs in a circle.
"""

from shoal.graph_families import complete, cycle, path, random, star
from shoal.graph_spectrum import DENSE_SPECTRUM_LIMIT
from shoal.topology import SpanningTreeReport, Topology

__all__ = [
    "DENSE_SPECTRUM_LIMIT",
    "SpanningTreeReport",
    "Topology",
    "complete",
    "cycle",
    "path",
    "random",
    "star",
]
