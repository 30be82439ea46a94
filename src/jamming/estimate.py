"""The one shape of an estimate: value, standard error, convergence, diagnostics.

Every estimator of the package (force volume, rare-event probability, angoricity
differences, fitted constants) returns an :class:`Estimate` or a subclass of it, so a
user reads the uncertainty the same way everywhere: ``stderr`` is a one-sigma standard
error (``nan`` where none can be given, with the reason in ``diagnostics["note"]``);
``converged`` says whether the number can be trusted at all; ``diagnostics`` holds what
a user needs to judge it. In files the same standard error is the column or key
``<quantity>_err``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any


@dataclass
class Estimate:
    """A number with its one-sigma standard error and what is needed to trust it."""

    value: float
    stderr: float = math.nan
    converged: bool = True
    diagnostics: dict[str, Any] = field(default_factory=dict)

    def interval(self, z: float = 1.959963984540054) -> tuple[float, float]:
        """value -+ z stderr (95 % for the default z, if the error is Gaussian)."""
        return self.value - z * self.stderr, self.value + z * self.stderr
