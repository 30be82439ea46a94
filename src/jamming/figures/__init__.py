"""The paper's figures and our extra ones, one module per figure, named as its output file.

Each module has a pure ``plot_*`` function that draws from arrays or DataFrames (tested
directly) and a ``make(<inputs>, <settings>, out_stem, formats)`` that reads the results
files through the stages' readers (``jamming.scaling.load_summary``, ``read_ladder``,
``read_forcevolume``, ``read_angoricity``, ``jamming.packings.load_series``) and
writes PDF and PNG through :func:`jamming.figures.style.save`. ``INPUTS`` and
``SETTINGS`` name the ``jamming figure <name>`` options it needs. Shared drawing helpers
live in :mod:`~jamming.figures.style` and :mod:`~jamming.figures.insets`; figure modules
do not import each other.

Figure modules must not recompute an upstream stage; the one exception is Figure 1,
which computes the two states of self stress of one tiny packing to draw them.
"""

#: Every figure: ``results/figures/<name>.<fmt>``, drawn by ``jamming.figures.<name>``.
FIGURES = (
    "fig1_method",
    "fig2_force_volume",
    "fig3_angoricity",
    "fig4_constants",
    "delta_z_collapse",
    "entropy_comparison",
)
