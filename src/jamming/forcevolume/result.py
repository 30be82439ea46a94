"""What a solid-angle estimate returns, and how a method says it cannot give one.

:class:`SolidAngleResult` is the stage's :class:`jamming.estimate.Estimate`; the errors
are the refusals every method may raise. ``log_sphere_area`` turns a Gaussian cone
probability P into a solid angle V = |S^(k-1)| P (docs/science.md section 8). This
module computes nothing else.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from jamming.estimate import Estimate


@dataclass(kw_only=True)
class SolidAngleResult(Estimate):
    """Solid angle V of a cone on S^(k-1) (the force volume V_f for C = F), with its error.

    - ``value``: V itself. It may underflow to 0 where ``log_value`` is still right, so
      use ``log_value``.
    - ``stderr``: the one-sigma standard error of ``value`` (= ``value * log_stderr``).
    - ``log_value``, ``log_stderr``: log V and its standard error (= the relative error
      of V).
    - ``method``: what ran (``closed_form``, ``exact``, ``montecarlo``, ``rare_event``).
    - ``seconds``: wall time of the call.

    For exact closed forms both errors are 0; for the exact triangulation they are a
    quadrature error estimate; for Botev, Monte Carlo and the rare-event method they are
    statistical. ``converged`` is False when the method ran but its own checks say the
    number is not to be trusted.
    """

    log_value: float
    log_stderr: float
    method: str
    seconds: float


class SolidAngleError(RuntimeError):
    """A method could not produce a trustworthy number for this cone."""


class ExactRefused(SolidAngleError):
    """The exact method would exceed its budget, or Qhull failed."""


class InsufficientHits(SolidAngleError):
    """Plain Monte Carlo saw too few samples inside the cone to give a number."""

    def __init__(self, message: str, hits: int, n_samples: int, log_upper_bound: float):
        super().__init__(message)
        self.hits = hits
        self.n_samples = n_samples
        self.log_upper_bound = log_upper_bound


def log_sphere_area(k: int) -> float:
    """log |S^(k-1)| = log 2 + (k/2) log pi - lgamma(k/2), the area of the unit sphere in R^k."""
    return math.log(2.0) + 0.5 * k * math.log(math.pi) - math.lgamma(0.5 * k)


def make_result(
    log_p, log_stderr, k, method, start, converged=True, diagnostics=None
) -> SolidAngleResult:
    """Build a result from log P (Gaussian probability) and the SE of log P."""
    log_v = log_p + log_sphere_area(k) if np.isfinite(log_p) else -np.inf
    value = math.exp(log_v) if log_v > -745.0 else 0.0
    return SolidAngleResult(
        value=value,
        log_value=float(log_v),
        stderr=float(value * log_stderr),
        log_stderr=float(log_stderr),
        method=method,
        seconds=time.perf_counter() - start,
        converged=bool(converged),
        diagnostics=dict(diagnostics or {}),
    )
