"""Command-line adapters, one module per stage: parse arguments, call the package, write files.

Each module exposes ``register(subparsers)``. No science lives here.
"""
