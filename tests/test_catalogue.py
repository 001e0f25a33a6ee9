"""The controller catalogue: every entry says what its controller is, and builds it."""

from __future__ import annotations

import pytest

from smismo.control import PredictiveController, Realisation, catalogue
from smismo.control.catalogue import CATALOGUE, build, design, entry, names, parse_names
from smismo.control.model import design_model
from smismo.errors import ParameterError
from smismo.params import OperatingCondition, SystemParameters
from smismo.trim import operating_point_for

SYSTEM = SystemParameters()


@pytest.mark.parametrize("name", list(CATALOGUE))
def test_each_entry_describes_the_controller_it_builds(name: str) -> None:
    item = entry(name)
    for requirement in item.requires:
        pytest.importorskip({"robust": "slycot", "mpc": "osqp"}[requirement])
    controller = build(name, SYSTEM, OperatingCondition(), anti_windup=True)
    assert controller.name == name
    assert isinstance(controller, item.kind)
    assert isinstance(controller, PredictiveController) == item.predictive
    assert controller.design.winds_up == item.winds_up  # anti-windup has one truth
    assert controller.anti_windup == item.winds_up  # applied only where it applies
    assert controller.design.has_integrator == item.integral
    assert controller.estimates == item.estimator
    assert (isinstance(controller, Realisation) and controller.scheduled) == item.scheduled
    assert (item.base is not None) == (item.scheduled or item.predictive)
    if item.base is not None:
        assert entry(item.base).thesis and entry(item.base).integral == item.integral


def test_names_filter_by_property() -> None:
    assert names(thesis=True) == ("fsf", "fsf-i", "lqr", "lqi", "lqg-i")
    assert names(thesis=True, integral=True) == ("fsf-i", "lqi", "lqg-i")
    assert names(scheduled=True) == ("lqi-gs", "lqg-i-gs")
    assert names(predictive=True) == ("mpc", "mpc-kf")
    assert set(names(winds_up=False)) == {"fsf", "lqr"}
    assert names() == tuple(CATALOGUE)


def test_parse_names() -> None:
    assert parse_names("lqi, lqg-i,lqi") == ("lqi", "lqg-i")
    assert parse_names("all") == tuple(CATALOGUE)
    with pytest.raises(ParameterError, match="unknown controller 'pid': allowed fsf, "):
        parse_names("lqi,pid")
    with pytest.raises(ParameterError, match="no controller given in ' , '"):
        parse_names(" , ")


def test_design_by_name_is_for_controllers_designed_at_one_point() -> None:
    model = design_model(operating_point_for(SYSTEM, OperatingCondition()))
    assert design("lqi", model).name == "lqi"
    with pytest.raises(ParameterError, match="lqi-gs is not designed at one point"):
        design("lqi-gs", model)
    with pytest.raises(ParameterError, match="unknown controller"):
        catalogue.entry("pid")


@pytest.mark.parametrize("name", ["fsf-i", "lqg-i", "hinf"])
def test_a_remembered_design_is_the_design_made_again_and_a_copy(name: str) -> None:
    if name == "hinf":
        pytest.importorskip("slycot")
    method = CATALOGUE[name].method
    assert method is not None
    model = design_model(operating_point_for(SystemParameters(), OperatingCondition(velocity=0.02)))
    first = method(model, domain="discrete", sample_time=1e-3)
    again = method(model, domain="discrete", sample_time=1e-3)
    made = method.__wrapped__(model, domain="discrete", sample_time=1e-3)  # type: ignore[attr-defined]
    for found in (again, first):
        for field in ("state_gain", "integral_gain", "prefilter", "observer_gain"):
            value, reference = getattr(found, field), getattr(made, field)
            assert (value is None) == (reference is None)
            if value is not None:
                assert value.tobytes() == reference.tobytes()  # bit for bit
    assert again is not first
    if again.state_gain is not None and made.state_gain is not None:
        again.state_gain[0, 0] += 1.0  # a caller's change stays its own
        kept = method(model, domain="discrete", sample_time=1e-3).state_gain
        assert kept is not None
        assert kept.tobytes() == made.state_gain.tobytes()
    other = method(model, domain="discrete", sample_time=2e-3)
    assert other.sample_time == 2e-3  # another sample time is another design
