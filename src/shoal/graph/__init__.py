"""Communication graphs: :class:`Topology`, the families users build, and their spectra.

Owns the weighted digraph in the receiver-row convention (paper §2.1, :mod:`.topology`), the
families users build (:mod:`.families`), and the Laplacian's spectrum with the answers that end
on a large fleet: lambda_2 and the left eigenvector (:mod:`.spectrum`), the smallest real part
of a block (:mod:`.smallest_real_part`, :mod:`.normal_blocks`) and its certified lower bounds
(:mod:`.spectral_bounds`), and the fleet's events and switching plans (:mod:`.events`). It may
import only the base modules (``errors``, ``limits``); every
layer above reads graphs from here. Users import ``shoal.graph.Topology`` and
``shoal.graph.cycle`` (``path``, ``star``, ``complete``, ``random``); inside shoal, modules
import the submodule that defines a name, never this facade.
"""

from shoal.graph.families import complete, cycle, path, random, star
from shoal.graph.spectrum import DENSE_SPECTRUM_LIMIT
from shoal.graph.topology import SpanningTreeReport, Topology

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
