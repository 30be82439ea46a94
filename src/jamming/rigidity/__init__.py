"""Rigidity matrix, isostatic counting and the states of self stress of a packing.

For the contacts among stable particles (``jamming.packings.contacts``: the same contacts
and rattlers as the ladder) the stage builds the rigidity matrix R (docs/science.md
section 3), checks the counting N_contact - rank(R) = Delta Z + 1 with
rank(R) = d (N_stable - 1), and computes an orthonormal basis F of the states of self
stress, ker(R^T). The modules, in the order the data flows:

- :mod:`jamming.rigidity.matrix`: contact network, forces f* = (2/s)(1 - r/s), R;
- :mod:`jamming.rigidity.kernel`: the dense (SVD) and sparse (factor and projector)
  routes to rank(R), the smallest singular values and F;
- :mod:`jamming.linalg` (shared with the ladder's Newton): the nested dissection of the
  contact network and the multifrontal Cholesky of K = R'^T R' that the sparse route
  uses by default (the other factor is scipy's SuperLU);
- :mod:`jamming.rigidity.analysis`: :func:`analyze` and :func:`analyze_network`, the
  counting and the checks, :class:`RigidityResult`;
- :mod:`jamming.rigidity.series`: the per-step driver over a packings series, the
  ``rigidity_series`` file and its reader :func:`load_rigidity`.

This package must not find contacts or rattlers itself, move particles, or compute force
volumes.
"""

from jamming.rigidity.analysis import (
    RigidityResult,
    Tolerances,
    analyze,
    analyze_network,
    span_distance,
)
from jamming.rigidity.kernel import (
    DEFAULT_FACTORIZATION,
    DENSE_MAX_COLUMNS,
    FACTORIZATIONS,
    RANK_RTOL,
    SPARSE_MARGIN,
    SingularStiffness,
)
from jamming.rigidity.matrix import ContactNetwork, contact_forces, contact_network, rigidity_matrix
from jamming.rigidity.series import (
    KIND,
    STRING_FIELDS,
    TABLE_FIELDS,
    RigiditySeries,
    analyze_series,
    load_rigidity,
    step_name,
    step_record,
)

__all__ = [
    "DEFAULT_FACTORIZATION",
    "DENSE_MAX_COLUMNS",
    "FACTORIZATIONS",
    "KIND",
    "RANK_RTOL",
    "SPARSE_MARGIN",
    "STRING_FIELDS",
    "TABLE_FIELDS",
    "ContactNetwork",
    "RigidityResult",
    "RigiditySeries",
    "SingularStiffness",
    "Tolerances",
    "analyze",
    "analyze_network",
    "analyze_series",
    "contact_forces",
    "contact_network",
    "load_rigidity",
    "rigidity_matrix",
    "span_distance",
    "step_name",
    "step_record",
]
