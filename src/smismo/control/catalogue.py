"""The controller catalogue: every controller smismo runs by name, and what it is.

One :class:`CatalogueEntry` per controller holds its name, family, whether it has integral
action, an estimator, a schedule along the stroke, which kind of controller it is (a linear
:class:`~smismo.control.realisation.Realisation` or a
:class:`~smismo.control.mpc.PredictiveController`), what it needs beyond the core install,
and how it is built. Every other module asks the catalogue; none tests names itself.

Examples
--------
>>> entry("lqg-i").estimator, entry("lqg-i").winds_up, entry("lqr").winds_up
(True, True, False)
>>> names(thesis=True)
('fsf', 'fsf-i', 'lqr', 'lqi', 'lqg-i')
>>> names(thesis=True, integral=True)
('fsf-i', 'lqi', 'lqg-i')
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from smismo.control._remembered import remembered
from smismo.control.controller import DEFAULT_TRACKING_TIME, Controller
from smismo.control.hinf import design_hinf
from smismo.control.model import DesignModel, design_model
from smismo.control.mpc import PredictiveController, predictive_controller
from smismo.control.presets import thesis_fsf, thesis_fsf_i, thesis_lqg_i, thesis_lqi, thesis_lqr
from smismo.control.realisation import Realisation, realise
from smismo.control.scheduling import DesignMethod, scheduled_controller
from smismo.control.synthesis import DEFAULT_SAMPLE_TIME, ControllerDesign, Domain
from smismo.errors import ParameterError
from smismo.params import OperatingCondition, SystemParameters
from smismo.trim import operating_point_for

__all__ = [
    "CATALOGUE",
    "BuildRequest",
    "CatalogueEntry",
    "build",
    "design",
    "entry",
    "names",
    "parse_names",
]

Family = Literal["pole placement", "LQ", "LQG", "H-infinity", "predictive"]
AntiWindup = Literal["back-calculation", "observer form"]


@dataclass(frozen=True, kw_only=True, slots=True)
class BuildRequest:
    """What a controller is built for.

    Attributes
    ----------
    system : SystemParameters
        The nominal system, mounted as the controller will run.
    condition : OperatingCondition
        The linearisation point (a scheduled controller replaces its position).
    sample_time : float
        [s].
    domain : {"discrete", "continuous"}
        Where the gains of the thesis' designs are computed.
    anti_windup : bool
        Applied where the entry has anti-windup (:attr:`CatalogueEntry.winds_up`).
    tracking_time : float
        Anti-windup time constant T_t [s].
    """

    system: SystemParameters
    condition: OperatingCondition
    sample_time: float = DEFAULT_SAMPLE_TIME
    domain: Domain = "discrete"
    anti_windup: bool = False
    tracking_time: float = DEFAULT_TRACKING_TIME

    def model(self) -> DesignModel:
        """The design model at the linearisation point."""
        return design_model(operating_point_for(self.system, self.condition))


@dataclass(frozen=True, kw_only=True, slots=True)
class CatalogueEntry:
    """One controller of the catalogue.

    Attributes
    ----------
    name : str
    family : str
        ``"pole placement"``, ``"LQ"``, ``"LQG"``, ``"H-infinity"`` or ``"predictive"``.
    description : str
        One line for help texts and reports.
    thesis : bool
        One of the thesis' five controllers.
    integral : bool
        Integral action by explicit integrators of the tracking errors.
    estimator : bool
        Runs on a Kalman filter's estimate of the states.
    scheduled : bool
        Its matrices follow the measured position along the stroke.
    kind : type
        :class:`~smismo.control.realisation.Realisation` (the compiled kernels run it) or
        :class:`~smismo.control.mpc.PredictiveController` (the compiled predictive loop).
    anti_windup : str or None
        What anti-windup does for it: ``"back-calculation"`` of its integrators,
        ``"observer form"`` for a dynamic controller's states, or None (nothing winds up).
    requires : tuple of str
        The optional extras it needs (``pip install 'smismo[EXTRA]'``).
    base : str or None
        The catalogue entry it is built on (scheduled and predictive controllers).
    method : callable or None
        Its design method on a design model (the controllers designed at one point).
    """

    name: str
    family: Family
    description: str
    thesis: bool = False
    integral: bool = False
    estimator: bool = False
    scheduled: bool = False
    kind: type[Controller] = Realisation
    anti_windup: AntiWindup | None = None
    requires: tuple[str, ...] = ()
    base: str | None = None
    method: DesignMethod | None = None
    builder: Callable[[CatalogueEntry, BuildRequest], Controller] | None = None

    @property
    def winds_up(self) -> bool:
        """Whether anti-windup applies (integrators or a dynamic controller)."""
        return self.anti_windup is not None

    @property
    def predictive(self) -> bool:
        """Whether it solves a programme per sample (and runs in the predictive loop)."""
        return issubclass(self.kind, PredictiveController)

    def build(self, request: BuildRequest) -> Controller:
        """Design and realise the controller for ``request``."""
        builder = _at_one_point if self.builder is None else self.builder
        return builder(self, request)


def _at_one_point(entry: CatalogueEntry, request: BuildRequest) -> Controller:
    designed = design(entry.name, request.model(), domain=request.domain,
                      sample_time=request.sample_time)  # fmt: skip
    return realise(
        designed,
        anti_windup=request.anti_windup and entry.winds_up,
        tracking_time=request.tracking_time,
    )


def _scheduled(entry: CatalogueEntry, request: BuildRequest) -> Controller:
    assert entry.base is not None
    method = CATALOGUE[entry.base].method
    assert method is not None
    return scheduled_controller(
        method, request.system, request.condition, name=entry.name, domain=request.domain,
        sample_time=request.sample_time, anti_windup=request.anti_windup,
        tracking_time=request.tracking_time,
    )  # fmt: skip


def _predictive(entry: CatalogueEntry, request: BuildRequest) -> Controller:
    return predictive_controller(
        request.model(), estimator=entry.estimator, name=entry.name,
        sample_time=request.sample_time, anti_windup=request.anti_windup,
        tracking_time=request.tracking_time,
    )  # fmt: skip


@remembered
def _hinf(model: DesignModel, *, domain: Domain, sample_time: float) -> ControllerDesign:
    """H-infinity with its default weights (always synthesised in continuous time)."""
    return design_hinf(model, sample_time=sample_time)


_ENTRIES = (
    CatalogueEntry(
        name="fsf", family="pole placement", thesis=True, method=thesis_fsf,
        description="full state feedback by pole placement (thesis 7.3)",
    ),
    CatalogueEntry(
        name="fsf-i", family="pole placement", thesis=True, integral=True,
        anti_windup="back-calculation", method=thesis_fsf_i,
        description="full state feedback with integrators by pole placement (thesis 7.4)",
    ),
    CatalogueEntry(
        name="lqr", family="LQ", thesis=True, method=thesis_lqr,
        description="linear quadratic regulator (thesis 7.5)",
    ),
    CatalogueEntry(
        name="lqi", family="LQ", thesis=True, integral=True, anti_windup="back-calculation",
        method=thesis_lqi, description="linear quadratic regulator with integrators (thesis 7.6)",
    ),
    CatalogueEntry(
        name="lqg-i", family="LQG", thesis=True, integral=True, estimator=True,
        anti_windup="back-calculation", method=thesis_lqg_i,
        description="LQI on a steady-state Kalman filter (thesis 7.8)",
    ),
    CatalogueEntry(
        name="hinf", family="H-infinity", anti_windup="observer form", requires=("robust",),
        method=_hinf, description="H-infinity mixed-sensitivity controller of [v, p_r]",
    ),
    CatalogueEntry(
        name="lqi-gs", family="LQ", integral=True, scheduled=True,
        anti_windup="back-calculation", base="lqi", builder=_scheduled,
        description="LQI gain-scheduled along the stroke",
    ),
    CatalogueEntry(
        name="lqg-i-gs", family="LQG", integral=True, estimator=True, scheduled=True,
        anti_windup="back-calculation", base="lqg-i", builder=_scheduled,
        description="LQG-I gain-scheduled along the stroke",
    ),
    CatalogueEntry(
        name="mpc", family="predictive", integral=True, kind=PredictiveController,
        anti_windup="back-calculation", base="lqi", builder=_predictive,
        description="the LQI with the valve limits as constraints",
    ),
    CatalogueEntry(
        name="mpc-kf", family="predictive", integral=True, estimator=True,
        kind=PredictiveController, anti_windup="back-calculation", base="lqg-i",
        builder=_predictive, description="the LQG-I with the valve limits as constraints",
    ),
)  # fmt: skip
CATALOGUE: dict[str, CatalogueEntry] = {item.name: item for item in _ENTRIES}
"""Every controller by name, the thesis' five first."""


def names(
    *,
    thesis: bool | None = None,
    integral: bool | None = None,
    estimator: bool | None = None,
    scheduled: bool | None = None,
    predictive: bool | None = None,
    winds_up: bool | None = None,
) -> tuple[str, ...]:
    """Names of the catalogue's controllers, in its order, that have the given properties.

    Each argument left at None does not filter.
    """
    wanted = {
        "thesis": thesis,
        "integral": integral,
        "estimator": estimator,
        "scheduled": scheduled,
        "predictive": predictive,
        "winds_up": winds_up,
    }
    return tuple(
        item.name
        for item in _ENTRIES
        if all(value is None or getattr(item, key) == value for key, value in wanted.items())
    )


def designed_at_one_point() -> tuple[str, ...]:
    """Names of the controllers with a design method of their own (:func:`design`)."""
    return tuple(item.name for item in _ENTRIES if item.method is not None)


def entry(name: str) -> CatalogueEntry:
    """The catalogue's entry ``name``.

    Raises
    ------
    ParameterError
        If there is none, naming the allowed controllers.
    """
    found = CATALOGUE.get(name)
    if found is None:
        raise ParameterError(f"unknown controller {name!r}: allowed {', '.join(CATALOGUE)}")
    return found


def parse_names(text: str) -> tuple[str, ...]:
    """Controller names from a comma-separated list, or ``all``; in order, without repeats.

    Raises
    ------
    ParameterError
        If the list is empty or names a controller the catalogue does not have.
    """
    if text.strip() == "all":
        return tuple(CATALOGUE)
    listed = [part.strip() for part in text.split(",") if part.strip()]
    if not listed:
        raise ParameterError(
            f"no controller given in {text!r}: allowed a comma-separated list of "
            f"{', '.join(CATALOGUE)}, or all"
        )
    return tuple(dict.fromkeys(entry(name).name for name in listed))


def design(
    name: str,
    model: DesignModel,
    *,
    domain: Domain = "discrete",
    sample_time: float = DEFAULT_SAMPLE_TIME,
) -> ControllerDesign:
    """Design the controller ``name`` on ``model`` (the controllers designed at one point).

    Parameters
    ----------
    name : str
        A catalogue name with a design method of its own: the thesis' five and ``hinf``.
    model : DesignModel
    domain : {"discrete", "continuous"}
        Discrete (for the sampled controller, the default) or continuous as in the thesis
        (H-infinity is always synthesised in continuous time and discretised).
    sample_time : float
        Controller sample time [s].
    """
    found = entry(name)
    if found.method is None:
        designed = ", ".join(item.name for item in _ENTRIES if item.method is not None)
        raise ParameterError(
            f"{name} is not designed at one point: build it with smismo.control.catalogue."
            f"build (designed at one point: {designed})"
        )
    return found.method(model, domain=domain, sample_time=sample_time)


def build(
    name: str,
    system: SystemParameters,
    condition: OperatingCondition,
    *,
    sample_time: float = DEFAULT_SAMPLE_TIME,
    domain: Domain = "discrete",
    anti_windup: bool = False,
    tracking_time: float = DEFAULT_TRACKING_TIME,
) -> Controller:
    """Design and realise controller ``name`` for ``system`` linearised at ``condition``.

    Parameters
    ----------
    name : str
        A catalogue name.
    system : SystemParameters
        Mounted as the controller will run.
    condition : OperatingCondition
    sample_time, domain, anti_windup, tracking_time
        See :class:`BuildRequest`; anti-windup applies only where the entry has it.

    Returns
    -------
    Controller
    """
    request = BuildRequest(
        system=system,
        condition=condition,
        sample_time=sample_time,
        domain=domain,
        anti_windup=anti_windup,
        tracking_time=tracking_time,
    )
    return entry(name).build(request)
