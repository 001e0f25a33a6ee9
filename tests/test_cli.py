"""The command-line contract: JSON keys, readable tables, and exit status 2 on bad input."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from smismo.cli import main
from smismo.config import Configuration, load_config

TRIM_KEYS = {"p_p", "p_r", "x_vp", "x_vr", "Q_p", "Q_r", "v", "x_p"}
LINEARISE_KEYS = {"A", "B", "C", "D", "states", "inputs", "poles", "damping", "natural_frequency"}


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    status = main(list(argv))
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def test_trim_json_is_the_thesis_linearisation_point(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, err = _run(
        capsys, "trim", "--velocity", "0.03", "--load", "100kN", "--rod-pressure", "20bar", "--json"
    )
    assert status == 0, err
    document = json.loads(out)
    assert set(document) == TRIM_KEYS
    assert document["p_p"] == pytest.approx(77.7e5, abs=0.3e5)
    assert document["x_vr"] == pytest.approx(0.583, abs=0.006)
    assert document["x_p"] == pytest.approx(0.928)


def test_trim_negative_velocity_vertical_with_overrides(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = _run(
        capsys,
        "trim",
        "--velocity=-0.03",
        "--load",
        "100e3",
        "--piston-pressure",
        "155bar",
        "--vertical",
        "--mass",
        "12t",
        "--air-content",
        "1%",
        "--position",
        "500mm",
        "--json",
    )
    assert status == 0
    document = json.loads(out)
    assert document["x_vp"] < 0 and document["x_vr"] < 0
    assert document["x_p"] == pytest.approx(0.5)


def test_trim_table_4_1(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = _run(
        capsys, "trim", "--open", "1", "1", "--no-friction", "--load", "0", "--json"
    )
    assert status == 0
    document = json.loads(out)
    assert round(document["p_p"] / 1e5, 2) == 36.75
    assert round(document["p_r"] / 1e5, 2) == 62.64
    assert round(document["v"], 3) == 0.096


def test_trim_table_is_readable(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = _run(capsys, "trim")
    assert status == 0
    assert "piston pressure p_p" in out and "77.70" in out and "bar" in out
    assert "35.63" in out and "%" in out and "l/min" in out


def test_linearise_json(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = _run(capsys, "linearise", "--json")
    assert status == 0
    document = json.loads(out)
    assert set(document) == LINEARISE_KEYS
    assert document["states"] == ["v", "p_p", "p_r"]
    assert document["inputs"] == ["x_vp", "x_vr"]
    assert len(document["A"]) == 3 and len(document["B"][0]) == 2
    assert all(len(pole) == 2 for pole in document["poles"])
    assert len(document["damping"]) == len(document["natural_frequency"]) == 3
    complex_frequencies = [
        w for w, (_, im) in zip(document["natural_frequency"], document["poles"], strict=True) if im
    ]
    assert complex_frequencies[0] == pytest.approx(52.4, rel=0.02)


def test_linearise_variants_and_table(capsys: pytest.CaptureFixture[str]) -> None:
    status, out, _ = _run(
        capsys, "linearize", "--with-position", "--with-load-input", "--air-content", "0", "--json"
    )
    assert status == 0
    document = json.loads(out)
    assert document["states"] == ["x_p", "v", "p_p", "p_r"]
    assert document["inputs"] == ["x_vp", "x_vr", "F_ext"]
    status, out, _ = _run(capsys, "linearise", "--open", "0.5", "0.25")
    assert status == 0
    assert "rad/s" in out and "damping [%]" in out


def test_config_write_and_use(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "machine.toml"
    status, _, err = _run(capsys, "config", "--write", str(path))
    assert status == 0 and "wrote" in err
    assert load_config(path) == Configuration()
    path.write_text(path.read_text().replace("mass = 12000.0", "mass = 6000.0"))
    status, out, _ = _run(capsys, "trim", "--config", str(path), "--json")
    assert status == 0
    status, again, _ = _run(capsys, "trim", "--json")
    assert json.loads(out) == json.loads(again)  # mass does not enter the trim horizontally
    status, _, err = _run(capsys, "config", "--write", str(path))
    assert status == 2 and "exists" in err
    status, out, _ = _run(capsys, "config", "--config", str(path))
    assert status == 0 and "mass = 6000.0" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["trim", "--bogus"], "unrecognized arguments: --bogus"),
        (["trim", "--velocity", "fast"], "'fast' is not a number"),
        (["trim", "--load", "20bar"], "unknown unit 'bar' for a force"),
        (["trim", "--mass", "-5"], "load.mass = -5 kg is out of range"),
        (
            ["trim", "--air-content", "1.5"],
            r"fluid.air_content = 1.5 is out of range: allowed \[0, 1\)",
        ),
        (["trim", "--position", "3"], "outside the stroke"),
        (
            ["trim", "--velocity", "0.05", "--load", "270kN"],
            "x_vp would be 1.48, beyond the limit \\+1 by 0.48",
        ),
        (
            ["trim", "--rod-pressure", "2bar", "--piston-pressure", "80bar"],
            "not allowed with argument",
        ),
        (["trim", "--open", "1", "1", "--velocity", "0.03"], "cannot be combined with --velocity"),
        (["trim", "--open", "1.2", "0.5"], "x_vp = 1.2 is out of range"),
        (["trim", "--open", "1"], "expected 2 arguments"),
        (["trim", "--config", "/nonexistent/file.toml"], "no such configuration file"),
        (["linearise", "--rod-pressure", "300bar"], r"allowed \[0, 210\] bar"),
        (["frobnicate"], "invalid choice"),
    ],
)
def test_bad_input_is_one_line_and_status_2(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    status, out, err = _run(capsys, *argv)
    assert status == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("smismo: error:")
    assert __import__("re").search(message, lines[0]), lines[0]


def test_broken_config_file(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    path = tmp_path / "broken.toml"
    path.write_text("[load\nmass = 1\n")
    status, _, err = _run(capsys, "linearise", "--config", str(path))
    assert status == 2 and "not valid TOML" in err and len(err.strip().splitlines()) == 1


@pytest.mark.slow
def test_installed_console_script_exits_2_without_traceback() -> None:
    script = Path(sys.executable).with_name("smismo")
    completed = subprocess.run(
        [str(script), "trim", "--velocity", "0.05", "--load", "270kN"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert completed.returncode == 2
    assert "Traceback" not in completed.stderr
    assert "x_vp" in completed.stderr
    completed = subprocess.run(
        [sys.executable, "-m", "smismo", "--version"], capture_output=True, text=True, check=False
    )
    assert completed.returncode == 0 and completed.stdout.startswith("smismo ")


@pytest.mark.slow
def test_a_reader_that_stops_early_gets_no_traceback(tmp_path: Path) -> None:
    """``smismo ... | head`` closes the pipe: the command stops quietly with 141."""
    script = Path(sys.executable).with_name("smismo")
    command = [str(script), "analyse", "modes", "--json", "--count", "500"]
    with subprocess.Popen(
        [*command, "--out", str(tmp_path / "modes")],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    ) as process:
        assert process.stdout is not None and process.stderr is not None
        assert process.stdout.read(100)  # some of the JSON, far less than all of it
        process.stdout.close()
        error = process.stderr.read().decode()
        status = process.wait(timeout=120)
    assert status == 141 and error == ""


def test_progress_pads_every_line_to_one_width() -> None:
    import io

    from smismo.cli.progress import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    progress = Progress(stream=stream)
    progress(0, 3, "a long label that is longer than the thirty columns it gets")
    progress(1.5, 3, "short")
    progress.close()
    lines = stream.getvalue().split("\r")[1:]
    assert len({len(line) for line in lines[:3]}) == 1  # none longer, none shorter
    assert "short" in lines[1] and "1/3" in lines[1] and "s left" in lines[1]
    assert lines[-1] == "" and lines[2].strip() == ""
    quiet = Terminal()
    Progress(quiet=True, stream=quiet)(1, 3, "x")
    assert quiet.getvalue() == ""


_IMPORTED_BY = """
import sys
from smismo.cli import main
try:
    main(sys.argv[1:])
except SystemExit:
    pass
heavy = ("numba", "scipy", "matplotlib", "control", "smismo.cli.", "smismo.trim")
print(" ".join(sorted(m for m in sys.modules if m.startswith(heavy))))
"""


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--help"], {"smismo.cli._commands", "smismo.cli._parser"}),
        (["--version"], {"smismo.cli._commands", "smismo.cli._parser"}),
        (["scenario", "--help"], None),
        (["trim"], None),
    ],
)
def test_a_command_imports_only_what_it_needs(argv: list[str], expected: set[str] | None) -> None:
    done = subprocess.run(
        [sys.executable, "-c", _IMPORTED_BY, *argv], capture_output=True, text=True, check=True
    )
    loaded = set(done.stdout.split("\n")[-2].split())
    if expected is not None:
        assert loaded == expected
    elif argv[0] == "trim":  # the operating point, not the simulation, study or report
        assert "smismo.cli.system" in loaded and "smismo.trim" in loaded
        assert not {"smismo.cli.simulate", "smismo.cli.analyse", "matplotlib"} & loaded
    else:  # its own module, not the others'
        assert "smismo.cli.simulate" in loaded and "smismo.cli.system" not in loaded


@pytest.mark.parametrize(
    ("error", "expected"),
    [
        (ModuleNotFoundError("gone", name="smismo.control.gone"),
         "no module smismo.control.gone: a numba cache of another version of smismo"),
        (ModuleNotFoundError("gone", name="gone"), "internal error (ModuleNotFoundError: gone)"),
        (RuntimeError("boom"), "internal error (RuntimeError: boom); please report it"),
    ],
)  # fmt: skip
def test_an_unexpected_error_is_one_line_and_a_stale_cache_says_so(
    error: Exception, expected: str, capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    """A module of smismo that is not found is numba's cache of another version."""

    def fail(*args: object) -> None:
        raise error

    monkeypatch.setattr("smismo.cli.system.operating_point", fail)
    status, out, err = _run(capsys, "trim", "--velocity", "0.03")
    assert status == 1 and out == ""
    assert err.startswith(f"smismo: error: {expected}") and err.count("\n") == 1
