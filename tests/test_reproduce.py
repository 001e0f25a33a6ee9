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

from smismo.cli import main
from smismo.config import Configuration, save_config
from smismo.params import SystemParameters, Valve

NOT_FINITE = re.compile(r"(?<![a-z])(nan|inf)(?![a-z])")
NUMBER = re.compile(r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?")


@pytest.fixture(scope="module")
def quick_report(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("reproduce") / "report"
    assert main(["reproduce", "--quick", "--quiet", "--out", str(folder)]) == 0
    return folder


def _named_files(report: str) -> set[str]:
    return set(re.findall(r"\((?:data|figures)/[^)]+\)", report))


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


def test_mat_file_holds_the_series(quick_report: Path) -> None:
    content = loadmat(quick_report / "data" / "smismo_thesis.mat")
    series = content["series_horizontal_lqi"]
    values = series["values"][0, 0]
    assert values.shape[1] == 10 and values.shape[0] == 10_000  # quick: 10 s at 1 kHz
    assert "comparison_vertical" in content


def test_html_is_self_contained(quick_report: Path) -> None:
    html = (quick_report / "report.html").read_text()
    figures = len(re.findall(r"\(figures/[^)]+\.png\)", (quick_report / "report.md").read_text()))
    assert html.count('src="data:image/png;base64,') == figures
    assert "http://" not in html and "https://" not in html


def _browser() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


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


def _run_reproduce(folder: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "smismo", "reproduce", "--quick", "--quiet", "--out", str(folder)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def _wait_until_working(folder: Path, process: subprocess.Popen[bytes]) -> None:
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        partial = list(folder.parent.glob(f".{folder.name}.partial-*"))
        if partial and list(partial[0].rglob("*.png")):
            return
        if process.poll() is not None:
            pytest.fail("reproduce finished before it could be interrupted")
        time.sleep(0.05)
    pytest.fail("reproduce did not start writing figures")


@pytest.mark.slow
@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_interrupted_run_leaves_the_previous_report(tmp_path: Path, how: signal.Signals) -> None:
    folder = tmp_path / "report"
    assert main(["reproduce", "--quick", "--quiet", "--out", str(folder)]) == 0
    before = {p.relative_to(folder): p.stat().st_mtime_ns for p in folder.rglob("*")}
    process = _run_reproduce(folder)
    _wait_until_working(folder, process)
    os.kill(process.pid, how)
    process.wait(timeout=60)
    if how == signal.SIGINT:
        assert process.returncode == 130
        assert not list(tmp_path.glob(".report.partial-*"))  # cleaned up on the way out
    after = {p.relative_to(folder): p.stat().st_mtime_ns for p in folder.rglob("*")}
    assert after == before  # the previous report, untouched
    rerun = _run_reproduce(folder)
    assert rerun.wait(timeout=120) == 0, rerun.stderr.read() if rerun.stderr else ""
    assert not list(tmp_path.glob(".report.*"))  # leftovers removed
    assert (folder / "report.html").stat().st_mtime_ns > before[Path("report.html")]


def test_bad_output_folder(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    assert main(["reproduce", "--quick", "--out", str(tmp_path / "no" / "such")]) == 2
    assert "does not exist" in capsys.readouterr().err
