"""Systems with known answers, shared by the tests, the benchmarks and the workflow.

As pymbar's ``testsystems``: every estimator of the package can be checked against
these, and the work-precision charts are drawn on them.

- :mod:`jamming.testsystems.cones`: cones with a closed-form solid angle (orthants,
  polygon cones, Weyl chambers, equicorrelated cones) and physics-like force cones;
- :mod:`jamming.testsystems.ladders`: synthetic local-pressure ladders with a known
  angoricity (gamma densities of states with known A and P_c);
- :mod:`jamming.testsystems.systems`: synthetic series for the scaling fits (Delta Z,
  V_f with known B, C, gamma).
"""

from jamming.testsystems.cones import *  # noqa: F403
from jamming.testsystems.ladders import *  # noqa: F403
from jamming.testsystems.systems import *  # noqa: F403
