"""Command-line adapters, one module per stage: parse arguments, call the package, write files.

Each module exposes ``register(subparsers)``. No science lives here.
"""


def add_config_hash(parser) -> None:
    """The ``--config-hash`` option every stage command takes for its provenance."""
    parser.add_argument(
        "--config-hash",
        default=None,
        help="hash of the workflow config, recorded in the output's provenance",
    )
