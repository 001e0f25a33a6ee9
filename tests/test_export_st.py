"""The exported Structured Text: parsed by blark, executed, and matched with the C."""

from __future__ import annotations

import contextlib
import dataclasses
import hashlib
import os
import pickle
import re
import sys
import time
from dataclasses import dataclass
from functools import cache, cached_property
from importlib.metadata import version
from pathlib import Path
from typing import Any

import lark
import numpy as np
import pytest
from filelock import FileLock
from numpy.typing import NDArray

import st_machine
from smismo.control import PredictiveController, catalogue
from smismo.control.controller import COMMAND_LIMIT, Controller, ControllerSession, Sample
from smismo.control.mpc import predictive_controller
from smismo.control.realisation import Realisation
from smismo.export import ControllerDescription, describe
from smismo.export import _literals as literals
from smismo.export.c_code import RANK_TOLERANCE
from smismo.export.in_the_loop import CompiledController, _Instance, compile_controller
from smismo.export.structured_text import (
    FILE,
    PREDICTIVE_FILE,
    generate_structured_text,
    write_structured_text,
)
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import preset
from smismo.simulation import simulate
from smismo.simulation.setup import run_start
from smismo.study.comparison import build_controller

SYSTEM = SystemParameters()
TESTED = [
    ("lqi", "thesis-horizontal"),
    ("lqg-i", "thesis-vertical"),
    ("lqi-gs", "full-stroke"),
    ("lqg-i-gs", "thesis-horizontal"),
]
"""The designs tested, with their scenarios: integral, observer, and both gain-scheduled.

blark parses a block slowly, so the tests share these blocks: the loop tests run
the second and third in their scenarios, and the grammar and interface tests read the first
and the third.
"""
OUTPUTS = ("x_vp", "x_vr", "x_vp_raw", "x_vr_raw")


_MACHINE = hashlib.sha256(Path(st_machine.__file__).read_bytes()).hexdigest()
"""The text of the tests' ST machine and grammar, in the key of every kept parse."""


class Blocks:
    """Function blocks parsed once, whichever worker runs the test, and kept.

    blark's Earley parser takes seconds a block: the first worker to need one parses it and
    leaves it pickled in the folder, where the others (and the next runs: the folder is in
    the virtual environment, as numba's cache is) read it. A block is keyed by its text,
    the versions of blark, lark and Python and the text of ``st_machine.py`` (our grammar),
    so a changed generator or parser parses anew; a pickle that cannot be read is parsed
    again, and files unread for :data:`KEPT` days are removed.
    """

    KEPT = 14

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.folder.mkdir(parents=True, exist_ok=True)
        self._parsed: dict[str, Any] = {}
        stale = time.time() - self.KEPT * 86400
        for old in self.folder.iterdir():
            with contextlib.suppress(OSError):
                if old.stat().st_mtime < stale:
                    old.unlink()

    def __call__(self, text: str, *, blark_own: bool = False) -> Any:
        """``text``'s one function block: by our grammar, or by blark's own (``blark_own``)."""
        versions = f"{version('blark')}\0{version('lark')}\0{sys.version}\0{_MACHINE}"
        key = hashlib.sha256(f"{versions}\0{blark_own}\0{text}".encode()).hexdigest()[:24]
        if key not in self._parsed:
            path = self.folder / f"{key}.pickle"
            with FileLock(self.folder / f"{key}.lock"):
                block = None
                if path.exists():
                    try:
                        block = pickle.loads(path.read_bytes())
                        os.utime(path)  # read now: kept another KEPT days
                    except Exception:  # damaged, or pruned meanwhile: parse it again
                        block = None
                if block is None:
                    grammar = None if blark_own else self.grammar
                    block = st_machine.parse_function_block(text, grammar)
                    staged = path.with_suffix(".partial")
                    staged.write_bytes(pickle.dumps(block))
                    staged.replace(path)
            self._parsed[key] = block
        return self._parsed[key]

    @cached_property
    def grammar(self) -> lark.Lark:
        """Our grammar (blark's without its bare array initialisers), built once."""
        return st_machine.parser()


@pytest.fixture(scope="session")
def blocks(shared_folder: Path) -> Blocks:
    """The parsed blocks: kept in the virtual environment, else in the run's folder."""
    if sys.prefix != sys.base_prefix:
        return Blocks(Path(sys.prefix) / "blark-cache")
    return Blocks(shared_folder / "structured-text")


@cache
def _controller(name: str, scenario: str = "thesis-horizontal") -> Realisation:
    controller = build_controller(
        name, SYSTEM, OperatingCondition(), preset(scenario),
        anti_windup=catalogue.entry(name).winds_up,
    )  # fmt: skip
    assert isinstance(controller, Realisation)
    return controller


def _block(description: ControllerDescription, blocks: Blocks) -> Any:
    return blocks(generate_structured_text(description))


def _inputs(description: ControllerDescription, y: Any, r: Any, **more: Any) -> dict[str, Any]:
    names = [signal.name for signal in description.inputs]
    return {**dict(zip(names, [float(value) for value in (*y, *r)], strict=True)), **more}


@pytest.mark.slow
def test_blark_s_own_grammar_reads_the_block_as_ours_does(blocks: Blocks) -> None:
    """The faster grammar is blark's without one alternative: same block, same machine."""
    description = describe(_controller("lqi"))
    text = generate_structured_text(description)
    ours = st_machine.Machine(blocks(text))
    theirs = st_machine.Machine(blocks(text, blark_own=True))  # blark, unmodified
    assert ours.source == theirs.source
    assert ours.memory == theirs.memory
    assert ours.name == theirs.name == "SmismoController"


TEMPLATE = Path(__file__).parents[1] / "src" / "smismo" / "export" / "templates" / FILE


def test_blark_parses_the_template_as_it_is_and_an_export_is_that_template(
    blocks: Blocks,
) -> None:
    """The source tree's templates, untouched, parsed by blark (its grammar less the bare
    initialisers, which they do not use); an export keeps every line of the block's
    template but the marked ones, in order."""
    template = TEMPLATE.read_text()
    assert literals.template(FILE) == template
    assert str(blocks(template).name) == "SmismoController"
    parts = (TEMPLATE.parent / PREDICTIVE_FILE).read_text()
    assert str(blocks(parts).name) == "SmismoPredictiveParts"
    template = re.sub(r"^ *\(\* smismo: (?:outputs|variables|start|begin sample|end sample) "
                      r"\*\)\n", "", template, flags=re.MULTILINE)  # a linear block's  # fmt: skip
    segments = re.split(r"^ *\(\* smismo: (?:header|inputs|constants|load) \*\)\n", template,
                        flags=re.MULTILINE)  # fmt: skip
    assert len(segments) == 5
    for name, scenario in (("fsf", "thesis-horizontal"), ("lqi-gs", "full-stroke")):
        text = generate_structured_text(describe(_controller(name, scenario)))
        at = 0
        for segment in segments:
            found = text.find(segment, at)
            assert found >= at, (name, segment[:60])
            at = found + len(segment)
        assert text.endswith(segments[-1])


@pytest.mark.slow
def test_the_block_is_plain_iec_with_the_interface_of_the_c(blocks: Blocks) -> None:
    description = describe(_controller("lqi-gs", "full-stroke"))
    machine = st_machine.Machine(_block(description, blocks))
    kinds = {name: (v.section, v.kind) for name, v in machine.variables.items()}
    for signal in description.inputs:
        assert kinds[signal.name] == ("input", "LREAL")
    assert kinds["init"] == ("input", "BOOL")
    assert kinds["hold_x_vp"] == kinds["hold_x_vr"] == ("input", "LREAL")
    for name in OUTPUTS:
        assert kinds[name] == ("output", "LREAL")
    assert kinds["fault"] == ("output", "BOOL")
    constants = {n: v for n, v in machine.variables.items() if v.section == "constant"}
    arrays = [v for v in constants.values() if v.shape]
    assert arrays and all(v.kind == "LREAL" for v in arrays)
    # the template's sizes and flag, the controller's own (order 2, six inputs, the grid)
    sizes = {n: (v.kind, v.value) for n, v in constants.items() if not v.shape}
    assert sizes == {
        "top": ("INT", 1),
        "order": ("INT", description.controller.order),
        "ny_top": ("INT", len(description.inputs) - 1),
        "ng_top": ("INT", len(description.grid) - 1),
        "scheduled": ("BOOL", True),
        "limit": ("LREAL", 1.0),
        "tolerance": ("LREAL", RANK_TOLERANCE),
    }
    assert machine.variables["z"].shape == ((0, 1),)


def _random_inputs(
    controller: Realisation, generator: np.random.Generator, count: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Plausible measurements around the operating point, and references, per sample."""
    y = controller.measurement_offset + generator.normal(size=(count, 3)) * [0.05, 20e5, 10e5]
    position = generator.uniform(0.0, SYSTEM.cylinder.stroke, size=(count, 1))
    r = controller.reference_offset + generator.normal(size=(count, 2)) * [0.05, 5e5]
    return np.hstack([y, position]), r


def _close(ours: float, theirs: float) -> bool:
    return abs(ours - theirs) <= 1e-12 * max(1.0, abs(ours))


@pytest.mark.slow
@pytest.mark.parametrize(("name", "scenario"), TESTED)
def test_the_parsed_statements_compute_the_c_s_numbers(
    name: str, scenario: str, blocks: Blocks
) -> None:
    """1 000 random samples after a bumpless start: commands, raw commands, state, fault."""
    controller = _controller(name, scenario)
    description = describe(controller)
    machine = st_machine.Machine(_block(description, blocks))
    compiled = compile_controller(description)
    c = _Instance(compiled)
    generator = np.random.default_rng(61131)
    y, r = _random_inputs(controller, generator, 1001)
    ny = len(description.measurements)
    hold = generator.uniform(-0.8, 0.8, size=2)
    c.init(y[0, :3], r[0], hold, float(y[0, 3]))
    out = machine(**_inputs(description, y[0, :ny], r[0], init=True,
                            hold_x_vp=float(hold[0]), hold_x_vr=float(hold[1])))  # fmt: skip
    assert out["x_vp"] == hold[0] and out["x_vr"] == hold[1] and not out["fault"]
    assert all(_close(a, b) for a, b in zip(machine.memory["z"], c.state(), strict=False))
    state = c.state()
    for k in range(1, y.shape[0]):
        command, raw = c.step(state, y[k, :3], r[k], float(y[k, 3]))
        state = c.state()
        out = machine(**_inputs(description, y[k, :ny], r[k], init=False))
        assert out["fault"] is False and c.fault is False
        for ours, theirs in zip([out[name] for name in OUTPUTS], [*command, *raw], strict=True):
            assert _close(ours, theirs), (k, ours, theirs)
        assert all(_close(a, b) for a, b in zip(machine.memory["z"], state, strict=False))


def test_an_implausible_input_gives_the_safe_output_until_init(blocks: Blocks) -> None:
    controller = _controller("lqi")
    description = describe(controller)
    machine = st_machine.Machine(_block(description, blocks))
    y, r = controller.measurement_offset, controller.reference_offset
    start = _inputs(description, y, r, init=True, hold_x_vp=0.3, hold_x_vr=0.5)
    assert machine(**start)["fault"] is False
    for bad in (float("nan"), float("inf"), 5e7):  # a pressure of 500 bar is out of range
        assert machine(**start)["fault"] is False
        out = machine(**_inputs(description, [y[0], bad, y[2]], r, init=False))
        assert out["fault"] is True and (out["x_vp"], out["x_vr"]) == description.safe_command
        out = machine(**_inputs(description, y, r, init=False))  # latched
        assert out["fault"] is True and (out["x_vp"], out["x_vr"]) == description.safe_command
    refused = [
        _inputs(description, [y[0], float("nan"), y[2]], r, init=True, hold_x_vp=0.3,
                hold_x_vr=0.5),
        _inputs(description, y, r, init=True, hold_x_vp=1.5, hold_x_vr=0.5),
        _inputs(description, y, r, init=True, hold_x_vp=float("inf"), hold_x_vr=0.5),
    ]  # fmt: skip
    for start in refused:  # a start refused gives the safe output at once
        out = machine(**start)
        assert out["fault"] is True and (out["x_vp"], out["x_vr"]) == description.safe_command
        assert (out["x_vp_raw"], out["x_vr_raw"]) == description.safe_command


def test_an_overflowed_state_gives_the_safe_output(blocks: Blocks) -> None:
    controller = _controller("lqi")
    description = describe(controller)
    machine = st_machine.Machine(_block(description, blocks))
    y, r = controller.measurement_offset, controller.reference_offset
    machine(**_inputs(description, y, r, init=True, hold_x_vp=0.3, hold_x_vr=0.5))
    machine.memory["z"][:] = [1e308, -1e308]
    out = machine(**_inputs(description, y, r, init=False))
    assert out["fault"] is True and (out["x_vp"], out["x_vr"]) == description.safe_command


# -- the block in the loop ---------------------------------------------------------------


class _STSession(ControllerSession):
    """Each sample one call of the function block, its state handed in as the C's is."""

    def __init__(self, controller: _STController, limit: float) -> None:
        super().__init__(controller, limit)
        self.machine = controller.machine()
        self.description = controller.description

    def command(self, z: Any, w: Any, c: Any, d: Any) -> tuple[Any, Any]:  # pragma: no cover
        raise AssertionError("the block computes its own command")

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> Sample:
        y = [*measurement, position][: len(self.description.measurements)]
        self.machine.memory["z"][: len(z)] = [float(value) for value in z]
        out = self.machine(**_inputs(self.description, y, reference, init=False))
        law = self.description.controller
        w = np.concatenate([measurement - law.measurement_offset, reference - law.reference_offset])
        state = np.array(self.machine.memory["z"][: len(z)])
        command = np.array([out["x_vp"], out["x_vr"]])
        return Sample(command, np.array([out["x_vp_raw"], out["x_vr_raw"]]), state, w)


@dataclass(frozen=True, slots=True)
class _STController(Controller):
    """The parsed block as a controller of the simulator."""

    description: Any = None
    block: Any = None

    def machine(self) -> st_machine.Machine:
        return st_machine.Machine(self.block)

    def at(self, position: float) -> Any:
        return self.description.controller.at(position)

    def session(self, limit: float = COMMAND_LIMIT) -> ControllerSession:
        assert limit == COMMAND_LIMIT
        return _STSession(self, limit)

    def bumpless_state(
        self, measurement: Any, reference: Any, command: Any, *, position: float = 0.0
    ) -> NDArray[np.float64]:
        machine = self.machine()
        y = [*measurement, position][: len(self.description.measurements)]
        hold = {"hold_x_vp": float(command[0]), "hold_x_vr": float(command[1])}
        machine(**_inputs(self.description, y, reference, init=True, **hold))
        return np.array(machine.memory["z"][: self.order])


@pytest.mark.slow
@pytest.mark.parametrize(("name", "scenario"), TESTED[1:3])  # vertical; scheduled, full stroke
def test_the_block_in_the_loop_runs_the_c_s_trajectory(
    name: str, scenario: str, blocks: Blocks
) -> None:
    """A whole scenario with the parsed block as the controller, against the C."""
    controller = _controller(name, scenario)
    description = describe(controller)
    fields = {f.name: getattr(controller, f.name) for f in dataclasses.fields(Controller)}
    block = _STController(**fields, description=description, block=_block(description, blocks))
    compiled = compile_controller(description)
    assert isinstance(compiled, CompiledController)
    chosen = preset(scenario)
    theirs = simulate(SYSTEM, compiled, chosen)
    ours = simulate(SYSTEM, block, chosen)
    assert ours.completed == theirs.completed == chosen.samples
    assert np.max(np.abs(ours.velocity - theirs.velocity)) <= 1e-12  # m/s
    assert np.max(np.abs(ours.command - theirs.command)) <= 1e-12


@cache
def _short_mpc_kf() -> PredictiveController:
    """mpc-kf+aw of the thesis' horizontal scenario with a horizon of 8 samples (16 moves).

    The statements of its block are those of the catalogue's horizon of 20, and blark
    parses it in seconds (its H^-1 has 256 numbers, not 1 600).
    """
    catalogued = build_controller("mpc-kf", SYSTEM, OperatingCondition(),
                                  preset("thesis-horizontal"), anti_windup=True)  # fmt: skip
    controller = predictive_controller(
        catalogued.design.model, estimator=True, horizon=8, anti_windup=True,
        tracking_time=catalogued.tracking_time,
    )  # fmt: skip
    assert isinstance(controller, PredictiveController)
    return controller


@pytest.mark.slow
def test_a_predictive_block_computes_the_c_s_numbers_where_the_limits_bind(
    blocks: Blocks,
) -> None:
    """mpc-kf+aw (horizon 8), the block and the C on the inputs of smismo's own run:
    3 000 samples."""
    scenario = preset("thesis-horizontal")
    controller = _short_mpc_kf()
    assert controller.step_cap == 64
    description = describe(controller)
    machine = st_machine.Machine(_block(description, blocks))
    c = _Instance(compile_controller(description))
    own = simulate(SYSTEM, controller, scenario)
    start = run_start(SYSTEM, controller, scenario).start
    y0 = np.array([start.velocity, start.piston_pressure, start.rod_pressure])
    r0, hold = y0[[0, 2]], np.array(start.command())
    c.init(y0, r0, hold, 0.0)
    out = machine(**_inputs(description, y0, r0, init=True, hold_x_vp=float(hold[0]),
                            hold_x_vr=float(hold[1])))  # fmt: skip
    assert (out["x_vp"], out["x_vr"], out["solver_steps"]) == (hold[0], hold[1], -1)
    state, solves = c.state(), 0
    for k in range(3000):
        y, r = own.measurement[k], own.reference[k]
        command, raw = c.step(state, y, r, 0.0)
        state = c.state()
        out = machine(**_inputs(description, y, r, init=False))
        assert [out[name] for name in OUTPUTS] == [*command, *raw], k  # the C's, to the bit
        assert out["solver_steps"] == c.struct.steps and out["fallback"] is False, k
        assert machine.memory["z"][: controller.order] == list(state), k
        assert np.abs(command - own.command[k]).max() <= 1e-9  # and smismo's own MPC's
        solves += out["solver_steps"] >= 0
    assert solves > 300  # the limits bind: the block's solver ran


@pytest.mark.slow
@pytest.mark.parametrize("cap", [6, 2])
def test_a_predictive_block_gives_up_where_the_c_does(cap: int, blocks: Blocks) -> None:
    """Jumps of the inputs every 50 samples, and a step cap small enough to be reached:
    the block's fallbacks, solver steps and working set are the C's, sample by sample."""
    controller = dataclasses.replace(_short_mpc_kf(), step_cap=cap)
    description = describe(controller)
    # the block of the test above, its STEP_CAP as an export of this cap holds it
    machine = st_machine.Machine(_block(describe(_short_mpc_kf()), blocks))
    machine.memory["step_cap"] = cap
    c = _Instance(compile_controller(description))
    low = np.array([bounds[0] for bounds in description.ranges.values()])
    high = np.array([bounds[1] for bounds in description.ranges.values()])
    y0, r0 = controller.measurement_offset, controller.reference_offset
    hold = controller.command_offset
    c.init(y0, r0, hold, 0.0)
    machine(**_inputs(description, y0, r0, init=True, hold_x_vp=float(hold[0]),
                      hold_x_vr=float(hold[1])))  # fmt: skip
    generator = np.random.default_rng(cap)
    state, fallbacks, y, r = c.state(), 0, y0, r0
    for k in range(1000):
        if k % 50 == 0:
            y = y0 * (1 + 0.3 * generator.standard_normal(3))
            r = r0 * (1 + 0.3 * generator.standard_normal(2))
            y[0], r[0] = y0[0] + 0.05 * generator.standard_normal(2)
        measured = np.clip(y * (1 + 0.01 * generator.standard_normal(3)), low[:3], high[:3])
        reference = np.clip(r, low[3:], high[3:])
        command, raw = c.step(state, measured, reference, 0.0)
        state = c.state()
        out = machine(**_inputs(description, measured, reference, init=False))
        assert [out[name] for name in OUTPUTS] == [*command, *raw], k
        assert (out["solver_steps"], out["fault"]) == (c.struct.steps, bool(c.struct.fault)), k
        assert machine.memory["box_held"] == c.struct.held, k
        assert [int(side) for side in machine.memory["box_side"]] == list(c.struct.side), k
        assert machine.memory["z"][: controller.order] == list(state), k
        fallbacks += out["fallback"]
    assert fallbacks == c.struct.fallbacks > 0  # the cap was reached, in both alike


def test_the_file_is_written_whole(tmp_path: Path) -> None:
    description = describe(_controller("lqi"))
    text = generate_structured_text(description)
    path = write_structured_text(text, tmp_path)
    assert path == tmp_path / FILE
    assert path.read_text() == text
    assert [p.name for p in tmp_path.iterdir()] == [FILE]
