"""Fig. 3 as a reader checks it (jamming.figures.fig3_angoricity): every point drawn, the
residual panel, the paper's x range, four dimensions and three sizes."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from jamming import io
from jamming.angoricity import analyze, master_curve, write_curve, write_fit
from jamming.figures import fig3_angoricity, style
from jamming.testsystems.ladders import SyntheticSeries, gamma_ladder


def _system(d, N, seed):
    rng = np.random.default_rng(seed)
    P = np.logspace(-4, -2, 21)
    series = [SyntheticSeries(P, gamma_ladder(rng, P, 400), d=d, N=N, m=20) for _ in range(3)]
    return analyze(series, estimators=["logistic"], main_estimator="logistic", n_bootstrap=30)


@pytest.fixture(scope="module")
def systems():
    out = {}
    for i, (d, N) in enumerate((d, N) for d in (2, 3, 4, 5) for N in (256, 1024, 4096)):
        frame, doc = _system(d, N, i)
        out[(d, N)] = (frame[frame.estimator == "logistic"].reset_index(drop=True), doc)
    return out


def _points_drawn(ax):
    """Every marker drawn on an axis: (x, y, marker) of each Line2D with data."""
    rows = []
    for line in ax.lines:
        x, y = (np.asarray(v, dtype=float) for v in line.get_data())
        if line.get_marker() in (None, "None", "") or x.size == 0:
            continue
        rows += [(a, b, line.get_marker()) for a, b in zip(x, y)]
    return rows


def test_every_point_is_drawn_with_residuals_and_the_papers_range(systems, tmp_path):
    curves = dict(systems)
    # Two points of one system pushed to alpha - offset <= 0: on the bottom edge, not dropped.
    frame, doc = curves[(3, 1024)]
    frame = frame.copy()
    frame.loc[[18, 19], "alpha_scaled"] = [-1.0, 0.0]
    curves[(3, 1024)] = (frame, doc)
    fig = fig3_angoricity.plot_angoricity(curves, pd.DataFrame())
    main, res = fig.axes[0], fig.axes[1]
    n_steps = sum(len(f) for f, _ in curves.values())
    assert len(_points_drawn(main)) == n_steps
    assert len(_points_drawn(res)) == n_steps
    lo, hi = main.get_xlim()
    assert lo <= 1e-6 and hi >= 1e4
    edge = [p for p in _points_drawn(main) if p[2] == fig3_angoricity.EDGE_DOWN]
    assert len(edge) == 2 and all(p[1] == pytest.approx(main.get_ylim()[0]) for p in edge)
    # The residual panel shows y / (x^-1 + x^-1/2) of the same points.
    pts = fig3_angoricity.scaled(*curves[(2, 256)])
    np.testing.assert_allclose(pts["ratio"], pts["y"] / master_curve(pts["x"]), rtol=1e-12)
    drawn = {round(x, 12) for x, _, m in _points_drawn(res) if m == style.marker(256)}
    assert {round(x, 12) for x in pts["x"]} <= drawn
    # Four colours and three markers in the legend.
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {f"$d={d}$" for d in (2, 3, 4, 5)} <= set(labels)
    assert {f"$N={n}$" for n in (256, 1024, 4096)} <= set(labels)
    style.save(fig, tmp_path / "fig3", ("png",))
    assert (tmp_path / "fig3.png").stat().st_size > 10_000


def test_error_bars_are_the_refitted_ones(systems):
    frame, doc = systems[(2, 256)]
    pts = fig3_angoricity.scaled(frame, doc)
    np.testing.assert_allclose(pts["y_err"], frame["alpha_scaled_err"] * doc["P_c"], rtol=1e-12)
    assert np.all(np.isfinite(pts["y_err"])) and np.all(pts["y_err"] > 0)
    assert pts["in_fit"].dtype == bool


def test_make_reads_the_files_and_names_a_system_it_cannot_scale(systems, tmp_path, capsys):
    from jamming.scaling.summary import SUMMARY_COLUMNS, SUMMARY_KIND

    paths = []
    for (d, N), (frame, doc) in list(systems.items())[:3]:
        path = tmp_path / f"d{d}N{N}.csv"
        record = io.provenance("test", 0)
        write_curve(path, frame, doc, record)
        write_fit(tmp_path / f"d{d}N{N}_fit.json", doc, record)
        paths.append(path)
    summary = tmp_path / "summary.csv"
    table = _summary(systems).reindex(columns=SUMMARY_COLUMNS).assign(notes="")
    io.write_csv(summary, table, SUMMARY_KIND, io.provenance("test", 0))
    out = fig3_angoricity.make(paths, summary, "logistic", tmp_path / "fig3", ("png",))
    assert out[0].exists()
    bad = dict(systems[(2, 256)][1], P_c=None, note="c1 <= 0")
    write_fit(tmp_path / "d2N256_fit.json", {**bad, "estimators": {"logistic": bad}}, record)
    # the other systems are still drawn; the one without P_c is named, not dropped silently
    out = fig3_angoricity.make(paths, summary, "logistic", tmp_path / "x", ("png",))
    assert out[0].exists()
    assert "d=2, N=256: no P_c (c1 <= 0)" in capsys.readouterr().out
    for (d, N), (_, doc) in list(systems.items())[:3]:
        none = dict(doc, P_c=None, note="c1 <= 0")
        write_fit(
            tmp_path / f"d{d}N{N}_fit.json", {**none, "estimators": {"logistic": none}}, record
        )
    with pytest.raises(ValueError, match="no angoricity curve can be scaled: d=.*no P_c"):
        fig3_angoricity.make(paths, summary, "logistic", tmp_path / "y", ("png",))


def _summary(systems):
    rows = []
    for (d, N), (_, doc) in systems.items():
        rows.append(
            {"d": d, "N": N, "P_c": doc["P_c"], "P_c_err": doc["P_c_err"], "A": doc["A"],
             "A_err": doc["A_err"], "A_over_dm": doc["A_over_dm"]}
        )  # fmt: skip
    return pd.DataFrame(rows)
