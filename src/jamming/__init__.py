"""jamming: force configurational entropy of jammed soft-sphere packings.

A plain Python package (the science) that the Snakemake workflow in this repository
wires into a DAG. Modules, one concern each: potential, neighbors, minimize, ladder,
contacts, rigidity, forcevolume, localpressure, angoricity, scaling, figures, io, cli.
"""

__version__ = "0.1.0"
