"""An FMI 2.0 co-simulation FMU of an exported controller, built from its generated C.

The FMU holds, in ``sources/``, the controller's C (:mod:`smismo.export.c_code`), a
wrapper that implements the FMI 2.0 co-simulation interface on it (the package's template
``templates/smismo_fmu.c``, as it is, with a configuration header generated per
controller) and the standard's headers (FMI 2.0.5, BSD 2-Clause, ``fmi2/LICENSE.txt``);
and in ``binaries/<platform>/`` a binary for this platform compiled at export with the
system's C compiler (:mod:`smismo.export.compiler`).

The variables are the C interface's, with SI units: inputs the measurements ``v`` [m/s],
``p_p``, ``p_r`` [Pa], ``x_p`` [m] when scheduled, and the references ``v_ref`` [m/s],
``p_r_ref`` [Pa]; outputs the valve commands ``x_vp``, ``x_vr`` [1], the commands before
clipping ``x_vp_raw``, ``x_vr_raw`` and the Boolean ``fault``; fixed parameters
``hold_x_vp``, ``hold_x_vr``, the command the bumpless start holds. A master

1. sets the parameters and the first inputs, then initialises: leaving initialisation
   mode computes the bumpless start from them (``smismo_controller_init``), and the
   outputs are the held command;
2. at each communication point ``t_k`` sets the inputs measured at ``t_k`` and calls
   ``fmi2DoStep(t_k, T)`` with ``T`` the controller's sample time (the only step it
   accepts; ``DefaultExperiment/@stepSize``): the step is one call of
   ``smismo_controller_step``, and the outputs then hold the command for ``[t_k, t_k+T)``,
   which the master applies to the plant over that interval (the controller steps before
   the plant, Gauss-Seidel).

The wrapper keeps everything in its instance, allocated through the master's callbacks:
no global state, so that instances are independent.
"""

from __future__ import annotations

import hashlib
import importlib.resources
import os
import platform
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.sax.saxutils import escape, quoteattr

from smismo._atomic import write_bytes_atomic
from smismo.errors import ToolError
from smismo.export._literals import c_literal, c_type, template
from smismo.export.c_code import HEADER, SOURCE, CCode, Precision, generate_c
from smismo.export.compiler import compile_library
from smismo.export.description import ControllerDescription, Signal
from smismo.export.provenance import design_lines

__all__ = ["FMI_HEADERS", "WRAPPER", "FmuVariable", "build_fmu", "fmu_variables", "write_fmu"]

WRAPPER = "smismo_fmu.c"
"""The wrapper's template, in the package's ``export/templates`` and the FMU's sources."""
CONFIGURATION = "smismo_fmu_config.h"
"""The wrapper's configuration header, generated per controller."""
FMI_HEADERS = ("fmi2Functions.h", "fmi2FunctionTypes.h", "fmi2TypesPlatform.h")
"""The standard's headers the wrapper includes (FMI 2.0.5)."""

_UNITS = {  # SI base-unit exponents of each unit used
    "m/s": {"m": 1, "s": -1},
    "Pa": {"kg": 1, "m": -1, "s": -2},
    "m": {"m": 1},
    "1": {},
}
_HOLD = (
    Signal("hold_x_vp", "1", "the piston-side opening the bumpless start holds"),
    Signal("hold_x_vr", "1", "the rod-side opening the bumpless start holds"),
)
_RAW = (
    Signal("x_vp_raw", "1", "the piston-side command before clipping"),
    Signal("x_vr_raw", "1", "the rod-side command before clipping"),
)


@dataclass(frozen=True, slots=True)
class FmuVariable:
    """One variable of the FMU.

    Attributes
    ----------
    signal : Signal
        Name, unit and description.
    reference : int
        Its value reference (within its type).
    causality : {"input", "output", "parameter"}
    kind : {"Real", "Boolean"}
    start : float or None
        Start value (inputs and parameters).
    """

    signal: Signal
    reference: int
    causality: str
    kind: str = "Real"
    start: float | None = None


def fmu_variables(description: ControllerDescription) -> tuple[FmuVariable, ...]:
    """The FMU's variables, in the order of ``modelDescription.xml``.

    Inputs start at the controller's operating point and the held command at its
    operating command, so that an FMU initialised without setting them is at rest there.
    """
    law = description.controller
    starts = [*law.measurement_offset]
    if description.scheduled:
        starts.append(float(law.positions[len(law.positions) // 2]))
    starts += [*law.reference_offset]
    variables = [
        FmuVariable(signal, index, "input", start=float(start))
        for index, (signal, start) in enumerate(zip(description.inputs, starts, strict=True))
    ]
    count = len(variables)
    outputs = (*description.commands, *_RAW)
    variables += [FmuVariable(s, count + i, "output") for i, s in enumerate(outputs)]
    count += len(outputs)
    variables += [
        FmuVariable(signal, count + i, "parameter", start=float(law.command_offset[i]))
        for i, signal in enumerate(_HOLD)
    ]
    fault = Signal("fault", "", "true after an implausible input, until initialised again")
    variables.append(FmuVariable(fault, 0, "output", kind="Boolean"))
    return tuple(variables)


def model_identifier(description: ControllerDescription) -> str:
    """``smismo_<name>`` (a C identifier: the binary's file name)."""
    return "smismo_" + "".join(ch if ch.isalnum() else "_" for ch in description.controller.name)


def _guid(code: CCode, wrapper: str) -> str:
    digest = hashlib.sha256((code.header + code.source + wrapper).encode()).hexdigest()
    return f"{{{digest[:8]}-{digest[8:12]}-{digest[12:16]}-{digest[16:20]}-{digest[20:32]}}}"


def _platform() -> str:
    """The FMI 2.0 binaries folder of this machine (``linux64``, ``darwin64``, ``win64``)."""
    system = {"Linux": "linux", "Darwin": "darwin", "Windows": "win"}.get(platform.system())
    if system is None:
        raise ToolError(f"an FMU binary cannot be built on {platform.system()}")
    bits = "64" if platform.architecture()[0] == "64bit" else "32"
    return system + bits


def _extension() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def model_description(description: ControllerDescription, guid: str) -> str:
    """``modelDescription.xml`` of the FMU."""
    law = description.controller
    identifier = model_identifier(description)
    variables = fmu_variables(description)
    lines = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        "<!--",
        *(f"  {escape(line).replace('--', '- -')}" for line in design_lines(description)),
        "-->",
        '<fmiModelDescription fmiVersion="2.0"',
        f"  modelName={quoteattr(f'smismo {law.label} controller')}",
        f"  guid={quoteattr(guid)}",
        f"  description={quoteattr(_summary(description))}",
        '  generationTool="smismo"',
        '  variableNamingConvention="flat"',
        '  numberOfEventIndicators="0">',
        f'  <CoSimulation modelIdentifier="{identifier}"',
        '    needsExecutionTool="false" canHandleVariableCommunicationStepSize="false"',
        '    canInterpolateInputs="false" maxOutputDerivativeOrder="0"',
        '    canRunAsynchronuously="false" canBeInstantiatedOnlyOncePerProcess="false"',
        '    canNotUseMemoryManagementFunctions="false" canGetAndSetFMUstate="false"',
        '    canSerializeFMUstate="false" providesDirectionalDerivative="false">',
        "    <SourceFiles>",
        f'      <File name="{SOURCE}"/>',
        f'      <File name="{WRAPPER}"/>',
        "    </SourceFiles>",
        "  </CoSimulation>",
        "  <UnitDefinitions>",
    ]
    for unit, exponents in _UNITS.items():
        base = " ".join(f'{name}="{power}"' for name, power in exponents.items())
        lines.append(f'    <Unit name="{unit}"><BaseUnit {base}/></Unit>'.replace(" />", "/>"))
    lines += [
        "  </UnitDefinitions>",
        "  <LogCategories>",
        '    <Category name="logStatusError" description="calls that fail, and why"/>',
        '    <Category name="logFault" description="an implausible input: the safe output"/>',
        "  </LogCategories>",
        f'  <DefaultExperiment startTime="0.0" stepSize="{law.sample_time!r}"/>',
        "  <ModelVariables>",
    ]
    for index, variable in enumerate(variables, start=1):
        signal = variable.signal
        variability = {"input": "continuous", "output": "discrete", "parameter": "fixed"}
        text = f"{signal.description} [{signal.unit or '-'}]"
        attributes = [
            f"name={quoteattr(signal.name)}",
            f'valueReference="{variable.reference}"',
            f"description={quoteattr(text)}",
            f'causality="{variable.causality}"',
            f'variability="{variability[variable.causality]}"',
        ]
        if variable.causality == "output":
            attributes.append('initial="calculated"')
        elif variable.causality == "parameter":
            attributes.append('initial="exact"')
        if variable.kind == "Real":
            start = "" if variable.start is None else f' start="{variable.start!r}"'
            element = f'<Real unit="{signal.unit}"{start}/>'
        else:
            element = "<Boolean/>"
        lines.append(f"    <!-- {index} --><ScalarVariable {' '.join(attributes)}>")
        lines.append(f"      {element}")
        lines.append("    </ScalarVariable>")
    outputs = [i for i, v in enumerate(variables, start=1) if v.causality == "output"]
    lines += [
        "  </ModelVariables>",
        "  <ModelStructure>",
        "    <Outputs>",
        *(f'      <Unknown index="{i}" dependencies=""/>' for i in outputs),
        "    </Outputs>",
        "    <InitialUnknowns>",
        *(f'      <Unknown index="{i}"/>' for i in outputs),
        "    </InitialUnknowns>",
        "  </ModelStructure>",
        "</fmiModelDescription>",
    ]
    return "\n".join(lines) + "\n"


def _summary(description: ControllerDescription) -> str:
    law = description.controller
    return (
        f"The {law.label} controller of a SMISMO cylinder, sample time "
        f"{1e3 * law.sample_time:g} ms: set the inputs measured at t, then doStep(t, "
        f"{law.sample_time!r}); the outputs are the valve commands for [t, t + step)."
    )


def fmu_configuration(
    description: ControllerDescription, guid: str, precision: Precision = "double"
) -> str:
    """The configuration header of the wrapper template: what is this controller's own."""
    variables = fmu_variables(description)
    reals = [v for v in variables if v.kind == "Real"]
    ny = len(description.measurements)
    real = c_type(precision)
    safe = ", ".join(c_literal(value, "double") for value in description.safe_command)
    starts = ", ".join(c_literal(0.0 if v.start is None else v.start, "double") for v in reals)
    names = ", ".join(f'"{v.signal.name}"' for v in reals)
    first_output = next(v.reference for v in reals if v.causality == "output")
    first_hold = next(v.reference for v in reals if v.causality == "parameter")
    ni = ny + 2
    return f"""\
/*
 * The FMI 2.0 wrapper's configuration for smismo's {description.controller.label} controller.
 * Generated by smismo; see modelDescription.xml for the variables and their units.
 */
#ifndef SMISMO_FMU_CONFIG_H
#define SMISMO_FMU_CONFIG_H

#define GUID "{guid}"
#define N_REAL {len(reals)}
#define N_INPUT {ni}          /* value references 0 .. N_INPUT - 1: y, then r */
#define FIRST_OUTPUT {first_output}     /* x_vp, x_vr, x_vp_raw, x_vr_raw */
#define FIRST_HOLD {first_hold}       /* hold_x_vp, hold_x_vr */
#define SAMPLE_TIME {description.controller.sample_time!r}

typedef {real} controller_real;
#define REAL_MAX {"DBL_MAX" if precision == "double" else "FLT_MAX"}

static const fmi2Real START[N_REAL] = {{{starts}}};
static const char *const NAMES[N_REAL] = {{{names}}};
static const fmi2Real SAFE[2] = {{{safe}}};

#endif
"""


def _headers() -> dict[str, str]:
    folder = importlib.resources.files("smismo.export") / "fmi2"
    return {name: (folder / name).read_text(encoding="utf-8") for name in FMI_HEADERS}


def fmi_license() -> str:
    """The FMI standard's licence of its headers (BSD 2-Clause)."""
    return (importlib.resources.files("smismo.export") / "fmi2" / "LICENSE.txt").read_text()


def build_fmu(description: ControllerDescription, precision: Precision = "double") -> bytes:
    """The FMU as the bytes of its zip archive, its binary compiled for this machine.

    Raises
    ------
    ToolError
        If there is no C compiler, it fails, or this platform has no FMI binary folder.
    """
    code = generate_c(description, precision)
    wrapper = template(WRAPPER)
    guid = _guid(code, fmu_configuration(description, "", precision) + wrapper)
    sources = {
        HEADER: code.header,
        SOURCE: code.source,
        CONFIGURATION: fmu_configuration(description, guid, precision),
        WRAPPER: wrapper,
        **_headers(),
    }
    identifier = model_identifier(description)
    binary = f"binaries/{_platform()}/{identifier}{_extension()}"
    with tempfile.TemporaryDirectory(prefix="smismo-fmu-") as folder:
        library = compile_library(sources, Path(folder) / f"{identifier}{_extension()}")
        compiled = library.read_bytes()
    files = {
        "modelDescription.xml": model_description(description, guid),
        **{f"sources/{name}": text for name, text in sources.items()},
        "documentation/licenses/fmi2-headers.txt": fmi_license(),
    }
    buffer = _zip(files, {binary: compiled})
    return buffer


def _zip(texts: dict[str, str], binaries: dict[str, bytes]) -> bytes:
    """A deterministic zip: fixed dates, sorted names, deflated."""
    with tempfile.SpooledTemporaryFile() as spool:
        with zipfile.ZipFile(spool, "w", compression=zipfile.ZIP_DEFLATED) as archive:
            contents = {**{k: v.encode("utf-8") for k, v in texts.items()}, **binaries}
            for name in sorted(contents):
                info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
                info.compress_type = zipfile.ZIP_DEFLATED
                info.external_attr = 0o644 << 16
                archive.writestr(info, contents[name])
        spool.seek(0)
        return spool.read()


def write_fmu(
    description: ControllerDescription,
    path: str | os.PathLike[str],
    precision: Precision = "double",
) -> Path:
    """Build the FMU and write it to ``path`` (atomically: all of it or nothing).

    ``path`` is the FMU's file, or an existing folder to write ``<model identifier>.fmu``
    into (as :func:`~smismo.export.c_code.write_c` writes into a folder).
    """
    target = Path(path)
    if target.is_dir():
        target = target / f"{model_identifier(description)}.fmu"
    return write_bytes_atomic(target, build_fmu(description, precision))
