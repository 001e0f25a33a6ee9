"""What the served plant and its protocol front ends share: measurements, commands, faults.

The plant runs in a thread of its own (:mod:`smismo.serve.plant`); the OPC UA and Modbus
front ends run in the server's event loop. :class:`Exchange` is the one place between
them, behind one lock:

- the plant publishes each sample's measurements (as the sensors give them) and time;
- a client writes the valve commands. Every write is checked first
  (:func:`command_refusal`): a refused write is logged and never applied;
- the first client that writes or steps owns the axis; another client's writes and steps
  are refused until the owner lets go (its session or connection ends);
- in stepped mode a client's ``Step`` lets the plant advance a number of samples;
- the watchdog: no command for longer than its time gives the safe output (both valves
  closed) and latches ``fault``, until the owner resets it.
"""

from __future__ import annotations

import asyncio
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "COMMAND_NAMES",
    "MEASUREMENT_NAMES",
    "Exchange",
    "RefusedError",
    "command_refusal",
]

LOG = logging.getLogger("smismo.serve")
MEASUREMENT_NAMES = ("x_p", "v", "p_p", "p_r")
"""The measurements a client reads, SI units: [m], [m/s], [Pa], [Pa]."""
COMMAND_NAMES = ("x_vp", "x_vr")
"""The valve commands a client writes, in [-1, 1]."""
SAFE_COMMAND = (0.0, 0.0)
"""Both valves closed: the axis held where it is."""


class RefusedError(Exception):
    """A client's request refused: ``reason`` says why, ``kind`` which rule it broke.

    ``kind`` is ``"range"`` (NaN or outside [-1, 1], a step of no samples), ``"type"``
    (not a number), ``"address"`` (part of a value), ``"read-only"`` (a measurement),
    ``"mode"`` (a step in real time), ``"owner"`` (another client owns the axis) or
    ``"ended"`` (the run is over); each protocol maps it to its own status (an OPC UA
    ``Bad_*``, a Modbus exception).
    """

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(reason)
        self.kind = kind
        self.reason = reason
        self.noted = False  # counted and logged by an Exchange


def command_refusal(name: str, value: object) -> RefusedError | None:
    """Why writing ``value`` to the command ``name`` is refused, or None where it is not."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
        return RefusedError(
            "type", f"{name} = {value!r} is not a number: allowed a float in [-1, 1]"
        )
    number = float(value)
    if not math.isfinite(number) or not -1.0 <= number <= 1.0:
        return RefusedError("range", f"{name} = {number!r} is out of range: allowed [-1, 1]")
    return None


@dataclass
class Exchange:
    """The served axis' shared state (module notes); every method takes the lock.

    Attributes
    ----------
    sample_time : float
        The plant's sample [s].
    stepped : bool
        Whether the clients step the plant (else it follows the wall clock).
    watchdog : float
        The longest time without a command [s] before the safe output; in stepped mode
        counted in the plant's own time, in real time by the wall clock. 0: off.
    refusals : dict of str to int
        Refused requests so far, by :class:`RefusedError` kind.
    lateness : ndarray
        In real time, how late each sample was published [s] (NaN: not yet), by the
        plant's thread; allocated for the whole run, so that serving does not grow.
    listeners : list of callable
        Called (in the plant's thread) after each published sample.
    """

    sample_time: float
    stepped: bool
    watchdog: float
    measured: NDArray[np.float64] = field(default_factory=lambda: np.zeros(4))
    command: NDArray[np.float64] = field(default_factory=lambda: np.array(SAFE_COMMAND))
    sample: int = 0
    fault: bool = False
    mode: str = "starting"
    owner: str | None = None
    ended: bool = False
    published: bool = False
    started: float = math.nan
    """When the run began, by ``time.perf_counter`` [s] (NaN: not yet)."""
    refusals: dict[str, int] = field(default_factory=dict)
    lateness: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))
    listeners: list[Callable[[], None]] = field(default_factory=list)
    _pending: int = 0
    _commanded_at: float = 0.0
    _commanded_sample: int = 0
    _condition: threading.Condition = field(default_factory=threading.Condition)
    _waiters: list[tuple[int, asyncio.AbstractEventLoop, asyncio.Future[float]]] = field(
        default_factory=list
    )

    @property
    def time(self) -> float:
        """The plant's time [s] at the published sample."""
        return self.sample * self.sample_time

    def snapshot(self) -> tuple[NDArray[np.float64], float, bool, str, NDArray[np.float64]]:
        """``(measured, time [s], fault, mode, command)`` as one consistent copy."""
        with self._condition:
            return self.measured.copy(), self.time, self.fault, self.mode, self.command.copy()

    # --- the clients' side ---------------------------------------------------------

    def _claim(self, client: str) -> None:
        if self.ended:
            raise RefusedError("ended", "the run has ended")
        if self.owner is None:
            self.owner = client
            LOG.info("client %s owns the axis", client)
            self._condition.notify_all()
        elif self.owner != client:
            raise RefusedError("owner", f"the axis is owned by another client ({self.owner})")

    def apply(
        self,
        client: str,
        *,
        commands: dict[str, object] | None = None,
        reset: bool = False,
        samples: int = 0,
    ) -> int:
        """Check a client's request whole, then apply it: all of it or none.

        Parameters
        ----------
        client : str
            Who asks (its protocol's session or connection).
        commands : dict, optional
            Valve commands by name (:data:`COMMAND_NAMES`), each in [-1, 1].
        reset : bool
            Reset the latched fault (the valves stay closed until the next command).
        samples : int
            Let the plant advance this many samples (stepped mode); 0: none.

        Returns
        -------
        int
            The sample the plant reaches once the steps granted so far are taken.

        Raises
        ------
        RefusedError
            For a command :func:`command_refusal` refuses, a step in real time or of a
            negative count, a client that is not the owner, or a run that has ended.
        """
        with self._condition:
            try:
                for name, value in (commands or {}).items():
                    if name not in COMMAND_NAMES:
                        raise RefusedError("type", f"{name} is not a command: allowed x_vp, x_vr")
                    refusal = command_refusal(name, value)
                    if refusal is not None:
                        raise refusal
                if samples and not self.stepped:
                    reason = "Step is for --stepped mode: the plant runs in real time"
                    raise RefusedError("mode", reason)
                if samples < 0:
                    raise RefusedError("range", f"samples = {samples}: allowed 1 or more")
                self._claim(client)
            except RefusedError as refusal:
                self._refused(client, refusal)
                raise
            if reset and self.fault:
                LOG.info("client %s reset the fault", client)
                self.fault = False
                self._restart_watchdog()
            if commands:
                for name, value in commands.items():
                    self.command[COMMAND_NAMES.index(name)] = float(value)  # type: ignore[arg-type]
                self._restart_watchdog()
            if samples:
                self._pending += samples
                self._condition.notify_all()
            return self.sample + self._pending

    def _restart_watchdog(self) -> None:
        self._commanded_at = time.monotonic()
        self._commanded_sample = self.sample

    def write_command(self, client: str, values: dict[str, object]) -> None:
        """Apply the commands ``values`` (by name) of ``client``, all or none (:meth:`apply`)."""
        self.apply(client, commands=values)

    def reset_fault(self, client: str) -> None:
        """Clear the latched ``fault`` (:meth:`apply`).

        The valves stay closed until the next command.
        """
        self.apply(client, reset=True)

    def step(self, client: str, samples: int, timeout: float) -> float:
        """Advance the plant ``samples`` samples (stepped mode); return the new time [s].

        Raises
        ------
        RefusedError
            As :meth:`apply`, and for ``samples`` < 1.
        TimeoutError
            If the plant has not advanced within ``timeout`` [s]; the steps it has not
            taken are taken back.
        """
        self._check_samples(client, samples)
        target = self.apply(client, samples=samples)
        with self._condition:
            if not self._condition.wait_for(lambda: self.sample >= target or self.ended, timeout):
                self._take_back(target)
                raise TimeoutError(f"the plant did not advance {samples} samples in {timeout} s")
            return self.time

    async def step_async(
        self,
        client: str,
        samples: int,
        timeout: float,
        commands: dict[str, object] | None = None,
    ) -> float:
        """:meth:`step` for an event loop, without a thread of its own.

        ``commands`` are applied with the step, or neither.
        """
        self._check_samples(client, samples)
        loop = asyncio.get_running_loop()
        future: asyncio.Future[float] = loop.create_future()
        with self._condition:
            target = self.apply(client, commands=commands, samples=samples)
            waiter = (target, loop, future)
            self._waiters.append(waiter)
        try:
            return await asyncio.wait_for(future, timeout)
        except TimeoutError:
            with self._condition:
                self._take_back(target)
            raise TimeoutError(
                f"the plant did not advance {samples} samples in {timeout} s"
            ) from None
        finally:
            with self._condition:
                if waiter in self._waiters:
                    self._waiters.remove(waiter)

    def _check_samples(self, client: str, samples: int) -> None:
        if samples < 1:
            refusal = RefusedError("range", f"samples = {samples}: allowed 1 or more")
            self.note(client, refusal)
            raise refusal

    def _take_back(self, target: int) -> None:
        """A step that timed out: the samples of it the plant has not taken (the lock held)."""
        self._pending = max(0, self._pending - max(0, target - self.sample))

    def _wake(self) -> None:
        """Resolve the waiters whose sample has come (the lock held)."""
        for waiter in [w for w in self._waiters if self.ended or self.sample >= w[0]]:
            self._waiters.remove(waiter)
            _, loop, future = waiter
            loop.call_soon_threadsafe(_resolve, future, self.time)

    def release(self, client: str) -> None:
        """``client`` is gone: it no longer owns the axis (the watchdog still runs)."""
        with self._condition:
            if self.owner == client:
                LOG.info("client %s let go of the axis", client)
                self.owner = None

    def note(self, client: str, refusal: RefusedError) -> None:
        """Count and log a refusal of ``client``'s request (once)."""
        with self._condition:
            self._refused(client, refusal)

    def _refused(self, client: str, refusal: RefusedError) -> None:
        if refusal.noted:
            return
        refusal.noted = True
        self.refusals[refusal.kind] = self.refusals.get(refusal.kind, 0) + 1
        LOG.warning("refused %s: %s", client, refusal.reason)

    # --- the plant's side ----------------------------------------------------------

    def publish(self, sample: int, measured: NDArray[np.float64], mode: str) -> None:
        """The plant's measurements ``[x_p, v, p_p, p_r]`` at ``sample``."""
        with self._condition:
            self.sample = sample
            self.measured[:] = measured
            self.mode = mode
            self.published = True
            self._condition.notify_all()
            self._wake()
        for listener in self.listeners:
            listener()

    def wait_published(self, timeout: float) -> bool:
        """Block until the plant has published its first sample (or ended)."""
        with self._condition:
            return self._condition.wait_for(lambda: self.published or self.ended, timeout)

    def wait_for_owner(self, stop: threading.Event) -> bool:
        """Block until a client owns the axis (the run starts then); False: stop."""
        with self._condition:
            while self.owner is None:
                if stop.is_set():
                    return False
                self._condition.wait(0.05)
            return True

    def wait_for_step(self, stop: threading.Event) -> bool:
        """Block until a client lets the plant take a sample (stepped); False: stop."""
        with self._condition:
            while self._pending == 0:
                if stop.is_set():
                    return False
                self._condition.wait(0.05)
            self._pending -= 1
            return True

    def command_now(self) -> NDArray[np.float64]:
        """The command the plant applies this sample.

        The client's, or the safe output once the watchdog has run out (which latches
        ``fault``).
        """
        with self._condition:
            if self.watchdog > 0.0 and not self.fault:
                if self.stepped:
                    late = (self.sample - self._commanded_sample) * self.sample_time
                else:
                    late = time.monotonic() - self._commanded_at
                if late > self.watchdog + 1e-12:
                    self.fault = True
                    LOG.warning("watchdog: no command for %.3g s, valves closed", late)
            if self.fault:
                self.command[:] = SAFE_COMMAND
            return self.command.copy()

    def start(self) -> None:
        """The served run begins: its clock (:attr:`started`) and the watchdog start."""
        with self._condition:
            self.started = time.perf_counter()
            self._restart_watchdog()

    def end(self, samples: int | None = None) -> None:
        """The run is over after ``samples`` samples (its time is their end).

        Pending steps return, new requests are refused.
        """
        with self._condition:
            if samples is not None:
                self.sample = samples
            self.ended = True
            self.mode = "ended"
            self._condition.notify_all()
            self._wake()


def _resolve(future: asyncio.Future[float], now: float) -> None:
    if not future.done():
        future.set_result(now)
