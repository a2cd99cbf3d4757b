"""The Laplacian spectrum of a topology: its eigenvalues, lambda_2 and u1~.

:class:`LaplacianSpectrum` is the part of :class:`shoal.graph.Topology` that answers for
L = diag(W 1) - W: dense eigenvalues up to :data:`DENSE_SPECTRUM_LIMIT` agents, and above
it lambda_2 (or a certified bound on its real part) block by block over the strongly
connected components, and the left null vector u1~ of Lemma 5.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy.sparse as sp

from shoal.errors import ScenarioError
from shoal.graph.smallest_real_part import (
    SmallestRealPart,
    estimated_smallest_real,
    smallest_real,
    smallest_real_part,
)
from shoal.graph.spectral_bounds import stationary_left_vector

#: Above this many agents the spectrum is not computed densely.
DENSE_SPECTRUM_LIMIT = 3000


class LaplacianSpectrum:
    """The spectral methods of :class:`~shoal.graph.Topology`.

    A mixin: it uses the topology's ``laplacian()``, ``spanning_tree()``,
    ``_strong_components()``, ``in_degree``, ``n_agents`` and ``_cache``.
    """

    _cache: dict[str, Any]

    def eigenvalues(self) -> np.ndarray:
        """All eigenvalues of L, sorted by real part then imaginary part (dense).

        The zero eigenvalue is set to exactly 0 when a spanning tree makes it simple.

        Raises
        ------
        ScenarioError
            For more than :data:`DENSE_SPECTRUM_LIMIT` agents (use :meth:`re_lambda2`).
        """
        if "eig" not in self._cache:
            if self.n_agents > DENSE_SPECTRUM_LIMIT:
                raise ScenarioError(
                    "topology",
                    f"{self.n_agents} agents is beyond the dense spectrum limit "
                    f"({DENSE_SPECTRUM_LIMIT}); use the sparse Re(lambda_2)",
                )
            values = np.linalg.eigvals(self.laplacian().toarray())
            # Gershgorin: every eigenvalue lies in [0, 2 d_max]; clean the rounding of the
            # guaranteed zero eigenvalue (rows of L sum to zero exactly).
            k = int(np.argmin(np.abs(values)))
            values[k] = 0.0
            values = np.where(
                np.abs(values.imag) < 1e-12 * (1 + np.abs(values)), values.real + 0j, values
            )
            order = np.lexsort((values.imag, values.real))
            self._cache["eig"] = values[order]
        return self._cache["eig"]

    def nonzero_eigenvalues(self) -> np.ndarray:
        """lambda_2..lambda_N: the spectrum less the (simple) zero eigenvalue (dense)."""
        values = self.eigenvalues()
        k = int(np.argmin(np.abs(values)))
        return np.delete(values, k)

    def lambda2(self) -> complex:
        """The non-zero eigenvalue with the smallest real part (Theorem 2's lambda_2).

        Dense up to :data:`DENSE_SPECTRUM_LIMIT` agents; above, by the routes of
        :func:`shoal.graph.smallest_real_part.smallest_real_part`. Where those prove only a lower bound
        (large random digraphs), this is ARPACK's estimate, which is not certified:
        :meth:`lambda2_real_part` says which.

        Raises
        ------
        ScenarioError
            With fewer than two agents, or when no route answers in its time budget.
        """
        if "lambda2" in self._cache:
            return self._cache["lambda2"]
        part = self.lambda2_real_part()
        if part.eigenvalue is not None:
            value = part.eigenvalue
        else:
            unproven = self._cache["unproven_blocks"]
            estimates = [estimated_smallest_real(block, deflate) for block, deflate in unproven]
            proven = [p.eigenvalue for p in self._cache["block_parts"] if p.eigenvalue is not None]
            value = smallest_real(np.array(estimates + proven))
        self._cache["lambda2"] = value
        return value

    def re_lambda2(self) -> float:
        """Re(lambda_2), the smallest real part of a non-zero Laplacian eigenvalue."""
        return float(self.lambda2().real)

    def lambda2_real_part(self) -> SmallestRealPart:
        """What is proven about Re(lambda_2): the eigenvalue, or a certified lower bound.

        Theorem 2's gain needs only a lower bound c <= Re(lambda_2): ``K2 = B2^T P / c``
        stabilises every eigenvalue with real part at least c.

        Raises
        ------
        ScenarioError
            With fewer than two agents, or when no route answers in its time budget.
        """
        if "lambda2_part" in self._cache:
            return self._cache["lambda2_part"]
        if self.n_agents < 2:
            raise ScenarioError("topology", "lambda_2 needs at least two agents")
        if self.n_agents <= DENSE_SPECTRUM_LIMIT:
            part = SmallestRealPart.exact(smallest_real(self.nonzero_eigenvalues()), "dense")
        else:
            part = self._sparse_lambda2_part()
        self._cache["lambda2_part"] = part
        return part

    def _sparse_lambda2_part(self) -> SmallestRealPart:
        # In the condensation order L is block triangular, so its spectrum is the union of
        # the spectra of the diagonal blocks L_CC of the strongly connected components.
        # A singleton block is its in-degree; a non-root block is a nonsingular M-matrix
        # whose smallest-real-part eigenvalue is real; only the root block holds lambda_1.
        tree = self.spanning_tree()
        n_comp, labels = self._strong_components()
        sizes = np.bincount(labels, minlength=n_comp)
        lap = self.laplacian()
        degree = self.in_degree
        root_label = int(labels[tree.roots[0]]) if tree.has_spanning_tree else -1
        parts: list[SmallestRealPart] = []
        unproven: list[tuple[sp.csr_array, bool]] = []
        single = (sizes[labels] == 1) & (labels != root_label)
        if single.any():
            parts.append(SmallestRealPart.exact(complex(degree[single].min()), "in-degree"))
        for c in np.flatnonzero(sizes > 1):
            members = np.flatnonzero(labels == c)
            block = sp.csr_array(lap[members][:, members])
            part = smallest_real_part(block, deflate=(c == root_label))
            parts.append(part)
            if part.eigenvalue is None:
                unproven.append((block, c == root_label))
        if not parts:
            raise ScenarioError("topology", "no non-zero eigenvalue")
        self._cache["block_parts"], self._cache["unproven_blocks"] = parts, unproven
        # the smallest bound is the graph's; it is the eigenvalue when its block proved one
        return min(parts, key=lambda p: (p.lower_bound, p.eigenvalue is None))

    def left_null_vector(self) -> np.ndarray:
        """u1~: the left eigenvector of L for eigenvalue 0 with ``u1~^T 1 = 1`` (Lemma 5).

        Non-negative, zero outside the root component. Computed on the root component only
        (which no outside agent influences) by a sparse solve with one equation replaced by
        the normalisation, or by power iteration of the reversed random walk for large
        components, so no dense eigendecomposition is needed.

        Raises
        ------
        ScenarioError
            Without a spanning tree (then the zero eigenvalue is not simple).
        """
        if "u1" in self._cache:
            return self._cache["u1"]
        tree = self.spanning_tree()
        if not tree.has_spanning_tree:
            raise ScenarioError(
                "topology", "u1~ is defined only with a spanning tree: " + tree.describe()
            )
        n = self.n_agents
        roots = np.asarray(tree.roots, dtype=np.int64)
        u = np.zeros(n)
        if roots.size == 1:
            u[roots[0]] = 1.0
        else:
            u[roots] = stationary_left_vector(self.laplacian()[roots][:, roots])
        self._cache["u1"] = u
        return u
