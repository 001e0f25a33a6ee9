"""Which metering mode to run and at what pressure: the pressure planner and the supervisor.

The thesis holds the rod pressure at 20 bar and never switches. Independent metering can
do better on two counts (:mod:`smismo.analysis.mode_ranges` has the modes and where each holds
a steady motion):

- :class:`PressurePlanner`: the lowest rod-pressure reference at which the mode holds the
  present load and velocity with a margin to cavitation (every chamber at least
  ``cavitation_margin`` above the cavitation pressure) and to valve saturation (each valve
  passes its flow within ``opening`` of its full opening), rate-limited.
- :class:`ModeSupervisor`: per sample, the mode with the least pump flow that holds the
  reference velocity against the estimated load with a margin of ``force_hysteresis``
  (a mode in use is left only when it no longer holds the load at all), kept for at least
  ``dwell`` unless the direction of motion changes.

With a constant-pressure pump (the thesis' supply) the pump's power is ``p_s Q_s``: only
the modes, which cut the pump flow ``Q_s``, save energy; a lower pressure level moves the
throttling loss from one valve to the other and keeps the pressures off the limits.

Examples
--------
>>> from smismo.params import SystemParameters
>>> planner = PressurePlanner()
>>> round(planner.target("extension", SystemParameters(), 100e3, 0.03) / 1e5, 1)  # bar
17.0
>>> ModeSupervisor().cheapest(+1, SystemParameters(), PressurePlanner(), 0.0, 0.03)
'high-side regeneration'
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import ClassVar

from smismo.analysis.mode_ranges import (
    MODES,
    Connection,
    Ranges,
    forces_within,
    pressure_ranges,
    rod_pressures_within,
)
from smismo.errors import ParameterError
from smismo.params import NON_NEGATIVE, Bound, SystemParameters, Validated, quantity
from smismo.units import BAR, KILONEWTON

__all__ = [
    "ECONOMY",
    "MODE_NAMES",
    "BoundPlanner",
    "ModeSupervisor",
    "PressurePlanner",
    "powered",
    "valve_box",
]

MODE_NAMES: tuple[str, ...] = tuple(MODES)
"""The metering modes in the order of their codes (a result's ``mode`` indexes it)."""

ECONOMY: dict[int, tuple[str, ...]] = {
    +1: ("low-side regeneration, extending", "high-side regeneration", "extension"),
    -1: ("low-side regeneration, retracting", "retraction"),
}
"""Per direction of motion, the modes by pump flow: none, ``(A_p - A_r) |v|``, all."""


def powered(direction: int) -> str:
    """The powered mode of a direction (+1 extending, -1 retracting): it holds any load."""
    return "extension" if direction > 0 else "retraction"


def _known(mode: str) -> Connection:
    """The connections of ``mode``, or a ParameterError naming the allowed ones."""
    if mode not in MODES:
        raise ParameterError(f"metering mode {mode!r}: allowed {', '.join(MODE_NAMES)}")
    return MODES[mode]


def valve_box(mode: str, limit: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """The command ranges [-] that keep each valve on its line in ``mode``.

    The piston valve opens to supply at positive commands, the rod valve at negative
    ones; ``limit`` [-] is the valve limit.
    """
    connection = _known(mode)
    piston = (0.0, limit) if connection.piston == "supply" else (-limit, 0.0)
    rod = (-limit, 0.0) if connection.rod == "supply" else (0.0, limit)
    return piston, rod


@dataclass(frozen=True, kw_only=True, slots=True)
class PressurePlanner(Validated):
    """The rod-pressure reference: the lowest at which the mode holds the motion.

    Attributes
    ----------
    cavitation_margin : float
        Distance of every chamber pressure above the cavitation pressure [Pa].
    opening : float
        The largest opening the planned point may ask of a valve [-], in (0, 1]: the rest
        is the controller's authority.
    least_drop : float
        The least pressure drop [Pa] planned across a valve metering oil out of its
        chamber: a back pressure that keeps the outflow under control at low speed (an
        overrunning load reversing, say) where the flow alone would ask for none.
    rate : float
        Largest rate of change of the reference [Pa/s] (a load that lowers the top of the
        pressures that hold the motion moves it down at once): a rod
        chamber is brought to a regeneration mode's level by the motion compressing it
        (about 230 bar/s at 0.03 m/s mid-stroke for the thesis cylinder), so faster is
        not followed.
    passive_share : float
        Of the rate at which the motion alone compresses or expands the rod chamber, the
        share [-] the reference may change at where the valve's line cannot make the
        change (a rise while the rod chamber empties, a fall while it fills).
    level : float or None
        A fixed rod pressure [Pa] for the powered modes in place of the lowest (the
        thesis' 20 bar), to tell the planner's share of a saving from the modes'.
    """

    section: ClassVar[str] = "planner"
    cavitation_margin: float = quantity(
        2.0 * BAR, "Pa", NON_NEGATIVE, doc="margin of every chamber above cavitation"
    )
    opening: float = quantity(
        0.8, "1", Bound(0.0, 1.0, high_closed=True), doc="largest opening planned for a valve"
    )
    least_drop: float = quantity(
        5.0 * BAR, "Pa", NON_NEGATIVE, doc="least drop across a valve metering out"
    )
    rate: float = quantity(300.0 * BAR, "Pa/s", doc="largest rate of change of the reference")
    passive_share: float = quantity(
        1.0, "1", Bound(0.0, 1.0, high_closed=True), doc="share of the chamber's own rate"
    )
    level: float | None = quantity(
        None, "Pa", NON_NEGATIVE, doc="fixed rod pressure of the powered modes (omit: planned)",
        optional=True,
    )  # fmt: skip

    def bound(self, system: SystemParameters) -> BoundPlanner:
        """The planner for ``system``, keeping what a run asks again (:class:`BoundPlanner`)."""
        return BoundPlanner(self, system)

    def interval(
        self, mode: str, system: SystemParameters, force: float, velocity: float
    ) -> tuple[float, float]:
        """The rod pressures [Pa] at which ``mode`` holds a motion at these margins.

        At ``velocity`` [m/s] against ``force`` [N]; NaN where there are none. A velocity
        against the mode's direction counts as rest (the axis holding between motions).
        With a fixed ``level`` the powered modes' interval is that level alone.
        """
        return self.bound(system).interval(mode, force, velocity)

    def target(self, mode: str, system: SystemParameters, force: float, velocity: float) -> float:
        """The lowest rod pressure [Pa] of :meth:`interval` (NaN where it is empty)."""
        return self.interval(mode, system, force, velocity)[0]

    def holds(
        self, mode: str, system: SystemParameters, force: float, velocity: float, margin: float
    ) -> bool:
        """Whether ``mode`` holds a motion against a load and any within a margin.

        At ``velocity`` [m/s] against every force within ``margin`` [N] of ``force`` [N],
        at this planner's margins (never against the mode's direction).
        """
        return self.bound(system).holds(mode, force, velocity, margin)

    def step(
        self,
        reference: float,
        target: float,
        interval: tuple[float, float],
        sample_time: float,
        passive: tuple[int, float] = (0, math.inf),
    ) -> float:
        """The reference [Pa] one sample of ``sample_time`` [s] on.

        Towards ``target`` [Pa] at the rate limit, then below the top of ``interval``
        [Pa] (the present mode's: a load that lowers it, as one rising beyond what
        high-side regeneration holds, moves the reference down at once); held where
        ``target`` is NaN. ``passive`` ``(sign, rate)``: the direction (+1 rise, -1
        fall) in which only the motion can change the rod pressure in the present mode
        (compressing or expanding the chamber: its valve's line cannot), and the rate
        [Pa/s] it does so at; that way the reference moves at ``passive_share`` of it.
        """
        high = interval[1]
        moved = reference
        if not math.isnan(target):
            change = target - reference
            rate = self.rate
            if passive[0] * change > 0.0:
                rate = min(rate, self.passive_share * passive[1])
            most = rate * sample_time
            moved = reference + min(most, max(-most, change))
        return moved if math.isnan(high) else min(high, moved)


class BoundPlanner:
    """A :class:`PressurePlanner` for one system, as a metered run asks it every sample.

    Its :meth:`interval`, :meth:`target` and :meth:`holds`, without the system. The
    chambers' admissible pressures (:func:`~smismo.analysis.mode_ranges.pressure_ranges`,
    which the load does not enter) are kept per mode at the last velocity asked: a
    reference velocity that stays put asks for them once. The load's share is computed
    at every call; the numbers are the planner's own.
    """

    __slots__ = ("_last", "planner", "system")

    def __init__(self, planner: PressurePlanner, system: SystemParameters) -> None:
        self.planner = planner
        self.system = system
        self._last: dict[str, tuple[float, Ranges]] = {}

    def ranges(self, mode: str, velocity: float) -> Ranges:
        """The chambers' pressures [Pa] in ``mode`` at ``velocity`` [m/s], the planner's margins."""
        last = self._last.get(mode)
        if last is not None and last[0] == velocity:
            return last[1]
        planner = self.planner
        found = pressure_ranges(
            mode, self.system, velocity, planner.cavitation_margin, planner.opening,
            planner.least_drop,
        )  # fmt: skip
        self._last[mode] = (velocity, found)
        return found

    def interval(self, mode: str, force: float, velocity: float) -> tuple[float, float]:
        """:meth:`PressurePlanner.interval` on this system."""
        direction = _known(mode).direction
        velocity = direction * max(0.0, direction * velocity)
        level = self.planner.level
        if level is not None and mode in ("extension", "retraction"):
            return level, level
        low, high = rod_pressures_within(self.ranges(mode, velocity), self.system, force, velocity)
        return (low, high) if low <= high else (math.nan, math.nan)

    def target(self, mode: str, force: float, velocity: float) -> float:
        """:meth:`PressurePlanner.target` on this system."""
        return self.interval(mode, force, velocity)[0]

    def holds(self, mode: str, force: float, velocity: float, margin: float) -> bool:
        """:meth:`PressurePlanner.holds` on this system."""
        if velocity * _known(mode).direction < 0.0:
            return False
        low, high = forces_within(self.ranges(mode, velocity), self.system, velocity)
        return bool(low + margin <= force <= high - margin)


@dataclass(frozen=True, kw_only=True, slots=True)
class ModeSupervisor(Validated):
    """When to switch metering modes.

    Attributes
    ----------
    modes : tuple of str
        The modes it may use besides the powered ones (extension, retraction).
    force_hysteresis : float
        How far inside its force range [N] the load must be for a mode to be entered.
    exit_margin : float
        A mode in use is left when the load comes this close [N] to its range's end.
    dwell : float
        Least time [s] in a powered mode before a regeneration mode is approached, and of
        a steady reference before one is entered (a regeneration mode that no longer holds
        the load is left at once).
    hold_velocity : float
        Below this reference speed [m/s] the axis is holding: the powered mode of the last
        direction, each valve free to take either line.

    load_filter : float
        Time constant of the first-order filter of the measurements the load estimate
        and the switching are taken from [s].
    approach_tolerance : float
        How close the rod pressure must come to the next mode's before a valve changes
        its line [Pa].
    approach_timeout : float
        Longest approach to the next mode's pressure before it is given up [s].
    steady_tolerance : float
        A mode that saves flow is entered only in a steady motion: after the reference
        velocity has stayed within this fraction [-] of its value for ``dwell``.
    """

    section: ClassVar[str] = "supervisor"
    modes: tuple[str, ...] = (
        "high-side regeneration",
        "low-side regeneration, extending",
        "low-side regeneration, retracting",
    )
    force_hysteresis: float = quantity(
        10.0 * KILONEWTON, "N", NON_NEGATIVE, doc="margin inside a mode's force range to enter it"
    )
    exit_margin: float = quantity(
        3.0 * KILONEWTON, "N", NON_NEGATIVE, doc="distance to a mode's range end to leave it"
    )
    dwell: float = quantity(0.2, "s", NON_NEGATIVE, doc="least time in a mode")
    hold_velocity: float = quantity(
        2.0e-3, "m/s", NON_NEGATIVE, doc="reference speed below which the axis holds"
    )
    load_filter: float = quantity(0.05, "s", doc="time constant of the load estimate's filter")
    approach_tolerance: float = quantity(
        3.0 * BAR, "Pa", doc="rod pressure error at which a valve changes its line"
    )
    approach_timeout: float = quantity(1.0, "s", doc="longest approach to a mode's pressure")
    steady_tolerance: float = quantity(
        0.1, "1", NON_NEGATIVE, doc="change of the reference velocity a steady motion allows"
    )

    def _check_relations(self) -> None:
        if self.exit_margin > self.force_hysteresis:
            self._fail(
                "exit_margin", f"must be at most force_hysteresis = {self.force_hysteresis:g} N"
            )
        given: object = self.modes
        wrong = ParameterError(f"supervisor.modes = {given!r} is not a list of mode names")
        if isinstance(given, str):
            raise wrong
        if not isinstance(given, Iterable):
            raise wrong
        modes = tuple(given)
        if not all(isinstance(m, str) for m in modes):
            raise wrong
        unknown = [m for m in modes if m not in MODES or m in ("extension", "retraction")]
        if unknown:
            allowed = ", ".join(m for m in MODE_NAMES if m not in ("extension", "retraction"))
            raise ParameterError(f"supervisor.modes: {unknown[0]!r} is not allowed: {allowed}")
        object.__setattr__(self, "modes", modes)

    def cheapest(
        self,
        direction: int,
        system: SystemParameters,
        planner: PressurePlanner,
        force: float,
        velocity: float,
        current: str | None = None,
    ) -> str:
        """The mode with the least pump flow that holds the motion; the powered one if none.

        At ``velocity`` [m/s] against ``force`` [N]: ``current`` within ``exit_margin`` of
        its range, any other within ``force_hysteresis``.
        """
        return self.cheapest_of(direction, planner.bound(system), force, velocity, current)

    def cheapest_of(
        self,
        direction: int,
        planner: BoundPlanner,
        force: float,
        velocity: float,
        current: str | None = None,
    ) -> str:
        """:meth:`cheapest` with a planner bound to the system (:meth:`PressurePlanner.bound`)."""
        if direction not in ECONOMY:
            raise ParameterError(f"direction = {direction!r}: allowed +1 (extending), -1")
        for mode in ECONOMY[direction]:
            if mode not in self.modes:
                continue
            margin = self.exit_margin if mode == current else self.force_hysteresis
            if planner.holds(mode, force, velocity, margin):
                return mode
        return powered(direction)
