"""Software in the loop: the exported C as a controller of smismo's simulator.

:class:`CompiledController` is the third kind of :class:`~smismo.control.controller.Controller`:
its linear law is the description's (for margins, estimates and reports), but every sample
and its bumpless start are computed by the generated C, compiled with the system's compiler
and called through :mod:`ctypes`. It runs on the step-by-step path of the simulator
(:mod:`smismo.simulation.stepwise`) against the same plant kernel, so that an exported
controller is simulated, compared and studied like a built-in one and its numbers can be
held against the realisation's.

Examples
--------
>>> from smismo.control.catalogue import build
>>> from smismo.params import OperatingCondition, SystemParameters
>>> controller = build("lqi", SystemParameters(), OperatingCondition())
>>> compiled = compile_controller(describe(controller))
>>> sample = compiled.step(compiled.initial_state(), controller.measurement_offset,
...                        controller.reference_offset)
>>> bool(abs(sample.command - controller.command_offset).max() < 1e-12)
True
"""

from __future__ import annotations

import ctypes
import warnings
from dataclasses import dataclass, field
from typing import Any, final

import numpy as np
from numpy.typing import NDArray

from smismo.control.controller import (
    COMMAND_LIMIT,
    Controller,
    ControllerSession,
    Matrices,
    Sample,
)
from smismo.control.realisation import Realisation
from smismo.errors import ParameterError
from smismo.export.c_code import HEADER, SOURCE, CCode, Precision, generate_c
from smismo.export.compiler import cached_library
from smismo.export.description import ControllerDescription, describe

__all__ = ["CompiledController", "SafeOutputWarning", "compile_controller"]

_LIBRARIES: dict[tuple[str, str], ctypes.CDLL] = {}
"""Loaded libraries of this process, by their code."""


@final
@dataclass(frozen=True, slots=True)
class CompiledController(Controller):
    """An exported controller's C, run in the loop (see the module notes).

    The fields of :class:`~smismo.control.controller.Controller` are the description's
    realisation's; besides them:

    Attributes
    ----------
    realisation : Realisation
        The description's controller (the law the C computes).
    code : CCode
        The C that runs (generated, or read from an export's folder).
    precision : {"double", "single"}
        Its arithmetic.
    moves : int
        A predictive controller's programme variables (its struct holds the solver's
        working set); 0 for a linear controller.
    """

    realisation: Realisation | None = None
    code: CCode = field(default_factory=lambda: CCode("", ""))
    precision: Precision = "double"
    moves: int = 0

    @property
    def scheduled(self) -> bool:
        """Whether the C reads the position (its law is scheduled)."""
        return self.law.scheduled

    @property
    def law(self) -> Realisation:
        """The realisation the C was generated from."""
        if self.realisation is None:  # pragma: no cover - built by compile_controller
            raise ParameterError("a compiled controller needs its realisation")
        return self.realisation

    def at(self, position: float) -> Matrices:
        """The law's matrices at ``position`` [m] (those the C interpolates)."""
        return self.law.at(position)

    def grid_laws(self) -> tuple[Matrices, ...]:
        """The law's matrices at each grid point."""
        return self.law.grid_laws()

    def session(self, limit: float = COMMAND_LIMIT) -> ControllerSession:
        """A run of the compiled C (its own state struct)."""
        if limit != COMMAND_LIMIT:
            raise ParameterError(
                f"the exported C clips its commands at +-{COMMAND_LIMIT:g}: run it on a "
                "scenario with valve limits"
            )
        return _CompiledSession(self, limit)

    def bumpless_state(
        self,
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        command: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> NDArray[np.float64]:
        """The state the C's ``smismo_controller_init`` computes to hold ``command``.

        Raises
        ------
        ParameterError
            If the C refuses the start (its fault flag): an input outside its plausible
            range, a command outside [-1, 1], or a start no controller state holds.
        """
        run = _Instance(self)
        run.init(measurement, reference, command, position)
        if run.fault:
            raise ParameterError(
                f"the exported {self.name} refuses this start (its safe output): an input "
                "outside its plausible range, a command outside [-1, 1], or a start no "
                "controller state holds"
            )
        return run.state()


class SafeOutputWarning(RuntimeWarning):
    """The compiled C of a run went to its safe output (its fault latched)."""


def compile_controller(
    description: ControllerDescription | Controller,
    precision: Precision = "double",
    code: CCode | None = None,
) -> CompiledController:
    """The exported C of a controller, compiled for the loop.

    Parameters
    ----------
    description : ControllerDescription or Controller
        What was exported (a linear controller is described first).
    precision : {"double", "single"}
    code : CCode, optional
        The C to run (by default generated from the description).

    Raises
    ------
    ToolError
        If there is no C compiler or it fails.
    """
    if not isinstance(description, ControllerDescription):
        description = describe(description)
    chosen = generate_c(description, precision) if code is None else code
    law = description.controller
    compiled = CompiledController(
        name=law.name, sample_time=law.sample_time, a=law.a, b=law.b, c=law.c, d=law.d,
        e=law.e, measurement_offset=law.measurement_offset,
        reference_offset=law.reference_offset, command_offset=law.command_offset,
        estimate=law.estimate, anti_windup=law.anti_windup, design=law.design,
        tracking_time=law.tracking_time, realisation=law, code=chosen, precision=precision,
        moves=0 if description.predictive is None else description.predictive.moves,
    )  # fmt: skip
    _library(compiled)  # compile now: a failing compiler is reported here
    return compiled


def _library(controller: CompiledController) -> ctypes.CDLL:
    key = (controller.code.header, controller.code.source)
    if key not in _LIBRARIES:
        path = cached_library({HEADER: controller.code.header, SOURCE: controller.code.source})
        library = ctypes.CDLL(str(path))
        real = _real(controller.precision)
        pointer = ctypes.POINTER(real)
        for name in ("smismo_controller_init", "smismo_controller_step"):
            function = getattr(library, name)
            function.argtypes = [ctypes.c_void_p, pointer, pointer, pointer]
            function.restype = None
        _LIBRARIES[key] = library
    return _LIBRARIES[key]


def _real(precision: Precision) -> Any:
    return ctypes.c_double if precision == "double" else ctypes.c_float


class _Instance:
    """One ``smismo_controller`` struct and the calls on it."""

    def __init__(self, controller: CompiledController) -> None:
        real = _real(controller.precision)
        order = max(controller.order, 1)

        moves = controller.moves
        solver: list[tuple[str, Any]] = [
            ("steps", ctypes.c_int), ("fallbacks", ctypes.c_ulong), ("held", ctypes.c_int),
            ("active", ctypes.c_int * moves), ("side", ctypes.c_int * moves),
            ("multipliers", real * moves), ("factor", real * (moves * moves)),
            ("solution", real * moves),
        ] if moves else []  # fmt: skip

        class State(ctypes.Structure):  # smismo_controller of the generated header
            _fields_ = [("z", real * order), ("u_raw", real * 2), ("fault", ctypes.c_int),
                        *solver]  # fmt: skip

        self.controller = controller
        self.struct = State()
        self.real = real
        self.library = _library(controller)
        self.inputs = 4 if controller.scheduled else 3
        self.y = (real * self.inputs)()
        self.r = (real * 2)()
        self.u = (real * 2)()

    def _load(
        self, measurement: NDArray[np.float64], reference: NDArray[np.float64], position: float
    ) -> None:
        for i in range(3):
            self.y[i] = float(measurement[i])
        if self.inputs == 4:
            self.y[3] = float(position)
        self.r[0], self.r[1] = float(reference[0]), float(reference[1])

    def init(
        self,
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        command: NDArray[np.float64],
        position: float,
    ) -> None:
        self._load(measurement, reference, position)
        self.u[0], self.u[1] = float(command[0]), float(command[1])
        self.library.smismo_controller_init(ctypes.byref(self.struct), self.y, self.r, self.u)

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        position: float,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        for i in range(self.controller.order):
            self.struct.z[i] = float(z[i])
        self._load(measurement, reference, position)
        self.library.smismo_controller_step(ctypes.byref(self.struct), self.y, self.r, self.u)
        command = np.array([self.u[0], self.u[1]])
        raw = np.array([self.struct.u_raw[0], self.struct.u_raw[1]])
        return command, raw

    def state(self) -> NDArray[np.float64]:
        return np.array([self.struct.z[i] for i in range(self.controller.order)])

    @property
    def fault(self) -> bool:
        return bool(self.struct.fault)


class _CompiledSession(ControllerSession):
    """A run of the compiled C: each sample is one call of ``smismo_controller_step``."""

    def __init__(self, controller: CompiledController, limit: float) -> None:
        super().__init__(controller, limit)
        self.instance = _Instance(controller)
        self.faults = 0
        self.samples = 0
        self.solves = 0
        self.moves = controller.moves

    def command(
        self,
        z: NDArray[np.float64],
        w: NDArray[np.float64],
        c: NDArray[np.float64],
        d: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """The linear law in numpy (:meth:`step` calls the C, which plans a predictive one)."""
        raw = self.controller.command_offset + c @ z + d @ w
        return raw, raw

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> Sample:
        """One sample computed by the C (the state is handed in and read back)."""
        controller = self.controller
        command, raw = self.instance.step(z, measurement, reference, position)
        if self.moves and self.instance.struct.steps >= 0:
            self.solves += 1  # the C solved this sample's programme (or fell back)
        if self.instance.fault:
            if not self.faults:
                warnings.warn(
                    f"{controller.label}: the exported C went to its safe output at sample "
                    f"{self.samples} (an input outside its plausible range, or an overflowed "
                    "state) and holds it to the end of the run",
                    SafeOutputWarning,
                    stacklevel=2,
                )
            self.faults += 1
        self.samples += 1
        return Sample(command, raw, self.instance.state(), self.inputs(measurement, reference))

    def programmes(self) -> tuple[int, int]:
        """``(solves, fallbacks)`` of the C's solver so far (a predictive controller's)."""
        if not self.moves:
            return 0, 0
        return self.solves, int(self.instance.struct.fallbacks)
