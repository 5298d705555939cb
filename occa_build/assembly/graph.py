"""The strip-rivet graph: strips are nodes, each pair of crossing strips one edge weighted by rivets."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from occa_build.assembly.kit import Kit


def rivet_matrix(kit: Kit) -> sp.csr_matrix:
    """Symmetric (S, S) matrix of rivet counts between strips."""
    n = kit.n_strips
    a, b = kit.rivet_inner, kit.rivet_outer
    ones = np.ones(len(a), np.int64)
    m = sp.coo_matrix((np.concatenate([ones, ones]), (np.concatenate([a, b]), np.concatenate([b, a]))),
                      shape=(n, n))
    return m.tocsr()
