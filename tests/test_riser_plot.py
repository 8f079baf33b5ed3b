"""riser-cosim plot and the report's figures: files, axes, units, legends, readability."""
import math

import numpy as np
import pytest

from ssp.cli import main
from ssp.riser import plot, sweep

pytest.importorskip("matplotlib")

J = ("d", "e", "f")


def write_result(path, scale=1.0, spike=None, stations=True, seed=0):
    """A result CSV shaped like a riser run: tips, forces, commands, stations, a monitor."""
    t = np.round(np.arange(0, 201) * 0.06, 10)
    rng = np.random.default_rng(seed)
    columns = {}
    for k, j in enumerate(J):
        columns[f"plant.tip_{j}"] = 4 * np.exp(-t / (5 + k)) * np.cos(t)
        force = scale * 1e5 * np.sin(t + k) + rng.normal(0, 10, t.size)
        if spike is not None:
            force[spike] = 1e3 * scale * 1e5
        columns[f"actuator.force_{j}"] = force
        columns[f"actuator.command_{j}"] = 1.2 * force
        columns[f"controller.command_{j}"] = 1.2 * force
        if stations:
            for i in range(11):
                columns[f"plant.station_{j}[{i}]"] = columns[f"plant.tip_{j}"] * i / 10
    columns["controller.q_hat_d"] = np.ones_like(t)
    columns["plant.energy"] = 1e6 * np.exp(-t)
    names = list(columns)
    with open(path, "w") as f:
        f.write(",".join(["time", *names]) + "\n")
        for row in zip(t, *columns.values()):
            f.write(",".join(repr(float(x)) for x in row) + "\n")
    return path


@pytest.fixture
def figures(monkeypatch):
    """Every figure saved, by file name: (figure facts, legend texts)."""
    seen = {}
    original = plot.save

    def record(fig, path):
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        axes = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
        legends = [t.get_text() for leg in fig.legends for t in leg.get_texts()]
        legends += [t.get_text() for ax in axes if ax.get_legend()
                    for t in ax.get_legend().get_texts()]
        right = max(ax.get_window_extent(renderer).x1 for ax in axes)
        outside = all(leg.get_window_extent(renderer).x0 >= right - 1 for leg in fig.legends)
        seen[path.name] = {
            "axes": axes, "xlabels": [ax.get_xlabel() for ax in axes],
            "ylabels": [ax.get_ylabel() for ax in axes], "legend": legends,
            "legend_outside": outside and bool(fig.legends),
            "colours": {tuple(line.get_color()) if not isinstance(line.get_color(), str)
                        else line.get_color() for ax in axes for line in ax.get_lines()},
            "ylims": [ax.get_ylim() for ax in axes],
            "colorbars": [ax for ax in fig.axes if ax.get_label() == "<colorbar>"],
            "zlabels": [getattr(ax, "get_zlabel", lambda: "")() for ax in axes],
        }
        return original(fig, path)

    monkeypatch.setattr(plot, "save", record)
    return seen


def test_plot_one_result(tmp_path, capsys, figures):
    csv = write_result(tmp_path / "run.csv")
    assert main(["plot", str(csv)]) == 0
    out = capsys.readouterr().out
    for name in ("run_tips.png", "run_fig2_deflection.png", "run_fig3_command_force.png"):
        assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert name in out
    tips = figures["run_tips.png"]
    assert tips["ylabels"] == [f"plant.tip_{j} (m)" for j in J]
    assert tips["xlabels"][-1] == "t (s)"
    assert tips["legend"] == ["run"] and tips["legend_outside"]
    fig3 = figures["run_fig3_command_force.png"]
    assert fig3["ylabels"] == ["N"] * 3
    assert fig3["legend"] == ["run", "force u_j (actuator output)",
                              "command w_j (controller output)"]
    fig2 = figures["run_fig2_deflection.png"]
    assert fig2["zlabels"] == [f"{j} (m)" for j in J]
    assert set(fig2["xlabels"]) == {"t (s)"} and len(fig2["axes"]) == 3


def test_eight_variants_one_colour_each_legend_outside(tmp_path, figures):
    folder = tmp_path / "cmp"
    folder.mkdir()
    labels = [f"variant{i}" for i in range(8)]
    for i, label in enumerate(labels):
        write_result(folder / f"{label}.csv", scale=1 + 0.1 * i, stations=False, seed=i)
    assert main(["plot", str(folder), "--out", str(tmp_path / "figs"),
                 "--y-range", "shared"]) == 0
    fig3 = figures["fig3_command_force.png"]
    assert len(fig3["axes"]) == 3
    assert len(fig3["colours"]) == 8  # force and command of a variant share its colour
    assert fig3["legend"][:8] == labels and fig3["legend_outside"]
    assert "fig2_deflection.png" not in figures  # no stations, no surface


def test_a_spike_does_not_flatten_the_others(tmp_path, figures):
    results = [("calm", plot.ResultTable(write_result(tmp_path / "calm.csv"))),
               ("spiky", plot.ResultTable(write_result(tmp_path / "spiky.csv", spike=50)))]
    assert plot.choose_y_range(results, ["actuator.force_d"], "auto") == "per-variant"
    plot.plot_forces(results, tmp_path / "auto.png")
    panels = figures["auto.png"]
    assert len(panels["axes"]) == 6  # a row of three directions per variant
    calm_top = max(abs(y) for y in panels["ylims"][0])
    assert calm_top < 1e6  # its own range: the spike of 1e8 N is in the other row
    assert max(abs(y) for y in panels["ylims"][3]) > 1e7
    assert panels["ylabels"][0].startswith("calm") and panels["ylabels"][3].startswith("spiky")
    plot.plot_forces(results, tmp_path / "shared.png", y_range="shared")
    assert len(figures["shared.png"]["axes"]) == 3
    calm = [("a", results[0][1]), ("b", results[0][1])]
    assert plot.choose_y_range(calm, ["actuator.force_d"], "auto") == "shared"


def test_vars_chooses_the_columns_with_their_units(tmp_path, capsys, figures):
    csv = write_result(tmp_path / "run.csv")
    assert main(["plot", str(csv), "--vars", "controller.q_hat_d, plant.energy",
                 "--out", str(tmp_path / "v")]) == 0
    assert (tmp_path / "v" / "run_columns.png").is_file()
    assert figures["run_columns.png"]["ylabels"] == ["controller.q_hat_d (1)",
                                                    "plant.energy (J)"]
    assert main(["plot", str(csv), "--vars", "plant.tip_x"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no column 'plant.tip_x'" in err


@pytest.mark.parametrize("content, needle", [
    (None, "file not found"), ("a,b\n1,2\n", "not a result CSV"),
    ("time,x\n0.0,zz\n", "not a result CSV"), ("time,x\n", "not a result CSV"),
])
def test_bad_results_are_one_line(tmp_path, capsys, content, needle):
    path = tmp_path / "r.csv"
    if content is not None:
        path.write_text(content)
    assert main(["plot", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("riser-cosim: error: plot") and err.count("\n") == 1 and needle in err


def test_without_matplotlib_plot_and_compare_say_so_in_one_line(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(plot, "have_matplotlib", lambda: False)
    csv = write_result(tmp_path / "run.csv")
    assert main(["plot", str(csv)]) == 1
    err = capsys.readouterr().err
    assert err == "riser-cosim: error: plot: figures need the plots extra: pip install " \
                  "'riser-cosim[plots]'\n"
    from ssp.riser.report import write_report

    warned = []
    paths = write_report([("run", plot.ResultTable(csv))], tmp_path / "rep", warn=warned.append)
    assert warned == ["no plots: figures need the plots extra: pip install 'riser-cosim[plots]'"]
    assert set(paths) == {"markdown", "csv"} and not list((tmp_path / "rep").glob("*.png"))


def _sweep_rows(settle):
    axes = [sweep.parse_grid("controller.k_d=1e6,4e6,1.6e7"),
            sweep.parse_grid("actuator.effectiveness_d=0.3,1")]
    cases = sweep.grid_cases(axes)
    rows = []
    for case in cases:
        row = {"case": case.number, "status": "ok", "error": ""}
        for j in J:
            row[f"settling_{j}"] = settle(case)
        rows.append(row)
    return rows, cases, axes


def test_sweep_never_settles_apart_and_coloured(tmp_path, figures):
    rows, cases, axes = _sweep_rows(lambda case: math.inf)
    assert sweep.plot_settling(rows, cases, axes, tmp_path / "none.png") is not None
    fig = figures["none.png"]
    assert fig["colorbars"], "the colouring by the second parameter is there"
    strips, main_axes = fig["axes"][:3], fig["axes"][3:]
    assert all(ax.collections for ax in strips)           # the x marks, in the strip
    assert not any(ax.collections for ax in main_axes)    # nothing on the time axis
    assert fig["ylabels"][3] == "settling into 0.5 m (s)"
    marks = strips[0].collections[0]
    assert len(marks.get_offsets()) == 6
    assert len({tuple(c) for c in marks.get_facecolors()}) == 2  # coloured by effectiveness
    assert len({y for _, y in marks.get_offsets()}) == 2          # one level per colour

    def some(case):
        return 20.0 + case.number if case.number % 2 else math.inf
    rows, cases, axes = _sweep_rows(some)
    sweep.plot_settling(rows, cases, axes, tmp_path / "some.png")
    fig = figures["some.png"]
    times = fig["axes"][3].collections[0].get_offsets()
    assert sorted(y for _, y in times) == [21.0, 23.0, 25.0]
    assert fig["axes"][3].get_ylim()[1] < 30  # no 'never' value stretched the time axis


@pytest.mark.integration
def test_plot_a_real_comparison(tmp_path, capsys, riser_folder, built_fmus, figures):
    riser = riser_folder("plot")
    out = tmp_path / "cmp"
    argv = ["compare", str(riser), "--stop", "1.2", "--out", str(out),
            "--swap", f"controller={built_fmus['none']}",
            "--swap", f"controller={built_fmus['pd']}@Kp_d=1e6"]
    assert main(argv) == 0, capsys.readouterr().err
    assert {"fig2_deflection.png", "fig3_command_force.png"} <= {p.name for p in out.iterdir()}
    assert main(["plot", str(out), "--out", str(tmp_path / "again")]) == 0
    assert figures["tips.png"]["legend"] == ["none", "pd(Kp_d=1e6)"]  # compare's labels
