"""The paper's figures and our extra ones, one module per figure.

Each module has a pure ``plot_*`` function that draws from arrays or DataFrames (tested
directly) and a ``make(...)`` that reads the results files through the stage readers
(``jamming.scaling.load_summary``, ``jamming.rigidity.load_rigidity``, ``jamming.io``) and
writes PDF and PNG through :func:`jamming.figures.style.save`.

Figure modules must not recompute an upstream stage; the one exception is Figure 1,
which computes the two states of self stress of one tiny packing to draw them.
"""

FIGURES = {
    "fig1": "fig1_method",
    "fig2": "fig2_force_volume",
    "fig3": "fig3_angoricity",
    "fig4": "fig4_constants",
    "delta_z_collapse": "delta_z_collapse",
    "entropy_comparison": "entropy_comparison",
}
