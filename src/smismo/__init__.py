"""smismo: separate meter-in separate meter-out hydraulic actuators, modelled and controlled.

The names below are smismo's public API, by topic; the subpackages that define them are
internal and may move. Each name loads its module when it is first used, so that
``import smismo`` (and the command line's ``--help``) stays quick.

- System and configuration: ``SystemParameters``, ``Cylinder``, ``Valve``, ``Fluid``,
  ``Load``, ``Supply``, ``ModelOptions``, ``OperatingCondition``, ``Configuration``,
  ``load_config``, ``save_config``.
- Operating points and linear models: ``OperatingPoint``, ``find_operating_point``,
  ``operating_point_for``, ``steady_state``, ``Modes``, ``linearise``, ``modes``;
  with a supply line's states, ``SuppliedPoint``, ``find_supplied_point``,
  ``linearise_supplied``.
- Analysis: ``structural_properties``, ``modes_along_stroke``, ``coupling_along_stroke``,
  ``frequency_response``, ``relative_gain_array``, ``step_comparison``, ``loop_margins``.
- Controllers: ``CATALOGUE``, ``build_controller``, ``DesignModel``, ``design_model``,
  ``Controller``, ``ControllerDesign``, ``design``, ``realise``,
  ``MixedSensitivityWeights``, ``design_hinf``, ``predictive_controller``,
  ``build_metered``.
- Scenarios and the real axis: ``PRESETS``, ``Scenario``, ``preset``, ``load_scenario``,
  ``save_scenario``, ``AxisEffects``, ``ValveEffects``, ``Sensors``, ``Timing``,
  ``LoadProfile``, ``ReferenceSegment``.
- Simulation: ``SimulationResult``, ``BatchResult``, ``simulate``, ``simulate_batch``,
  ``MachineAxis``, ``MachineResult``, ``simulate_machine`` (several axes on one supply).
- Studies: ``RunSummary``, ``compare_controllers``, ``design_point``, ``summarise``,
  ``StudyDefinition``, ``run_study``, ``UncertainParameters``, ``default_uncertainty``,
  ``saving_study``.
- Export: ``ControllerDescription``, ``describe``, ``load_description``, ``generate_c``,
  ``write_c``, ``generate_structured_text``, ``write_structured_text``, ``build_fmu``,
  ``write_fmu``, ``load_controller_file``, ``compile_controller``.
- Identification: ``Experiment``, ``FitResult``, ``Record``, ``design_experiment``,
  ``fit_record``, ``read_record``, ``record_from_columns``.
- Errors: ``SmismoError``, ``ParameterError``, ``ConfigError``, ``UnitError``,
  ``UnreachableOperatingPoint``, ``RecordError``.

Examples
--------
>>> import smismo
>>> op = smismo.find_operating_point(smismo.SystemParameters(), velocity=0.03,
...                                  external_force=100e3, rod_pressure=20e5)
>>> smismo.linearise(op).state_labels
['v', 'p_p', 'p_r']
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from smismo._signals import threads_without_interrupts

with threads_without_interrupts():  # numpy's BLAS threads leave Ctrl-C to the main thread
    import numpy  # noqa: F401  (scipy's and numba's: smismo._numerics)

if TYPE_CHECKING:
    from smismo.analysis import (
        coupling_along_stroke,
        frequency_response,
        modes_along_stroke,
        relative_gain_array,
        step_comparison,
        structural_properties,
    )
    from smismo.config import (
        Configuration,
        load_config,
        save_config,
    )
    from smismo.control import (
        Controller,
        ControllerDesign,
        design,
        realise,
    )
    from smismo.control.catalogue import (
        CATALOGUE,
    )
    from smismo.control.hinf import (
        MixedSensitivityWeights,
        design_hinf,
    )
    from smismo.control.margins import (
        loop_margins,
    )
    from smismo.control.model import (
        DesignModel,
        design_model,
    )
    from smismo.control.mpc import (
        predictive_controller,
    )
    from smismo.errors import (
        ConfigError,
        ParameterError,
        SmismoError,
        UnitError,
        UnreachableOperatingPoint,
    )
    from smismo.export import (
        ControllerDescription,
        describe,
        load_description,
    )
    from smismo.export.c_code import (
        generate_c,
        write_c,
    )
    from smismo.export.files import (
        load_controller_file,
    )
    from smismo.export.fmu import (
        build_fmu,
        write_fmu,
    )
    from smismo.export.in_the_loop import (
        compile_controller,
    )
    from smismo.export.structured_text import (
        generate_structured_text,
        write_structured_text,
    )
    from smismo.identify import (
        Experiment,
        FitResult,
        Record,
        RecordError,
        design_experiment,
        fit_record,
        read_record,
        record_from_columns,
    )
    from smismo.linear import (
        Modes,
        linearise,
        modes,
    )
    from smismo.params import (
        Cylinder,
        Fluid,
        Load,
        ModelOptions,
        OperatingCondition,
        Supply,
        SystemParameters,
        Valve,
    )
    from smismo.scenario import (
        PRESETS,
        AxisEffects,
        LoadProfile,
        ReferenceSegment,
        Scenario,
        Sensors,
        Timing,
        ValveEffects,
        load_scenario,
        preset,
        save_scenario,
    )
    from smismo.simulation import (
        BatchResult,
        MachineAxis,
        MachineResult,
        SimulationResult,
        simulate,
        simulate_batch,
        simulate_machine,
    )
    from smismo.study.comparison import (
        RunSummary,
        build_controller,
        compare_controllers,
        design_point,
        summarise,
    )
    from smismo.study.engines import (
        run_study,
    )
    from smismo.study.robustness import (
        StudyDefinition,
    )
    from smismo.study.savings import (
        build_metered,
        saving_study,
    )
    from smismo.study.uncertainty import (
        UncertainParameters,
        default_uncertainty,
    )
    from smismo.supplied import (
        SuppliedPoint,
        find_supplied_point,
        linearise_supplied,
    )
    from smismo.trim import (
        OperatingPoint,
        find_operating_point,
        operating_point_for,
        steady_state,
    )

    __version__: str

_HOMES = {
    "smismo.params": (
        "SystemParameters",
        "Cylinder",
        "Valve",
        "Fluid",
        "Load",
        "Supply",
        "ModelOptions",
        "OperatingCondition",
    ),
    "smismo.config": (
        "Configuration",
        "load_config",
        "save_config",
    ),
    "smismo.trim": (
        "OperatingPoint",
        "find_operating_point",
        "operating_point_for",
        "steady_state",
    ),
    "smismo.linear": (
        "Modes",
        "linearise",
        "modes",
    ),
    "smismo.supplied": (
        "SuppliedPoint",
        "find_supplied_point",
        "linearise_supplied",
    ),
    "smismo.analysis": (
        "structural_properties",
        "modes_along_stroke",
        "coupling_along_stroke",
        "frequency_response",
        "relative_gain_array",
        "step_comparison",
    ),
    "smismo.control.margins": ("loop_margins",),
    "smismo.control.catalogue": ("CATALOGUE",),
    "smismo.study.comparison": (
        "build_controller",
        "RunSummary",
        "compare_controllers",
        "design_point",
        "summarise",
    ),
    "smismo.control.model": (
        "DesignModel",
        "design_model",
    ),
    "smismo.control": (
        "Controller",
        "ControllerDesign",
        "design",
        "realise",
    ),
    "smismo.control.hinf": (
        "MixedSensitivityWeights",
        "design_hinf",
    ),
    "smismo.control.mpc": ("predictive_controller",),
    "smismo.study.savings": (
        "build_metered",
        "saving_study",
    ),
    "smismo.scenario": (
        "PRESETS",
        "Scenario",
        "preset",
        "load_scenario",
        "save_scenario",
        "AxisEffects",
        "ValveEffects",
        "Sensors",
        "Timing",
        "LoadProfile",
        "ReferenceSegment",
    ),
    "smismo.simulation": (
        "SimulationResult",
        "BatchResult",
        "simulate",
        "simulate_batch",
        "MachineAxis",
        "MachineResult",
        "simulate_machine",
    ),
    "smismo.study.robustness": ("StudyDefinition",),
    "smismo.study.engines": ("run_study",),
    "smismo.study.uncertainty": (
        "UncertainParameters",
        "default_uncertainty",
    ),
    "smismo.export": (
        "ControllerDescription",
        "describe",
        "load_description",
    ),
    "smismo.export.c_code": (
        "generate_c",
        "write_c",
    ),
    "smismo.export.structured_text": (
        "generate_structured_text",
        "write_structured_text",
    ),
    "smismo.export.fmu": (
        "build_fmu",
        "write_fmu",
    ),
    "smismo.export.files": ("load_controller_file",),
    "smismo.export.in_the_loop": ("compile_controller",),
    "smismo.identify": (
        "Experiment",
        "FitResult",
        "Record",
        "design_experiment",
        "fit_record",
        "read_record",
        "record_from_columns",
        "RecordError",
    ),
    "smismo.errors": (
        "SmismoError",
        "ParameterError",
        "ConfigError",
        "UnitError",
        "UnreachableOperatingPoint",
    ),
}
"""Where each public name is defined."""
_HOME = {name: module for module, names in _HOMES.items() for name in names}

__all__ = [
    "CATALOGUE",
    "PRESETS",
    "AxisEffects",
    "BatchResult",
    "ConfigError",
    "Configuration",
    "Controller",
    "ControllerDescription",
    "ControllerDesign",
    "Cylinder",
    "DesignModel",
    "Experiment",
    "FitResult",
    "Fluid",
    "Load",
    "LoadProfile",
    "MachineAxis",
    "MachineResult",
    "MixedSensitivityWeights",
    "ModelOptions",
    "Modes",
    "OperatingCondition",
    "OperatingPoint",
    "ParameterError",
    "Record",
    "RecordError",
    "ReferenceSegment",
    "RunSummary",
    "Scenario",
    "Sensors",
    "SimulationResult",
    "SmismoError",
    "StudyDefinition",
    "SuppliedPoint",
    "Supply",
    "SystemParameters",
    "Timing",
    "UncertainParameters",
    "UnitError",
    "UnreachableOperatingPoint",
    "Valve",
    "ValveEffects",
    "__version__",
    "build_controller",
    "build_fmu",
    "build_metered",
    "compare_controllers",
    "compile_controller",
    "coupling_along_stroke",
    "default_uncertainty",
    "describe",
    "design",
    "design_experiment",
    "design_hinf",
    "design_model",
    "design_point",
    "find_operating_point",
    "find_supplied_point",
    "fit_record",
    "frequency_response",
    "generate_c",
    "generate_structured_text",
    "linearise",
    "linearise_supplied",
    "load_config",
    "load_controller_file",
    "load_description",
    "load_scenario",
    "loop_margins",
    "modes",
    "modes_along_stroke",
    "operating_point_for",
    "predictive_controller",
    "preset",
    "read_record",
    "realise",
    "record_from_columns",
    "relative_gain_array",
    "run_study",
    "save_config",
    "save_scenario",
    "saving_study",
    "simulate",
    "simulate_batch",
    "simulate_machine",
    "steady_state",
    "step_comparison",
    "structural_properties",
    "summarise",
    "write_c",
    "write_fmu",
    "write_structured_text",
]


def __getattr__(name: str) -> Any:
    """A public name, from its module (imported at first use), or the version."""
    if name == "__version__":
        value: Any = _version()
    elif name in _HOME:
        value = getattr(importlib.import_module(_HOME[name]), name)
    else:
        raise AttributeError(f"module 'smismo' has no attribute {name!r}")
    globals()[name] = value
    return value


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("smismo")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0+unknown"


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
