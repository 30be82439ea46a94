"""Work-precision of the whole workflow: what each scene setting buys, per core-hour.

A finished scene is thinned one knob at a time without recomputing anything (every s-th
ladder step, fewer seeds, clusters per step, force-volume runs or force volumes per
Delta Z), the paper's constants are refitted with the stages' own fits and bootstrap
errors, and every setting is priced by the cost model (docs/stages/thinning.md).

Modules, in the order of the computation:

- :mod:`~jamming.thinning.settings`: the knobs and the settings they make
  (:class:`Knobs`, :func:`settings_for`, refusals of values a scene cannot be thinned to);
- :mod:`~jamming.thinning.scene`: the finished series in memory (:func:`load_scene`);
- :mod:`~jamming.thinning.thin`: one setting's series (:func:`thin_system`,
  :func:`thinned_targets`);
- :mod:`~jamming.thinning.refit`: its constants (:func:`refit_system`, :func:`shifts`);
- :mod:`~jamming.thinning.cost`: its core-hours (:func:`setting_cost`);
- :mod:`~jamming.thinning.table`: the long table and the cheapest setting per constant
  (:func:`work_precision`, :func:`cheapest`);
- :mod:`~jamming.thinning.charts`: one chart per constant (:func:`draw_all`).
- :mod:`~jamming.thinning.proxy`: the proxy check, a thinned ladder against a ladder
  really run at that step size (:func:`proxy_check`).

This package must not compute packings, force volumes or local pressures.
"""

from jamming.thinning.charts import draw_all, draw_constant
from jamming.thinning.cost import scene_config, setting_config, setting_cost
from jamming.thinning.proxy import PROXY_COLUMNS, proxy_check
from jamming.thinning.refit import CONSTANTS, refit_system, shifts
from jamming.thinning.scene import FinishedScene, FinishedSystem, load_scene
from jamming.thinning.settings import KNOBS, Knobs, SceneShape, Setting, settings_for
from jamming.thinning.table import CHEAPEST_COLUMNS, COLUMNS, cheapest, summary, work_precision
from jamming.thinning.thin import ThinnedSeries, ThinnedSystem, thin_system, thinned_targets

__all__ = [
    "CHEAPEST_COLUMNS",
    "COLUMNS",
    "CONSTANTS",
    "KNOBS",
    "PROXY_COLUMNS",
    "FinishedScene",
    "FinishedSystem",
    "Knobs",
    "SceneShape",
    "Setting",
    "ThinnedSeries",
    "ThinnedSystem",
    "cheapest",
    "draw_all",
    "draw_constant",
    "load_scene",
    "proxy_check",
    "refit_system",
    "scene_config",
    "setting_config",
    "setting_cost",
    "settings_for",
    "shifts",
    "summary",
    "thin_system",
    "thinned_targets",
    "work_precision",
]
