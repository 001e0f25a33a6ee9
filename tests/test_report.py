"""The report's pieces on their own: documents, tables, and prose computed from results."""

from __future__ import annotations

import csv
import dataclasses
import multiprocessing
import os
import re
import signal
import time
from pathlib import Path

import numpy as np
import pytest

from smismo.analysis import modes_along_stroke
from smismo.params import OperatingCondition, SystemParameters
from smismo.report.analysis_tables import coupling_series, modes_table, number
from smismo.report.document import Figure, Heading, Paragraph, Report, Table, to_html, to_markdown
from smismo.report.tables import comparison_table, markdown_table, write_table
from smismo.scenario import preset
from smismo.study.comparison import ComparisonRun, compare_controllers
from smismo.thesis.numbers import THESIS
from smismo.thesis.report.comparisons import linear_text, nonlinear_text
from smismo.thesis.report.introduction import listed
from smismo.thesis.report.operating_points import implied_weight_force
from smismo.thesis.report.writer import render_figures
from smismo.trim import find_operating_point

SYSTEM = SystemParameters()


def _blocks() -> list[Heading | Paragraph | Table | Figure]:
    return [
        Heading("1 A <section>"),
        Paragraph("Some **bold**, *italic* and `code` & more."),
        Table(
            name="numbers",
            caption="A table",
            header=("metric", "value [m/s]"),
            rows=(("v", "0.03"),),
        ),
        Figure(stem="plot", caption="A figure"),
    ]


def test_markdown_keeps_the_text_and_links_data_and_figures() -> None:
    text = to_markdown("Title", _blocks())
    assert text.startswith("# Title\n\n## 1 A <section>\n\nSome **bold**")
    assert "*Table: A table* ([data/numbers.csv](data/numbers.csv))" in text
    assert "| metric | value [m/s] |\n|:---|---:|\n| v | 0.03 |" in text
    assert "![A figure](figures/plot.png)" in text and "(figures/plot.svg)" in text


def test_html_escapes_marks_up_and_embeds_the_figures() -> None:
    page = to_html("Title <&>", _blocks(), {"plot": b"\x89PNG fake"})
    assert "<title>Title &lt;&amp;&gt;</title>" in page
    assert "<h2>1 A &lt;section&gt;</h2>" in page
    assert "<strong>bold</strong>, <em>italic</em> and <code>code</code> &amp; more" in page
    assert '<table id="numbers">' in page and "<td>0.03</td>" in page
    assert 'src="data:image/png;base64,iVBORyBmYWtl"' in page
    assert "http://" not in page and "https://" not in page


def test_report_collects_figures_and_tables() -> None:
    report = Report()
    report.add(*_blocks()[:3])
    report.figure("plot", "A figure", lambda: None)  # type: ignore[arg-type, return-value]
    assert [table.name for table in report.tables] == ["numbers"]
    assert list(report.figures) == ["plot"] and isinstance(report.blocks[-1], Figure)


def test_markdown_table_and_write_table(tmp_path: Path) -> None:
    assert markdown_table(["a [-]", "b [s]"], [["x", "1"]]) == (
        "| a [-] | b [s] |\n|:---|---:|\n| x | 1 |\n"
    )
    written = write_table(tmp_path, "t", ["a [-]", "b [s]"], [["x", "1"], ["y", "2"]])
    assert [path.name for path in written] == ["t.md", "t.csv"]
    assert (tmp_path / "t.csv").read_text() == "a [-],b [s]\nx,1\ny,2\n"


@pytest.fixture(scope="module")
def linear_runs() -> list[ComparisonRun]:
    scenario = dataclasses.replace(preset("thesis-linear"), duration=10.0)
    return compare_controllers(
        SYSTEM, OperatingCondition(), ["fsf", "lqi"], scenario, plant="linear"
    )


@pytest.fixture(scope="module")
def nonlinear_runs() -> list[ComparisonRun]:
    scenario = dataclasses.replace(
        preset("thesis-horizontal"), duration=10.0, tracking_time=0.25, noise_level=0.07
    )
    return compare_controllers(
        SYSTEM, OperatingCondition(), ["fsf-i", "lqg-i"], scenario, anti_windup=(False, True)
    )


def test_comparison_table_puts_the_thesis_beside_runs_without_anti_windup(
    nonlinear_runs: list[ComparisonRun],
) -> None:
    thesis = THESIS["controllers"]["table_7_6"]
    header, rows = comparison_table([run.summary for run in nonlinear_runs], thesis)
    assert header == ["metric", "fsf-i", "fsf-i+aw", "lqg-i", "lqg-i+aw"]
    rmse = next(row for row in rows if row[0] == "RMSE v [m/s]")
    assert rmse[1].endswith(f"({thesis['fsf-i']['rmse']:g})") and "(" not in rmse[2]
    assert rows[-1] == ["status", "ok", "ok", "ok", "ok"]
    under = next(row for row in rows if row[0] == "undershoot, stepinfo's convention [%]")
    assert under[1].endswith(f"({thesis['fsf-i']['undershoot']:g})")  # beside its convention
    own = next(row for row in rows if row[0] == "undershoot [%]")
    assert "(" not in own[1]
    residual = next(row for row in rows if row[0] == "balance residual [% of pump]")
    assert all(abs(float(cell)) < 0.5 for cell in residual[1:])
    plain_header, plain = comparison_table([run.summary for run in nonlinear_runs])
    assert plain_header == header and all("(" not in cell for row in plain for cell in row[1:])


def test_linear_text_follows_its_inputs(linear_runs: list[ComparisonRun]) -> None:
    thesis = THESIS["controllers"]["table_7_4"]
    text = linear_text(linear_runs, thesis)
    tau = {run.summary.controller: run.summary.step.time_constant for run in linear_runs}
    assert f"FSF {100 * (tau['fsf'] / thesis['fsf']['tau'] - 1):+.0f} %" in text
    assert "1 kHz controller" in text
    changed = {**thesis, "fsf": {**thesis["fsf"], "tau": 2 * tau["fsf"]}}
    assert "FSF -50 %" in linear_text(linear_runs, changed)


def test_nonlinear_text_follows_its_inputs(nonlinear_runs: list[ComparisonRun]) -> None:
    thesis = THESIS["controllers"]["table_7_6"]
    text = nonlinear_text(nonlinear_runs, thesis, "lqi", "horizontal", 80e5)
    assert "back-calculation, 0.25 s" in text  # the scenario's tracking time
    assert "the 7 % sensor noise on it is 5.6 bar" in text  # 7 % of 80 bar
    assert "FSF-I feeds the measured p_p back" in text
    assert "LQG-I estimates p_p from v and p_r" in text
    assert "(LQI best horizontal) does not hold here" in text
    undershoots = [thesis[name]["undershoot"] for name in ("fsf-i", "lqg-i")]  # those run
    assert f"{min(undershoots):g}-{max(undershoots):g} %" in text
    assert "closer to stepinfo's convention" in text
    other = nonlinear_text(nonlinear_runs, thesis, "lqg-i", "vertical", 150e5)
    assert "holds here" in other and "10.5 bar at the vertical operating pressure" in other


def test_implied_weight_force_follows_the_printed_row() -> None:
    op = find_operating_point(
        SYSTEM.with_mounting(vertical=True), velocity=0.03, external_force=100e3,
        rod_pressure=20e5,
    )  # fmt: skip
    row = next(r for r in THESIS["operating_points"]["rows"] if r["vertical"])
    assert implied_weight_force(row, op) == pytest.approx(118.5e3, abs=100.0)
    lower = {**row, "p_p": row["p_p"] - 1.0}
    assert implied_weight_force(row, op) - implied_weight_force(lower, op) == pytest.approx(
        SYSTEM.cylinder.piston_area * 1e5
    )


def test_analysis_tables() -> None:
    modes = modes_along_stroke(
        SYSTEM.without_friction(), OperatingCondition(), np.array([0.185, 0.928])
    )
    header, rows = modes_table([modes], {0.185: 103.7})
    assert header[-1] == "thesis ω_n [rad/s]" and [row[-1] for row in rows] == ["103.7", ""]
    assert number(float("nan")) == "n/a" and number(1234.5, 2) == "1.2e+03"
    assert listed(["a"]) == "a" and listed(["a", "b", "c"]) == "a, b and c"


def test_coupling_series_keeps_the_columns_asked_for() -> None:
    from smismo.analysis import coupling_along_stroke, default_frequencies

    coupling = coupling_along_stroke(SYSTEM, OperatingCondition(), [0.928], default_frequencies(5))
    header, columns = coupling_series(coupling, keep=("RGA number",))
    assert header == ["x_p [m]", "omega [rad/s]", "RGA number [-]"]
    assert all(column.shape == (5,) for column in columns)
    full, _ = coupling_series(coupling, singular_unit="SI per unit opening")
    assert "sigma_max [SI per unit opening]" in full and len(full) == 8


@pytest.mark.slow
def test_report_prose_has_no_number_it_did_not_compute(quick_report: Path) -> None:
    """The prose of the thesis' system states the numbers of this run: spot checks."""
    text = (quick_report / "report.md").read_text()
    horizontal = text.split("## 6 Nonlinear plant, horizontal")[1].split("## 7")[0]
    table = (quick_report / "data" / "comparison_horizontal.csv").read_text()
    best = re.search(r"tracks best \((\d\.\d+) m/s\)", horizontal)
    assert best is not None and best.group(1) in table  # the table holds the same RMSE
    assert "cut to 10 s" in text  # the quick report says how it was shortened


def _slow_figure() -> object:
    time.sleep(0.5)
    from smismo.report.output import new_figure

    figure, _ = new_figure()
    return figure


def _render_forever(folder: str) -> None:
    builders = {f"figure_{i}": _slow_figure for i in range(40)}
    render_figures(builders, Path(folder))  # type: ignore[arg-type]


@pytest.mark.slow
def test_figure_processes_stop_when_their_report_is_killed(tmp_path: Path) -> None:
    context = multiprocessing.get_context("fork")
    report = context.Process(target=_render_forever, args=(str(tmp_path),))
    report.start()
    deadline = time.monotonic() + 30
    while not list(tmp_path.glob("*.png")) and time.monotonic() < deadline:
        time.sleep(0.05)
    os.kill(report.pid, signal.SIGKILL)  # type: ignore[arg-type]
    report.join()
    time.sleep(2.0)  # longer than a figure: every child has seen its parent gone
    written = sorted(tmp_path.glob("*.png"))
    time.sleep(1.5)
    assert sorted(tmp_path.glob("*.png")) == written  # nobody is drawing any more
    assert 0 < len(written) < 40


def _quick_figure() -> object:
    from smismo.report.output import new_figure

    figure, axes = new_figure(width=2.0, height=1.5)
    axes[0, 0].plot([0.0, 1.0], [0.0, 1.0])
    axes[0, 0].set_xlabel("t [s]")
    return figure


def _broken_figure() -> object:
    raise RuntimeError("no data")


def test_every_figure_is_drawn_and_reported_once(tmp_path: Path) -> None:
    builders = {"slow": _slow_figure, **{f"quick_{i}": _quick_figure for i in range(5)}}
    seen: list[str] = []
    images = render_figures(
        builders,  # type: ignore[arg-type]
        tmp_path,
        progress=lambda done, total, label: seen.append(label),
        total=7,
    )
    assert sorted(seen) == sorted(f"figure {stem}" for stem in builders)
    assert set(images) == set(builders)
    assert all(image.startswith(b"\x89PNG") for image in images.values())
    assert all((tmp_path / f"{stem}.svg").read_text().count("<svg") == 1 for stem in builders)


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="figures are drawn here on one core")
def test_a_figure_that_fails_in_a_child_stops_the_others(tmp_path: Path) -> None:
    from smismo.errors import OutputError

    builders = {"broken": _broken_figure, **{f"slow_{i}": _slow_figure for i in range(8)}}
    with pytest.raises(OutputError, match="drawing the figures"):
        render_figures(builders, tmp_path)  # type: ignore[arg-type]
    assert multiprocessing.active_children() == []  # every child stopped and reaped
    assert len(list(tmp_path.glob("slow_*.png"))) < 8  # the slow ones were cut short


@pytest.mark.skipif((os.cpu_count() or 1) < 2, reason="figures are drawn here on one core")
def test_a_progress_display_that_fails_stops_the_children(tmp_path: Path) -> None:
    def progress(done: int, total: int, label: str) -> None:
        raise KeyboardInterrupt

    builders = {f"quick_{i}": _quick_figure for i in range(2)}
    builders.update({f"slow_{i}": _slow_figure for i in range(8)})
    with pytest.raises(KeyboardInterrupt):
        render_figures(builders, tmp_path, progress=progress)  # type: ignore[arg-type]
    assert multiprocessing.active_children() == []
    assert len(list(tmp_path.glob("slow_*.png"))) < 8


def test_a_figure_saved_twice_keeps_its_first_layout(tmp_path: Path) -> None:
    from smismo.report.output import save_figure

    figure = _quick_figure()
    save_figure(figure, tmp_path, "once", caption="a caption")  # type: ignore[arg-type]
    position = figure.axes[0].get_position().bounds  # type: ignore[attr-defined]
    save_figure(figure, tmp_path, "twice", caption="another")  # type: ignore[arg-type]
    assert figure.axes[0].get_position().bounds == position  # type: ignore[attr-defined]
    assert (tmp_path / "twice.svg").read_text().count("<svg") == 1


@pytest.mark.slow
def test_the_real_axis_section_states_its_own_runs(quick_report: Path) -> None:
    """Section 9: the realistic axis' table, and the verdict names its best run."""
    text = (quick_report / "report.md").read_text()
    section = text.split("## 9 On a real axis")[1].split("## 10")[0]
    rows = list(csv.DictReader((quick_report / "data" / "real_axis_horizontal.csv").open()))
    column = "RMSE v, real axis [mm/s]"
    best = min(rows, key=lambda row: float(row[column]))["controller"]
    assert f"on the real axis {best}" in section
    assert (quick_report / "data" / "real_axis.csv").exists()
    assert "Ranking over delay and dead band, vertical mounting" in section


@pytest.mark.slow
def test_the_metering_section_states_its_own_runs(quick_report: Path) -> None:
    """Section 10: the three ways on the press cycle, the modes' table and the Monte Carlo."""
    text = (quick_report / "report.md").read_text()
    section = text.split("## 10 Independent metering")[1].split("## 11")[0]
    data = quick_report / "data"
    rows = {row[0]: row[1:] for row in csv.reader((data / "metering_press_cycle.csv").open())}
    saved = rows["pump energy saved against normal [%]"]
    pump = [float(cell) for cell in rows["pump energy p_s Q_s [kJ]"]]
    assert float(saved[2]) == pytest.approx(100 * (1 - pump[2] / pump[0]), abs=0.2)
    assert float(saved[2]) > 0.0
    assert f"every mode saves {saved[2]} % of the pump energy" in section
    modes = {
        row[0]: row[1:] for row in csv.reader((data / "metering_press_cycle_modes.csv").open())
    }
    assert float(modes["time in high-side regen. [s]"][1]) > 0.0
    assert float(modes["lowest absolute chamber pressure [bar]"][1]) > 1.0
    saving = list(csv.DictReader((data / "metering_saving.csv").open()))
    assert [row["scenario"] for row in saving] == ["press-cycle"]
    assert (quick_report / "figures" / "metering_press_cycle.png").exists()
