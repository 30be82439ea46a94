"""Packings stage: harmonic soft spheres in a periodic box, minimised along a pressure ladder.

Modules, one idea each: :mod:`~jamming.packings.space` (the minimum image),
:mod:`~jamming.packings.potential` (energy, forces, pressure, Hessian),
:mod:`~jamming.packings.neighbors` (Verlet lists), :mod:`~jamming.packings.contacts`
(contacts, rattlers, Delta Z), :mod:`~jamming.packings.fire` (FIRE 2.0),
:mod:`~jamming.packings.newton` (Newton polish in extended precision),
:mod:`~jamming.packings.minimize` (the minimiser), :mod:`~jamming.packings.ladder`
(the pressure ladder) and :mod:`~jamming.packings.series` (the series file and its
reader). The public entry points are re-exported here.
"""

from jamming.packings.contacts import (
    ContactCount,
    Contacts,
    count_contacts,
    find_contacts,
    shrink_to_delta_z,
    stable_mask,
    validate_packing,
)
from jamming.packings.fire import FireParameters, fire
from jamming.packings.ladder import (
    BranchEndError,
    ConvergenceError,
    LadderSettings,
    initial_step,
    next_step,
    run_ladder,
    target_pressure,
)
from jamming.packings.minimize import (
    MinimizationError,
    MinimizeOptions,
    MinimizeResult,
    contact_forces,
    extended_positions,
    minimize,
    residual,
)
from jamming.packings.neighbors import verlet_pairs
from jamming.packings.potential import (
    energy_and_forces,
    energy_and_pressure,
    hessian,
    mean_particle_volume,
    packing_fraction,
)
from jamming.packings.series import PackingSeries, load_series
from jamming.packings.space import minimum_image

__all__ = [
    "BranchEndError",
    "ContactCount",
    "Contacts",
    "ConvergenceError",
    "FireParameters",
    "LadderSettings",
    "MinimizationError",
    "MinimizeOptions",
    "MinimizeResult",
    "PackingSeries",
    "contact_forces",
    "count_contacts",
    "energy_and_forces",
    "energy_and_pressure",
    "extended_positions",
    "find_contacts",
    "fire",
    "hessian",
    "initial_step",
    "load_series",
    "mean_particle_volume",
    "minimize",
    "minimum_image",
    "next_step",
    "packing_fraction",
    "residual",
    "run_ladder",
    "shrink_to_delta_z",
    "stable_mask",
    "target_pressure",
    "validate_packing",
    "verlet_pairs",
]
