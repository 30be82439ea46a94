"""``jamming localpressure``: cluster local pressures of every step of one packing series."""

from __future__ import annotations

from jamming import io
from jamming.commands import add_config_hash
from jamming.config import default
from jamming.localpressure import sample_packings_series, write_samples


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "localpressure",
        help="local pressures of clusters of m + 1 particles, every ladder step of one series",
        description=(
            "Reads a packings series HDF5 file and writes a localpressure_series HDF5 file:"
            " for every ladder step, n_clusters clusters (a particle and its m nearest"
            " neighbours), their local pressures Pi = kappa G / (d (m + 1)) and seeding"
            " particles; kappa = packing fraction of the reference step. Defaults are the"
            " scene schema's (localpressure.*)."
        ),
    )
    p.add_argument("--input", required=True, help="packing series (results/packings/...h5)")
    p.add_argument("--output", required=True, help="local-pressure series to write (.h5)")
    p.add_argument(
        "--m",
        type=int,
        default=default("localpressure.m"),
        help="neighbours per cluster (default: %(default)s)",
    )
    p.add_argument(
        "--n-clusters",
        type=int,
        default=default("localpressure.n_clusters"),
        help="clusters per packing (default: %(default)s)",
    )
    p.add_argument(
        "--reference-k",
        type=int,
        default=default("localpressure.reference_k"),
        help="ladder step whose packing fraction is kappa (default: %(default)s; 0 = P_start)",
    )
    p.add_argument(
        "--seed",
        type=int,
        default=None,
        help="seed of the cluster draws (default: the series' seed)",
    )
    add_config_hash(p)
    p.set_defaults(func=run, outputs=("output",), memory="localpressure")


def run(args) -> int:
    if args.m < 1:
        raise ValueError(f"--m={args.m}: expected at least 1 neighbour per cluster")
    if args.n_clusters < 1:
        raise ValueError(f"--n-clusters={args.n_clusters}: expected at least 1")
    series = sample_packings_series(
        args.input, args.m, args.n_clusters, args.seed, args.reference_k
    )
    record = io.provenance(
        args.config_hash,
        series.attrs["seed"],
        stage="localpressure",
        input=str(args.input),
        m=args.m,
        n_clusters=args.n_clusters,
    )
    write_samples(args.output, series, record)
    t = series.table
    print(
        f"localpressure: {len(t)} steps, P in [{t['P'].min():.3g}, {t['P'].max():.3g}],"
        f" kappa={series.kappa:.6g}, m={args.m}, {args.n_clusters} clusters per step"
        f" -> {args.output}"
    )
    return 0
