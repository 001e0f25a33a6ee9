"""``smismo reproduce``: the whole study into a report folder, checked end to end."""

from __future__ import annotations

import csv
import math
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from scipy.io import loadmat

from smismo._atomic import atomic_folder
from smismo.cli import main
from smismo.config import Configuration, save_config
from smismo.params import SystemParameters, Valve

NOT_FINITE = re.compile(r"(?<![a-z])(nan|inf)(?![a-z])")
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


def _named_files(report: str) -> set[str]:
    return set(re.findall(r"\((?:data|figures)/[^)]+\)", report))


@pytest.mark.slow
def test_every_named_table_and_figure_exists(quick_report: Path) -> None:
    text = (quick_report / "report.md").read_text()
    named = {name.strip("()") for name in _named_files(text)}
    assert len([n for n in named if n.startswith("figures/")]) >= 2 * 12  # PNG and SVG
    assert len([n for n in named if n.startswith("data/")]) >= 10
    for name in named:
        path = quick_report / name
        assert path.is_file() and path.stat().st_size > 50, name
    for section in (
        "Operating points",
        "Linear against nonlinear",
        "Poles along the stroke",
        "Coupling",
        "linear model (thesis Table 7.4)",
        "horizontal (thesis Table 7.6)",
        "vertical (thesis Table 7.8)",
    ):
        assert section in text, section
    for extra in (
        "report.html",
        "manifest.json",
        "config.toml",
        "scenario_horizontal.toml",
        "data/smismo_thesis.mat",
    ):
        assert (quick_report / extra).is_file(), extra


@pytest.mark.slow
def test_tables_hold_finite_numbers(quick_report: Path) -> None:
    tables = list((quick_report / "data").glob("*.csv"))
    assert len(tables) > 20
    for table in tables:
        with table.open() as stream:
            rows = list(csv.reader(stream))
        assert len(rows) > 1, table
        for row in rows[1:]:
            for cell in row:
                assert not NOT_FINITE.search(cell.lower()), (table, row)
                for number in NUMBER.findall(cell):
                    assert math.isfinite(float(number))


@pytest.mark.slow
def test_every_nonlinear_energy_balance_closes(quick_report: Path) -> None:
    """Pump energy against everything it went to: within 0.5 % on every nonlinear run."""
    closed = 0
    for table in (quick_report / "data").glob("*.csv"):
        with table.open() as stream:
            rows = {row[0]: row[1:] for row in csv.reader(stream) if row}
        share = rows.get("balance residual [% of pump]")
        if share is None:
            continue
        assert all(abs(float(cell)) < 0.5 for cell in share), table
        assert all(math.isfinite(float(cell)) for cell in rows["balance residual [kJ]"])
        closed += len(share)
    assert closed >= 30  # horizontal, vertical, full stroke, the controllers beyond


@pytest.mark.slow
def test_mat_file_holds_the_series(quick_report: Path) -> None:
    content = loadmat(quick_report / "data" / "smismo_thesis.mat")
    series = content["series_horizontal_lqi"]
    values = series["values"][0, 0]
    assert values.shape[1] == 10 and values.shape[0] == 10_000  # quick: 10 s at 1 kHz
    assert "comparison_vertical" in content


@pytest.mark.slow
def test_html_is_self_contained(quick_report: Path) -> None:
    html = (quick_report / "report.html").read_text()
    figures = len(re.findall(r"\(figures/[^)]+\.png\)", (quick_report / "report.md").read_text()))
    assert html.count('src="data:image/png;base64,') == figures
    assert "http://" not in html and "https://" not in html


def _browser() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


@pytest.mark.slow
def test_html_report_in_a_real_browser(quick_report: Path) -> None:
    executable = _browser()
    if executable is None:
        pytest.skip(
            "no Chromium on this machine and none could be installed "
            "(python3 dev.py test installs it where it can)"
        )
    playwright = pytest.importorskip(
        "playwright.sync_api", reason="playwright is in the [test] extra"
    )
    figures = len(re.findall(r"\(figures/[^)]+\.png\)", (quick_report / "report.md").read_text()))
    flags = [
        "--no-sandbox",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
    ]
    with playwright.sync_playwright() as driver:
        browser = driver.chromium.launch(executable_path=executable, args=flags)
        page = browser.new_page()
        errors: list[str] = []
        page.on("pageerror", lambda error: errors.append(str(error)))
        page.on(
            "console",
            lambda message: errors.append(message.text) if message.type == "error" else None,
        )
        page.goto((quick_report / "report.html").resolve().as_uri())
        images = page.eval_on_selector_all(
            "img", "images => images.map(i => [i.complete, i.naturalWidth])"
        )
        tables = page.eval_on_selector_all("table", "tables => tables.length")
        browser.close()
    assert errors == []
    assert len(images) == figures
    assert all(complete and width > 300 for complete, width in images)
    assert tables >= 10


def test_users_own_system_reports_unreachable_points(tmp_path: Path) -> None:
    small_valves = Valve(nominal_flow=10e-3 / 60)  # a quarter of the thesis' valves
    system = SystemParameters(piston_valve=small_valves, rod_valve=small_valves)
    config = tmp_path / "mine.toml"
    save_config(Configuration(system=system), config)
    folder = tmp_path / "report"
    assert (
        main(["reproduce", "--quick", "--quiet", "--config", str(config), "--out", str(folder)])
        == 0
    )
    text = (folder / "report.md").read_text()
    assert "unreachable" in text
    assert "user-configured system" in text
    assert "Not run: operating point unreachable" in text  # the linearisation point itself


_INTERRUPTIBLE = (
    "import runpy, signal, sys\n"
    "signal.signal(signal.SIGINT, signal.default_int_handler)\n"
    "sys.argv[0] = 'smismo'\n"
    "runpy.run_module('smismo', run_name='__main__', alter_sys=True)\n"
)
"""``python -m smismo`` with SIGINT as in a terminal, also where the tests run with it
ignored (a background job of a shell without job control inherits SIGINT ignored)."""


def _run_reproduce(folder: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-c", _INTERRUPTIBLE, "reproduce", "--quick", "--quiet", "--out",
         str(folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )  # fmt: skip


def _started(folder: Path) -> bool:
    """Whether a reproduce into ``folder`` has begun building its new report."""
    return bool(list(folder.parent.glob(f".{folder.name}.partial-*")))


def _snapshot(folder: Path) -> dict[Path, int]:
    return {p.relative_to(folder): p.stat().st_mtime_ns for p in folder.rglob("*")}


@pytest.mark.slow
def test_interrupted_runs_leave_the_previous_report(quick_report: Path, tmp_path: Path) -> None:
    """SIGINT and SIGKILL while the new report is being built: the previous report is
    untouched; SIGINT cleans up on the way out, and the next run clears what SIGKILL left.
    (That figure processes stop with a killed report is tested in test_report.py.)"""
    how = {"sigint": signal.SIGINT, "sigkill": signal.SIGKILL}
    folders = {name: tmp_path / name / "report" for name in how}
    for folder in folders.values():
        shutil.copytree(quick_report, folder)  # the previous report
    before = {name: _snapshot(folder) for name, folder in folders.items()}
    processes = {name: _run_reproduce(folder) for name, folder in folders.items()}
    deadline = time.monotonic() + 120
    while not all(_started(folder) for folder in folders.values()):
        assert time.monotonic() < deadline, "reproduce did not start"
        for name, process in processes.items():
            assert process.poll() is None, f"reproduce ({name}) ended before it was interrupted"
        time.sleep(0.05)
    time.sleep(1.0)  # well into the study
    for name, process in processes.items():
        os.kill(process.pid, how[name])
    for process in processes.values():
        process.wait(timeout=60)
    assert processes["sigint"].returncode == 130
    assert not list(folders["sigint"].parent.glob(".report.*"))  # cleaned up on the way out
    assert list(folders["sigkill"].parent.glob(".report.partial-*"))  # left behind
    for name, folder in folders.items():
        assert _snapshot(folder) == before[name]  # the previous report, untouched
    with atomic_folder(folders["sigkill"]) as fresh:  # the next run of any command
        (fresh / "report.md").write_text("new\n")
    assert not list(folders["sigkill"].parent.glob(".report.*"))  # leftovers removed
    assert (folders["sigkill"] / "report.md").read_text() == "new\n"


def test_bad_output_folder(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "no" / "such")]) == 2
    assert "does not exist" in capsys.readouterr().err
