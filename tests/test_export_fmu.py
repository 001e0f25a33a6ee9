"""The exported FMU: validated and run by FMPy, one doStep per sample, against the plant."""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import zipfile
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave
from fmpy.validation import validate_fmu

from smismo.control import PredictiveController, catalogue
from smismo.control.controller import COMMAND_LIMIT, Controller, ControllerSession, Sample
from smismo.control.realisation import Realisation
from smismo.errors import ToolError
from smismo.export import describe
from smismo.export.c_code import HEADER, Precision, generate_c
from smismo.export.fmu import (
    CONFIGURATION,
    FMI_HEADERS,
    WRAPPER,
    build_fmu,
    fmu_configuration,
    write_fmu,
)
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario, preset
from smismo.simulation import simulate
from smismo.simulation.kernel import plant_step
from smismo.simulation.setup import STEP_LIMIT, run_start, substep_bound
from smismo.study.comparison import build_controller
from smismo.study.real_axis import on_a_real_axis

SYSTEM = SystemParameters()
WARNINGS = ("-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wshadow", "-Wconversion")


@cache
def _controller(
    name: str, scenario: str = "thesis-horizontal"
) -> Realisation | PredictiveController:
    controller = build_controller(
        name, SYSTEM, OperatingCondition(), preset(scenario),
        anti_windup=catalogue.entry(name).winds_up,
    )  # fmt: skip
    assert isinstance(controller, Realisation | PredictiveController)
    return controller


@pytest.fixture(scope="module")
def fmus() -> dict[tuple[str, str], Path]:
    """FMUs written by :func:`write_fmu`, by controller and scenario, made on first use."""
    return {}


def _fmu(fmus: dict[tuple[str, str], Path], name: str, scenario: str, folder: Path) -> Path:
    if (name, scenario) not in fmus:
        path = folder / f"{name}-{scenario}.fmu"
        write_fmu(describe(_controller(name, scenario)), path)
        fmus[name, scenario] = path
    return fmus[name, scenario]


class _Slave:
    """One FMU instance through FMPy, addressed by variable name."""

    def __init__(self, path: Path, instance: str = "controller") -> None:
        self.description = read_model_description(str(path))
        self.folder = extract(str(path))
        self.reference = {v.name: v.valueReference for v in self.description.modelVariables}
        self.slave = FMU2Slave(
            guid=self.description.guid,
            unzipDirectory=self.folder,
            modelIdentifier=self.description.coSimulation.modelIdentifier,
            instanceName=instance,
        )
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0)
        self.inputs = [v.name for v in self.description.modelVariables if v.causality == "input"]

    def set(self, **values: float) -> None:
        self.slave.setReal([self.reference[n] for n in values], list(values.values()))

    def get(self, *names: str) -> list[float]:
        return list(self.slave.getReal([self.reference[n] for n in names]))

    def fault(self) -> bool:
        return bool(self.slave.getBoolean([self.reference["fault"]])[0])

    def initialise(self, inputs: list[float], hold: list[float]) -> None:
        self.set(**dict(zip(self.inputs, inputs, strict=True)))
        self.set(hold_x_vp=hold[0], hold_x_vr=hold[1])
        self.slave.enterInitializationMode()
        self.slave.exitInitializationMode()

    def close(self) -> None:
        self.slave.terminate()
        self.slave.freeInstance()
        shutil.rmtree(self.folder, ignore_errors=True)


@pytest.mark.parametrize(("name", "scenario"), [("lqi", "thesis-horizontal"),
                                                ("lqi-gs", "full-stroke"),
                                                ("mpc-kf", "thesis-horizontal")])  # fmt: skip
def test_fmpy_finds_no_problem_and_the_binary_is_warning_free(
    name: str, scenario: str, fmus: dict[tuple[str, str], Path], tmp_path: Path
) -> None:
    path = _fmu(fmus, name, scenario, tmp_path)
    assert validate_fmu(str(path)) == []
    description = read_model_description(str(path))
    assert description.fmiVersion == "2.0" and description.coSimulation is not None
    assert description.defaultExperiment.stepSize == repr(_controller(name, scenario).sample_time)
    units = {v.name: v.unit for v in description.modelVariables}
    assert units["v"] == units["v_ref"] == "m/s" and units["p_r"] == "Pa"
    assert units["x_vp"] == "1" and ("x_p" in units) == catalogue.entry(name).scheduled
    with zipfile.ZipFile(path) as archive:
        archive.extractall(tmp_path / "unzipped")
    sources = tmp_path / "unzipped" / "sources"
    compiler = shutil.which("cc") or "gcc"
    for unit in (WRAPPER, "smismo_controller.c"):
        subprocess.run([compiler, *WARNINGS, "-c", unit, "-o", unit + ".o"], cwd=sources,
                       check=True)  # fmt: skip


TEMPLATES = Path(__file__).parents[1] / "src" / "smismo" / "export" / "templates"
FMI2 = TEMPLATES.parent / "fmi2"


@pytest.mark.parametrize("precision", ["double", "single"])
@pytest.mark.parametrize("name", ["lqg-i", "lqi-gs"])
def test_the_wrapper_template_compiles_as_it_is_with_warnings_as_errors(
    name: str, precision: Precision, tmp_path: Path
) -> None:
    """The template file of the source tree, untouched, under the strictest warnings."""
    description = describe(
        _controller(name, "full-stroke" if name == "lqi-gs" else "thesis-horizontal")
    )
    (tmp_path / CONFIGURATION).write_text(fmu_configuration(description, "{guid}", precision))
    (tmp_path / HEADER).write_text(generate_c(description, precision).header)
    for header in FMI_HEADERS:
        shutil.copyfile(FMI2 / header, tmp_path / header)
    compiler = shutil.which("cc") or "gcc"
    subprocess.run(
        [compiler, *WARNINGS, f"-I{tmp_path}", "-c", str(TEMPLATES / WRAPPER), "-o",
         str(tmp_path / "wrapper.o")],
        check=True,
    )  # fmt: skip


def _run_through_fmpy(path: Path, name: str, scenario: Scenario, preset_name: str) -> np.ndarray:
    """The scenario's closed loop: the FMU stepped by FMPy, the plant by smismo's kernel."""
    controller = _controller(name, preset_name)
    begin = run_start(SYSTEM, controller, scenario)
    references, forces = scenario.references(), scenario.forces()
    noise = scenario.noise(begin.noise_scale, scenario.seed)
    t = scenario.sample_time
    substeps = substep_bound(begin.system, t, STEP_LIMIT)
    x = begin.start.state().copy()
    scratch = [np.empty_like(x) for _ in range(5)]
    scheduled = catalogue.entry(name).scheduled
    slave = _Slave(path)
    start = begin.start
    first = [start.velocity, start.piston_pressure, start.rod_pressure]
    slave.initialise(
        [*first, *([start.position] if scheduled else []), first[0], first[2]],
        list(start.command()),
    )
    assert slave.get("x_vp", "x_vr") == list(start.command())
    velocity = np.full(scenario.samples, np.nan)
    for k in range(scenario.samples):
        velocity[k] = x[1]
        measured = x[1:4] + noise[k]
        slave.set(**dict(zip(slave.inputs, [*measured, *([x[0]] if scheduled else []),
                                            *references[k]], strict=True)))  # fmt: skip
        slave.slave.doStep(currentCommunicationPoint=k * t, communicationStepSize=t)
        command = np.array(slave.get("x_vp", "x_vr"))
        plant_step(x, command, float(forces[k]), begin.constants, t, STEP_LIMIT, substeps,
                   *scratch)  # fmt: skip
    assert not slave.fault()
    slave.close()
    return velocity


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "scenario"),
    [("lqg-i", "thesis-horizontal"), ("lqi", "thesis-vertical"), ("lqi-gs", "full-stroke"),
     ("mpc", "thesis-horizontal"), ("mpc-kf", "thesis-vertical")],
)  # fmt: skip
def test_the_fmu_stepped_by_fmpy_runs_the_simulator_s_trajectory(
    name: str, scenario: str, fmus: dict[tuple[str, str], Path], tmp_path: Path
) -> None:
    path = _fmu(fmus, name, scenario, tmp_path)
    chosen = preset(scenario)
    own = simulate(SYSTEM, _controller(name, scenario), chosen)
    assert own.completed == chosen.samples
    velocity = _run_through_fmpy(path, name, chosen, scenario)
    assert np.max(np.abs(velocity - own.velocity)) <= 1e-12  # m/s


def test_the_fmu_refuses_another_step_size_and_reports_a_fault(
    fmus: dict[tuple[str, str], Path], tmp_path: Path
) -> None:
    path = _fmu(fmus, "lqi", "thesis-horizontal", tmp_path)
    controller = _controller("lqi")
    slave = _Slave(path)
    at_rest = [*controller.measurement_offset, *controller.reference_offset]
    slave.initialise(at_rest, [0.3, 0.5])
    with pytest.raises(FMICallException):
        slave.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.002)
    slave.slave.doStep(currentCommunicationPoint=0.0, communicationStepSize=0.001)
    assert not slave.fault()
    slave.set(p_p=float("nan"))
    slave.slave.doStep(currentCommunicationPoint=0.001, communicationStepSize=0.001)
    assert slave.fault() and slave.get("x_vp", "x_vr") == [0.0, 0.0]
    slave.set(p_p=float(controller.measurement_offset[1]))
    slave.slave.doStep(currentCommunicationPoint=0.002, communicationStepSize=0.001)
    assert slave.fault() and slave.get("x_vp", "x_vr") == [0.0, 0.0]  # latched
    slave.close()


def test_the_fmu_keeps_to_the_fmi_call_sequence(
    fmus: dict[tuple[str, str], Path], tmp_path: Path
) -> None:
    path = _fmu(fmus, "lqi", "thesis-horizontal", tmp_path)
    controller = _controller("lqi")
    at_rest = [*controller.measurement_offset, *controller.reference_offset]
    slave = _Slave(path)
    slave.set(**dict(zip(slave.inputs, at_rest, strict=True)), hold_x_vp=0.3, hold_x_vr=0.5)
    slave.slave.enterInitializationMode()
    assert slave.get("x_vp", "x_vr") == [0.3, 0.5]  # the initial unknowns, in the mode
    slave.set(hold_x_vp=2.0)  # outside the valves' range: the start is refused
    assert slave.get("x_vp", "x_vr") == [0.0, 0.0] and slave.fault()
    slave.set(hold_x_vp=0.3)
    slave.slave.exitInitializationMode()
    assert slave.get("x_vp", "x_vr") == [0.3, 0.5] and not slave.fault()
    with pytest.raises(FMICallException):  # a fixed parameter, after initialisation
        slave.set(hold_x_vp=0.4)
    with pytest.raises(FMICallException):  # not where the last step ended
        slave.slave.doStep(currentCommunicationPoint=0.5, communicationStepSize=0.001)
    first = []
    for k in range(5):
        slave.slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        first.append(slave.get("x_vp", "x_vr"))
    slave.slave.reset()
    slave.slave.setupExperiment(startTime=0.0)
    slave.initialise(at_rest, [0.3, 0.5])
    for k in range(5):
        slave.slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        assert slave.get("x_vp", "x_vr") == first[k]  # a reset instance is a new one
    slave.slave.terminate()
    with pytest.raises(FMICallException):
        slave.set(v=0.0)
    slave.slave.freeInstance()
    shutil.rmtree(slave.folder, ignore_errors=True)


def test_two_instances_are_independent(fmus: dict[tuple[str, str], Path], tmp_path: Path) -> None:
    path = _fmu(fmus, "lqi", "thesis-horizontal", tmp_path)
    controller = _controller("lqi")
    at_rest = [*controller.measurement_offset, *controller.reference_offset]
    one, two = _Slave(path, "one"), _Slave(path, "two")
    one.initialise(at_rest, [0.3, 0.5])
    two.initialise(at_rest, [0.3, 0.5])
    one.set(p_p=float("nan"))
    for k in range(3):
        one.slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
        two.slave.doStep(currentCommunicationPoint=k * 1e-3, communicationStepSize=1e-3)
    assert one.fault() and not two.fault()
    assert two.get("x_vp", "x_vr") != [0.0, 0.0]
    one.close()
    two.close()


def test_the_fmu_is_the_same_bytes_every_time() -> None:
    description = describe(_controller("lqi"))
    assert build_fmu(description) == build_fmu(description)


def test_no_compiler_is_a_clear_error_and_writes_nothing(
    monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    monkeypatch.setenv("CC", "no-such-compiler-here")
    target = tmp_path / "controller.fmu"
    with pytest.raises(ToolError, match="C compiler"):
        write_fmu(describe(_controller("lqi")), target)
    assert list(tmp_path.iterdir()) == []


@dataclasses.dataclass(frozen=True)
class _FmuController(Controller):
    """An FMU, stepped by FMPy, as a controller of smismo's step-by-step simulator.

    The simulator gives it what its sensors read (a real axis' delays and quantisation
    included) and applies its commands; the state it keeps is the FMU's own.
    """

    path: str = ""
    begin: dict[str, list[float]] = dataclasses.field(default_factory=dict)
    opened: list[_Slave] = dataclasses.field(default_factory=list)

    def bumpless_state(
        self,
        measurement: np.ndarray,
        reference: np.ndarray,
        command: np.ndarray,
        *,
        position: float = 0.0,
    ) -> np.ndarray:
        """Keep the start for the FMU's initialisation (its own bumpless start)."""
        del position
        self.begin.update(y=list(measurement), r=list(reference), hold=list(command))
        return np.zeros(self.order)

    def session(self, limit: float = COMMAND_LIMIT) -> ControllerSession:
        return _FmuSession(self, limit)


class _FmuSession(ControllerSession):
    def __init__(self, controller: _FmuController, limit: float) -> None:
        super().__init__(controller, limit)
        self.slave = _Slave(Path(controller.path))
        controller.opened.append(self.slave)  # closed by the test
        begin = controller.begin
        self.slave.initialise([*begin["y"], *begin["r"]], begin["hold"])
        self.samples = 0

    def command(
        self, z: np.ndarray, w: np.ndarray, c: np.ndarray, d: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        raise AssertionError("the FMU computes the commands")  # pragma: no cover

    def step(
        self,
        z: np.ndarray,
        measurement: np.ndarray,
        reference: np.ndarray,
        *,
        position: float = 0.0,
    ) -> Sample:
        del position
        values = [float(v) for v in (*measurement, *reference)]
        self.slave.set(**dict(zip(self.slave.inputs, values, strict=True)))
        t = self.controller.sample_time
        self.slave.slave.doStep(currentCommunicationPoint=self.samples * t,
                                communicationStepSize=t)  # fmt: skip
        self.samples += 1
        command = np.array(self.slave.get("x_vp", "x_vr"))
        raw = np.array(self.slave.get("x_vp_raw", "x_vr_raw"))
        return Sample(command, raw, z, self.inputs(measurement, reference))


@pytest.mark.slow
@pytest.mark.parametrize("scenario", ["thesis-horizontal", "thesis-vertical"])
@pytest.mark.parametrize("name", ["mpc", "mpc-kf"])
def test_a_predictive_fmu_on_the_real_axis_runs_smismo_s_mpc(
    name: str, scenario: str, tmp_path: Path
) -> None:
    """Through smismo's simulator, with the real axis' sensors, delays and dead band."""
    chosen = on_a_real_axis(preset(scenario))
    controller = build_controller(name, SYSTEM, OperatingCondition(), chosen, anti_windup=True)
    assert isinstance(controller, PredictiveController)
    path = tmp_path / f"{name}.fmu"
    write_fmu(describe(controller), path)
    fields = {f.name: getattr(controller, f.name) for f in dataclasses.fields(Controller)}
    stepped = _FmuController(**fields, path=str(path))
    ours = simulate(SYSTEM, controller, chosen)
    theirs = simulate(SYSTEM, stepped, chosen)
    (slave,) = stepped.opened
    assert not slave.fault()
    slave.close()
    assert ours.solves > 100 and theirs.completed == ours.completed == chosen.samples
    for signal in ("state", "command", "raw_command", "measurement"):
        if name == "mpc":  # measured states: the C's numbers are smismo's
            assert np.array_equal(getattr(theirs, signal), getattr(ours, signal)), signal
        else:  # the Kalman filter's bumpless start differs in its last bits
            difference = np.abs(getattr(theirs, signal) - getattr(ours, signal)).max()
            assert difference <= 1e-9 * max(1.0, np.abs(getattr(ours, signal)).max()), signal
