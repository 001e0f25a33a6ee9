"""The exported C: compiled by the system's compiler, run in the loop against the plant."""

from __future__ import annotations

import ctypes
import dataclasses
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from smismo.control import PredictiveController, catalogue
from smismo.errors import ParameterError, ToolError
from smismo.export import _literals as literals
from smismo.export import describe
from smismo.export.c_code import (
    DATA,
    HEADER,
    SOLVER,
    SOURCE,
    Precision,
    controller_data,
    generate_c,
    write_c,
)
from smismo.export.in_the_loop import (
    CompiledController,
    SafeOutputWarning,
    _CompiledSession,
    _Instance,
    compile_controller,
)
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.simulation.setup import run_start
from smismo.study.comparison import build_controller, summarise
from smismo.study.real_axis import on_a_real_axis

SYSTEM = SystemParameters()
EXPORTABLE = [name for name in catalogue.names() if not catalogue.entry(name).predictive]
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wshadow", "-Wconversion")


def _built(name: str, scenario: str = "thesis-horizontal", anti_windup: bool | None = None):  # type: ignore[no-untyped-def]
    chosen = catalogue.entry(name).winds_up if anti_windup is None else anti_windup
    return build_controller(
        name, SYSTEM, OperatingCondition(), preset(scenario), anti_windup=chosen
    )


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", ["fsf", "lqg-i", "hinf", "lqi-gs"])
def test_the_c_compiles_without_a_warning_and_calls_no_library(
    name: str, precision: str, tmp_path: Path
) -> None:
    write_c(generate_c(describe(_built(name)), precision), tmp_path)  # type: ignore[arg-type]
    compiler = shutil.which("cc") or "gcc"
    subprocess.run(
        [compiler, *WARNINGS, "-O2", "-c", SOURCE, "-o", "controller.o"], cwd=tmp_path, check=True
    )
    # the source calls nothing (at -O2 the compiler may itself turn a zeroing loop into
    # memset, which every C runtime, freestanding ones too, provides)
    subprocess.run(
        [compiler, "-std=c99", "-O0", "-c", SOURCE, "-o", "plain.o"], cwd=tmp_path, check=True
    )
    undefined = subprocess.run(
        ["nm", "-u", "plain.o"], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.split()
    assert [symbol for symbol in undefined if symbol != "U"] == []  # no libc, no libm
    defined = subprocess.run(
        ["nm", "-g", "--defined-only", "controller.o"],
        cwd=tmp_path, capture_output=True, text=True, check=True,
    ).stdout  # fmt: skip
    exported = sorted(line.split()[-1] for line in defined.splitlines())
    assert exported == ["smismo_controller_init", "smismo_controller_step"]  # no global state
    header = (tmp_path / HEADER).read_text()
    assert "#define SMISMO_NY " + ("4" if catalogue.entry(name).scheduled else "3") in header


CASES = [
    *[
        (name, scenario)
        for name in EXPORTABLE
        for scenario in ("thesis-horizontal", "thesis-vertical")
    ],
    ("lqi-gs", "full-stroke"),
    ("lqg-i-gs", "full-stroke"),
]


TEMPLATE = Path(__file__).parents[1] / "src" / "smismo" / "export" / "templates" / SOURCE


@pytest.mark.parametrize(
    ("name", "precision"),
    [
        *((n, p) for n in ("fsf", "lqg-i", "lqi-gs") for p in ("double", "single")),
        ("mpc", "double"),
    ],
)
def test_the_source_template_compiles_as_it_is_with_warnings_as_errors(
    name: str, precision: Precision, tmp_path: Path
) -> None:
    """The source tree's template file, untouched, beside a controller's two headers."""
    description = describe(_built(name, "full-stroke" if name == "lqi-gs" else "thesis-horizontal"))
    (tmp_path / HEADER).write_text(generate_c(description, precision).header)
    (tmp_path / DATA).write_text(controller_data(description, precision))
    compiler = shutil.which("cc") or "gcc"
    subprocess.run(
        [compiler, *WARNINGS, "-O2", f"-I{tmp_path}", "-c", str(TEMPLATE), "-o",
         str(tmp_path / "template.o")],
        check=True,
    )  # fmt: skip
    # what an export writes is that template, with its data header's text (and a predictive
    # controller's solver, else nothing) in place of the lines that include them
    template = TEMPLATE.read_text()
    assert literals.template(SOURCE) == template
    solver = (TEMPLATE.parent / SOLVER).read_text() + "\n" if name == "mpc" else ""
    expected = template.replace(f'#if PREDICTIVE\n#include "{SOLVER}"\n#endif\n', solver)
    expected = expected.replace(f'#include "{DATA}"', controller_data(description, precision))
    assert generate_c(description, precision).source == expected


@pytest.mark.parametrize(("name", "scenario"), CASES)
def test_the_compiled_c_in_the_loop_is_the_simulator_s_controller(name: str, scenario: str) -> None:
    """Every exportable controller, with anti-windup where it has some: the same run."""
    controller = _built(name, scenario)
    chosen = preset(scenario)
    own = simulate(SYSTEM, controller, chosen)
    compiled = compile_controller(controller)
    assert isinstance(compiled, CompiledController) and compiled.label == controller.label
    in_the_loop = simulate(SYSTEM, compiled, chosen)
    assert np.max(np.abs(own.velocity - in_the_loop.velocity)) <= 1e-12  # m/s
    assert np.max(np.abs(own.command - in_the_loop.command)) <= 1e-10
    assert in_the_loop.completed == chosen.samples and in_the_loop.status[0] == "ok"


def test_without_anti_windup_too() -> None:
    controller = _built("lqi", anti_windup=False)
    scenario = dataclasses.replace(preset("thesis-horizontal"), duration=6.0, metrics_step=2.0)
    own = simulate(SYSTEM, controller, scenario)
    in_the_loop = simulate(SYSTEM, compile_controller(controller), scenario)
    np.testing.assert_allclose(in_the_loop.velocity, own.velocity, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", ["fsf-i", "lqi", "lqg-i", "hinf", "lqg-i-gs", "mpc-kf"])
def test_the_c_s_bumpless_start_is_the_simulator_s(name: str) -> None:
    controller = _built(name, "thesis-horizontal")
    scenario = preset("thesis-vertical")  # starts away from the linearisation point
    compiled = compile_controller(controller)
    ours = run_start(SYSTEM, controller, scenario).controller_state
    theirs = run_start(SYSTEM, compiled, scenario).controller_state
    np.testing.assert_allclose(theirs, ours, rtol=1e-12, atol=1e-300)


@pytest.mark.parametrize("name", ["lqi", "lqg-i", "lqi-gs"])
def test_single_precision_changes_the_tracking_little(name: str) -> None:
    controller = _built(name)
    scenario = preset("thesis-horizontal")
    double = summarise(simulate(SYSTEM, controller, scenario)).velocity_rmse
    single = summarise(simulate(SYSTEM, compile_controller(controller, "single"), scenario))
    assert single.velocity_rmse == pytest.approx(double, rel=1e-3)
    assert single.status == "ok"


def _instance(controller: CompiledController) -> tuple[ctypes.CDLL, type[ctypes.Structure]]:
    from smismo.export.in_the_loop import _Instance

    run = _Instance(controller)
    return run.library, type(run.struct)


def test_an_implausible_input_gives_the_safe_output_until_init() -> None:
    compiled = compile_controller(_built("lqg-i"))
    library, state_type = _instance(compiled)
    real = ctypes.c_double
    y0, r0, u0 = compiled.measurement_offset, compiled.reference_offset, compiled.command_offset
    state = state_type()
    y, r, u = (real * 3)(*y0), (real * 2)(*r0), (real * 2)(*u0)
    library.smismo_controller_init(ctypes.byref(state), y, r, u)
    out = (real * 2)()
    library.smismo_controller_step(ctypes.byref(state), y, r, out)
    assert state.fault == 0 and np.allclose(list(out), u0, atol=1e-12)
    for bad in (float("nan"), float("inf"), 1e12):
        y[1] = bad
        library.smismo_controller_step(ctypes.byref(state), y, r, out)
        assert state.fault == 1 and list(out) == [0.0, 0.0], bad
        y[1] = y0[1]
        library.smismo_controller_step(ctypes.byref(state), y, r, out)
        assert state.fault == 1 and list(out) == [0.0, 0.0]  # latched
        library.smismo_controller_init(ctypes.byref(state), y, r, u)
        library.smismo_controller_step(ctypes.byref(state), y, r, out)
        assert state.fault == 0 and np.allclose(list(out), u0, atol=1e-12)
    r[0] = float("nan")
    library.smismo_controller_init(ctypes.byref(state), y, r, u)
    assert state.fault == 1


@pytest.mark.parametrize("hold", [1.5, -1.0000001, float("inf"), float("nan"), 1e308])
def test_a_command_to_hold_outside_the_valve_range_is_a_fault(hold: float) -> None:
    compiled = compile_controller(_built("lqi"))
    library, state_type = _instance(compiled)
    real = ctypes.c_double
    state = state_type()
    y, r = (real * 3)(*compiled.measurement_offset), (real * 2)(*compiled.reference_offset)
    out = (real * 2)()
    library.smismo_controller_init(ctypes.byref(state), y, r, (real * 2)(hold, 0.5))
    assert state.fault == 1
    library.smismo_controller_step(ctypes.byref(state), y, r, out)
    assert list(out) == [0.0, 0.0]
    library.smismo_controller_init(ctypes.byref(state), y, r, (real * 2)(1.0, -1.0))
    assert state.fault == 0  # the limits themselves can be held


def test_an_overflowed_state_gives_the_safe_output() -> None:
    compiled = compile_controller(_built("lqi"))
    library, state_type = _instance(compiled)
    real = ctypes.c_double
    state = state_type()
    y, r = (real * 3)(*compiled.measurement_offset), (real * 2)(*compiled.reference_offset)
    out = (real * 2)()
    library.smismo_controller_init(ctypes.byref(state), y, r, (real * 2)(0.3, 0.5))
    state.z[0] = 1e308  # C z overflows to inf, and inf - inf is no number
    state.z[1] = -1e308
    library.smismo_controller_step(ctypes.byref(state), y, r, out)
    assert state.fault == 1 and list(out) == [0.0, 0.0]


def test_in_the_loop_a_refused_start_is_an_error_and_a_fault_a_warning() -> None:
    compiled = compile_controller(_built("lqi"))
    with pytest.raises(ParameterError, match="refuses this start"):
        compiled.bumpless_state(
            compiled.measurement_offset, compiled.reference_offset, np.array([2.0, 0.0])
        )
    session = compiled.session()
    z = compiled.bumpless_state(
        compiled.measurement_offset, compiled.reference_offset, compiled.command_offset
    )
    broken = compiled.measurement_offset * [1.0, 1.0, 500.0]  # p_r = 1000 bar: implausible
    session.step(z, compiled.measurement_offset, compiled.reference_offset)
    with pytest.warns(SafeOutputWarning, match="safe output at sample 1"):
        sample = session.step(z, broken, compiled.reference_offset)
    assert list(sample.command) == [0.0, 0.0]


def test_two_instances_do_not_interfere() -> None:
    """No global state: two structs stepped in turn are each the controller alone."""
    compiled = compile_controller(_built("lqg-i-gs"))
    library, state_type = _instance(compiled)
    real = ctypes.c_double
    rng = np.random.default_rng(1)
    inputs = compiled.measurement_offset + rng.normal(size=(200, 3)) * [3e-3, 5e5, 2e5]
    positions = rng.uniform(0.1, 1.7, size=200)
    r = (real * 2)(*compiled.reference_offset)
    start = (real * 4)(*compiled.measurement_offset, 0.9)
    hold = (real * 2)(*compiled.command_offset)

    def run(states: list[ctypes.Structure], order: list[int]) -> list[list[float]]:
        for state in states:
            library.smismo_controller_init(ctypes.byref(state), start, r, hold)
        out, commands = (real * 2)(), []
        for k in range(len(inputs)):
            for which in order:
                index = k if which == 0 else len(inputs) - 1 - k
                y = (real * 4)(*inputs[index], positions[index])
                library.smismo_controller_step(ctypes.byref(states[which]), y, r, out)
                if which == 0:
                    commands.append(list(out))
        return commands

    alone = run([state_type()], [0])
    assert run([state_type(), state_type()], [0, 1]) == alone
    assert run([state_type(), state_type()], [1, 0]) == alone


def test_the_object_code_has_no_data_and_no_bss(tmp_path: Path) -> None:
    """State lives only in the caller's struct: no writable file-scope memory at all."""
    write_c(generate_c(describe(_built("lqg-i-gs"))), tmp_path)
    compiler = shutil.which("cc") or "gcc"
    subprocess.run([compiler, "-std=c99", "-O2", "-c", SOURCE, "-o", "c.o"], cwd=tmp_path,
                   check=True)  # fmt: skip
    sizes = subprocess.run(
        ["size", "c.o"], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.splitlines()
    text, data, bss = (int(value) for value in sizes[1].split()[:3])
    assert text > 0 and data == 0 and bss == 0


PREDICTIVE = [name for name in catalogue.names() if catalogue.entry(name).predictive]


@pytest.mark.parametrize("real_axis", [False, True])
@pytest.mark.parametrize("scenario", ["thesis-horizontal", "thesis-vertical"])
@pytest.mark.parametrize("name", PREDICTIVE)
def test_a_predictive_controller_s_c_in_the_loop_is_smismo_s(
    name: str, scenario: str, real_axis: bool
) -> None:
    """The exported MPC, its programme solved by the C's own active-set solver, runs as
    smismo's (whose compiled loop solves it by smismo.control.box_qp)."""
    chosen = on_a_real_axis(preset(scenario)) if real_axis else preset(scenario)
    controller = build_controller(name, SYSTEM, OperatingCondition(), chosen, anti_windup=True)
    assert isinstance(controller, PredictiveController)
    ours = simulate(SYSTEM, controller, chosen)
    theirs = simulate(SYSTEM, compile_controller(controller), chosen)
    assert ours.solves > 100 and ours.fallbacks == 0  # the limits bind
    assert (theirs.solves, theirs.fallbacks) == (ours.solves, ours.fallbacks)
    assert theirs.completed == ours.completed == chosen.samples
    for signal in ("state", "command", "raw_command", "measurement"):
        if name == "mpc":  # measured states: the same statements, the same numbers
            assert np.array_equal(getattr(theirs, signal), getattr(ours, signal)), signal
        else:  # the Kalman filter's bumpless start differs in its last bits, as lqg-i's
            difference = np.abs(getattr(theirs, signal) - getattr(ours, signal)).max()
            assert difference <= 1e-9 * max(1.0, np.abs(getattr(ours, signal)).max()), signal


@pytest.mark.parametrize("name", PREDICTIVE)
def test_a_predictive_controller_s_c_is_strict_c99_that_calls_only_sqrt(
    name: str, tmp_path: Path
) -> None:
    """No warning, no writable file-scope memory, and of the libraries only sqrt."""
    write_c(generate_c(describe(_built(name))), tmp_path)
    compiler = shutil.which("cc") or "gcc"
    subprocess.run([compiler, *WARNINGS, "-O2", "-c", SOURCE, "-o", "controller.o"],
                   cwd=tmp_path, check=True)  # fmt: skip
    subprocess.run([compiler, "-std=c99", "-O0", "-c", SOURCE, "-o", "plain.o"], cwd=tmp_path,
                   check=True)  # fmt: skip
    undefined = subprocess.run(
        ["nm", "-u", "plain.o"], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.split()
    assert [symbol for symbol in undefined if symbol != "U"] == ["sqrt"]
    sizes = subprocess.run(
        ["size", "controller.o"], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.splitlines()
    text, data, bss = (int(value) for value in sizes[1].split()[:3])
    assert text > 0 and data == 0 and bss == 0
    assert "#define SMISMO_NV 40" in (tmp_path / HEADER).read_text()


@pytest.mark.parametrize("name", ["lqg-i", "lqi-gs", "mpc", "mpc-kf"])
def test_the_loop_s_struct_is_the_header_s(name: str, tmp_path: Path) -> None:
    """The ctypes struct of the loop has the size and field offsets of the header's."""
    controller = _built(name, "full-stroke" if name == "lqi-gs" else "thesis-horizontal")
    compiled = compile_controller(controller)
    state = type(_Instance(compiled).struct)
    names = [field[0] for field in state._fields_]
    (tmp_path / HEADER).write_text(compiled.code.header)
    offsets = "".join(f'    printf(" %zu", offsetof(smismo_controller, {n}));\n' for n in names)
    (tmp_path / "probe.c").write_text(
        '#include <stddef.h>\n#include <stdio.h>\n#include "smismo_controller.h"\n'
        f'int main(void)\n{{\n    printf("%zu", sizeof(smismo_controller));\n{offsets}'
        "    return 0;\n}\n"
    )
    compiler = shutil.which("cc") or "gcc"
    subprocess.run([compiler, "-std=c99", "probe.c", "-o", "probe"], cwd=tmp_path, check=True)
    printed = subprocess.run(
        ["./probe"], cwd=tmp_path, capture_output=True, text=True, check=True
    ).stdout.split()
    assert [int(v) for v in printed] == [ctypes.sizeof(state),
                                         *(getattr(state, n).offset for n in names)]  # fmt: skip


def test_a_predictive_controller_is_exported_in_double_precision_only() -> None:
    with pytest.raises(ParameterError, match="double precision only"):
        generate_c(describe(_built("mpc")), "single")


def test_the_c_s_start_holds_the_command_and_clears_the_working_set() -> None:
    """A bumpless start of the exported MPC: its first sample commands the held opening."""
    controller = _built("mpc-kf", anti_windup=True)
    assert isinstance(controller, PredictiveController)
    compiled = compile_controller(controller)
    start = run_start(SYSTEM, controller, preset("thesis-horizontal")).start
    y = np.array([start.velocity, start.piston_pressure, start.rod_pressure])
    r = np.array([start.velocity, start.rod_pressure])
    hold = np.array(start.command())
    z = compiled.bumpless_state(y, r, hold)
    np.testing.assert_allclose(z, controller.bumpless_state(y, r, hold), rtol=1e-12)
    session = compiled.session()
    assert isinstance(session, _CompiledSession)
    sample = session.step(z, y, r)
    assert np.abs(sample.command - hold).max() < 1e-12
    struct = session.instance.struct
    assert (struct.held, struct.steps, struct.fallbacks) == (0, -1, 0)  # no programme


def test_no_compiler_is_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("PATH", "/nonexistent")
    monkeypatch.delenv("CC", raising=False)
    from smismo.export import in_the_loop

    monkeypatch.setattr(in_the_loop, "_LIBRARIES", {})
    with pytest.raises(ToolError, match="no C compiler found"):
        compile_controller(_built("fsf-i"), "single")
    monkeypatch.setenv("CC", "no-such-cc")
    with pytest.raises(ToolError, match="CC='no-such-cc' was not found"):
        compile_controller(_built("fsf-i"), "single")
