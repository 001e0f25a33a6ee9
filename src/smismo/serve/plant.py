"""The served plant: the simulator's own closed loop, with the controller on the network.

:class:`ServedRun` runs :func:`smismo.simulate` in a thread of its own, with a
:class:`RemoteController` in the controller's place: its session publishes each sample's
measurements to the :class:`~smismo.serve.exchange.Exchange` and returns the command a
client wrote there. The plant, its start, its load profile, the sensors' noise and delays,
the valves' dead band and the end stops are therefore exactly those of ``smismo
simulate``: a client that runs an exported controller's C reproduces the in-process
software-in-the-loop run (``simulate --controller-file``) to its last bit, in stepped mode.

- **Stepped** (``stepped=True``): the plant takes a sample when a client's ``Step``
  lets it, so a run is deterministic whatever the network does.
- **Real time**: sample ``k`` is published at ``t_0 + k T`` by the wall clock, not
  before, ``t_0`` being the moment a client first takes the axis; the plant holds the
  command it finds then over the sample. How late each sample is published is recorded
  (:attr:`~smismo.serve.exchange.Exchange.lateness`); one later than a whole sample is
  an overrun.

Either way the run starts when a client first owns the axis, from the scenario's steady
start with both valves closed until the client commands them, and ends at the scenario's
end or when :meth:`ServedRun.stop` is called; :meth:`ServedRun.result` is the run as far
as it was served.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from dataclasses import dataclass
from typing import final

import numpy as np
from numpy.typing import NDArray

from smismo.analysis.mode_ranges import MODES, lines_mode
from smismo.control.catalogue import build
from smismo.control.controller import COMMAND_LIMIT, Controller, ControllerSession, Sample
from smismo.params import OperatingCondition, SystemParameters
from smismo.scenario import Scenario
from smismo.serve.exchange import Exchange
from smismo.simulation import SimulationResult, simulate

__all__ = ["DESIGN", "MODE_NAMES", "RemoteController", "ServedRun"]

DESIGN = "lqi"
"""The catalogue controller whose design point the served run takes: the measurement
noise is scaled by it, as in ``simulate`` (any design at the operating point gives the
same point)."""
MODE_NAMES = ("held", *MODES)
"""``mode``: the metering mode the commands' valve lines make, or held (a valve closed)."""


@final
@dataclass(frozen=True, slots=True)
class RemoteController(Controller):
    """The network's controller: the fields are the design point's law's (module notes)."""

    exchange: Exchange | None = None
    stop: threading.Event | None = None

    def session(self, limit: float = COMMAND_LIMIT) -> ControllerSession:
        """A served run's controller: the client's commands, sample by sample."""
        return _RemoteSession(self, limit)


class _RemoteSession(ControllerSession):
    def __init__(self, controller: RemoteController, limit: float) -> None:
        super().__init__(controller, limit)
        assert controller.exchange is not None
        assert controller.stop is not None
        self.exchange, self.halt = controller.exchange, controller.stop
        self.sample = 0
        self.started = math.nan

    def _wait(self, k: int) -> bool:
        """Wait for sample ``k``'s turn; False when the run is stopped."""
        exchange = self.exchange
        if k == 0:
            if not exchange.wait_for_owner(self.halt):
                return False
            exchange.start()
            self.started = exchange.started
        if exchange.stepped:
            return exchange.wait_for_step(self.halt)
        deadline = self.started + k * exchange.sample_time
        while (left := deadline - time.perf_counter()) > 0.0:
            if self.halt.is_set():
                return False
            time.sleep(min(left, 0.05))
        exchange.lateness[k] = time.perf_counter() - deadline
        return not self.halt.is_set()

    def step(
        self,
        z: NDArray[np.float64],
        measurement: NDArray[np.float64],
        reference: NDArray[np.float64],
        *,
        position: float = 0.0,
    ) -> Sample:
        """Publish sample ``k``, wait for its turn, and take the client's command."""
        k = self.sample
        exchange = self.exchange
        applied = exchange.snapshot()[4]  # the previous sample's command, for its mode
        mode = MODE_NAMES[int(lines_mode(applied[np.newaxis], measurement[:1])[0]) + 1]
        measured = np.array([position, *measurement])
        if exchange.stepped or k == 0:
            exchange.publish(k, measured, mode)  # (in real time: the start, before it runs)
        go = self._wait(k)
        if go and not exchange.stepped:
            exchange.publish(k, measured, mode)  # at its time, not before
        # a NaN command ends the run here (simulate stops at it)
        command = exchange.command_now() if go else np.full(2, np.nan)
        self.sample += 1
        return Sample(command, command.copy(), z, self.inputs(measurement, reference))

    def command(
        self,
        z: NDArray[np.float64],
        w: NDArray[np.float64],
        c: NDArray[np.float64],
        d: NDArray[np.float64],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Not used: :meth:`step` takes the client's command."""
        raise NotImplementedError


class ServedRun:
    """A plant served to clients (module notes).

    Parameters
    ----------
    system : SystemParameters
        The plant (the scenario's mounting is applied).
    scenario : Scenario
        Its load profile, references' time base, sample time, noise and axis effects.
    condition : OperatingCondition
        The design point the noise is scaled by (the configuration's operating point).
    stepped : bool
        Clients step the plant, or it runs in real time.
    watchdog : float
        [s]; see :class:`~smismo.serve.exchange.Exchange`. 0: off.
    seed : int, optional
        The noise seed (the scenario's by default).
    """

    def __init__(
        self,
        system: SystemParameters,
        scenario: Scenario,
        condition: OperatingCondition,
        *,
        stepped: bool,
        watchdog: float,
        seed: int | None = None,
    ) -> None:
        self.exchange = Exchange(scenario.sample_time, stepped, float(watchdog))
        if not stepped:
            self.exchange.lateness = np.full(scenario.samples, np.nan)
        self._stop = threading.Event()
        mounted = system.with_mounting(vertical=scenario.vertical)
        law = build(DESIGN, mounted, condition, sample_time=scenario.sample_time)
        fields = {f.name: getattr(law, f.name) for f in dataclasses.fields(Controller)}
        self.controller = RemoteController(**fields, exchange=self.exchange, stop=self._stop)
        self.system, self.scenario, self.seed = system, scenario, seed
        self._result: SimulationResult | None = None
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="smismo-plant", daemon=True)

    def start(self, timeout: float = 60.0) -> None:
        """Start the plant's thread and wait until it has published its start.

        The plant then waits for a client to own the axis.

        Raises
        ------
        RuntimeError
            If the plant fails to start (its error chained) or takes over ``timeout`` [s].
        """
        self._thread.start()
        if not self.exchange.wait_published(timeout):
            raise RuntimeError(f"the plant did not start within {timeout:g} s")
        if self._error is not None:
            raise RuntimeError(f"the served run failed: {self._error}") from self._error

    def _run(self) -> None:
        served = None
        try:
            result = simulate(self.system, self.controller, self.scenario, seed=self.seed)
            self._result = _served(result)
            served = self._result.completed
        except BaseException as error:  # reported by result()
            self._error = error
        finally:
            self.exchange.end(served)

    def stop(self, timeout: float = 10.0) -> None:
        """Stop serving: the run ends at the sample it is at."""
        self._stop.set()
        self._thread.join(timeout)

    @property
    def running(self) -> bool:
        """Whether the plant's thread is still serving."""
        return self._thread.is_alive()

    def wait(self, timeout: float | None = None) -> bool:
        """Wait until the run ends; False if it has not within ``timeout`` [s]."""
        self._thread.join(timeout)
        return not self._thread.is_alive()

    def result(self) -> SimulationResult:
        """The run as far as it was served (every array cut at the last served sample).

        Raises
        ------
        RuntimeError
            If the plant's thread is still running or failed (its error chained).
        """
        if self._thread.is_alive():
            raise RuntimeError("the served run is still going: stop() it first")
        if self._error is not None:
            raise RuntimeError(f"the served run failed: {self._error}") from self._error
        assert self._result is not None
        return self._result


def _served(result: SimulationResult) -> SimulationResult:
    """``result`` cut at its last completed sample: the samples a client was served."""
    n = result.completed
    if n == result.time.size:
        return result
    cut = {
        f.name: getattr(result, f.name)[:n]
        for f in dataclasses.fields(result)
        if isinstance(getattr(result, f.name), np.ndarray)
        and getattr(result, f.name).shape[:1] == result.time.shape
    }
    return dataclasses.replace(result, **cut)
