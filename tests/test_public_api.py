"""smismo's public API: the names ``import smismo`` gives, pinned; examples use only them."""

from __future__ import annotations

import ast
import inspect
import io
import pydoc
from pathlib import Path

import pytest

import smismo

PUBLIC = (
    "CATALOGUE", "PRESETS", "AxisEffects", "BatchResult", "ConfigError", "Configuration",
    "Controller", "ControllerDescription", "ControllerDesign", "Cylinder", "DesignModel",
    "Experiment", "FitResult", "Fluid", "Load", "LoadProfile", "MachineAxis",
    "MachineResult", "MixedSensitivityWeights",
    "ModelOptions", "Modes", "OperatingCondition", "OperatingPoint", "ParameterError",
    "Record", "RecordError", "ReferenceSegment", "RunSummary", "Scenario", "Sensors",
    "SimulationResult", "SmismoError", "SuppliedPoint", "StudyDefinition", "Supply",
    "SystemParameters",
    "Timing", "UncertainParameters", "UnitError", "UnreachableOperatingPoint", "Valve",
    "ValveEffects", "__version__", "build_controller", "build_fmu", "build_metered",
    "compare_controllers", "compile_controller", "coupling_along_stroke",
    "default_uncertainty", "describe", "design", "design_experiment", "design_hinf",
    "design_model", "design_point", "find_operating_point", "find_supplied_point",
    "fit_record", "frequency_response", "generate_c", "generate_structured_text",
    "linearise", "linearise_supplied",
    "load_config", "load_controller_file", "load_description", "load_scenario",
    "loop_margins", "modes", "modes_along_stroke", "operating_point_for",
    "predictive_controller", "preset", "read_record", "realise", "record_from_columns",
    "relative_gain_array", "run_study", "save_config", "save_scenario", "saving_study",
    "simulate", "simulate_batch", "simulate_machine", "step_comparison", "steady_state",
    "structural_properties", "summarise", "write_c", "write_fmu", "write_structured_text",
)  # fmt: skip
"""The public names, listed here on purpose: adding or removing one is a decision."""
ROOT = Path(__file__).parents[1]
PACKAGE = ROOT / "src" / "smismo" / "__init__.py"


def test_the_public_names_are_pinned() -> None:
    assert sorted(smismo.__all__) == sorted(PUBLIC)
    assert set(PUBLIC) <= set(dir(smismo))


@pytest.mark.parametrize("name", [n for n in PUBLIC if n != "__version__"])
def test_every_public_name_is_smismo_s_own_and_documented(name: str) -> None:
    value = getattr(smismo, name)
    if inspect.isclass(value) or inspect.isfunction(value):
        assert value.__module__.startswith("smismo."), value.__module__
        assert inspect.getdoc(value), f"{name} has no docstring"


def test_the_type_checker_sees_the_names_the_package_loads() -> None:
    """The ``TYPE_CHECKING`` imports and the lazy table name the same modules and names."""
    tree = ast.parse(PACKAGE.read_text(encoding="utf-8"))
    checked = next(
        node
        for node in tree.body
        if isinstance(node, ast.If) and ast.unparse(node.test) == ("TYPE_CHECKING")
    )
    imported = {
        (node.module, alias.name)
        for node in checked.body
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }
    homes = {(module, name) for module, names in smismo._HOMES.items() for name in names}
    assert imported == homes


def test_an_unknown_name_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no attribute 'simulator'"):
        _ = smismo.simulator


def test_help_shows_the_api_by_topic() -> None:
    out = io.StringIO()
    pydoc.Helper(output=out).help(smismo)
    text = out.getvalue()
    for topic in ("Controllers:", "Simulation:", "Export:", "Identification:"):
        assert topic in text
    for function in ("build_controller(name", "simulate(system", "write_fmu(description"):
        assert f"    {function}" in text, function  # listed among the package's functions


EXAMPLES = sorted((ROOT / "examples").glob("*.py"))


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_every_example_imports_smismo_alone(path: Path) -> None:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    imported = [
        node.module if isinstance(node, ast.ImportFrom) else alias.name
        for node in ast.walk(tree)
        if isinstance(node, ast.Import | ast.ImportFrom)
        for alias in node.names
    ]
    ours = [name for name in imported if name and name.split(".")[0] == "smismo"]
    assert ours == ["smismo"], ours
