"""An FMI 2.0 co-simulation FMU of an exported controller, built from its generated C.

The FMU holds the controller's C (:mod:`smismo.export.c_code`), a wrapper that implements
the FMI 2.0 co-simulation interface on it, the standard's headers (FMI 2.0.5, BSD 2-Clause,
``fmi2/LICENSE.txt``) in ``sources/``, and a binary for this platform compiled at export
with the system's C compiler (:mod:`smismo.export.compiler`) in ``binaries/<platform>/``.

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
from smismo.export.c_code import HEADER, SOURCE, CCode, Precision, generate_c, literal
from smismo.export.compiler import compile_library
from smismo.export.description import ControllerDescription, Signal
from smismo.export.provenance import design_lines

__all__ = ["FMI_HEADERS", "WRAPPER", "FmuVariable", "build_fmu", "fmu_variables", "write_fmu"]

WRAPPER = "smismo_fmu.c"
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


def wrapper_source(
    description: ControllerDescription, guid: str, precision: Precision = "double"
) -> str:
    """The C of the FMI 2.0 co-simulation interface on the controller."""
    variables = fmu_variables(description)
    reals = [v for v in variables if v.kind == "Real"]
    ny = len(description.measurements)
    real = "double" if precision == "double" else "float"
    safe = ", ".join(literal(value, "double") for value in description.safe_command)
    starts = ", ".join(literal(0.0 if v.start is None else v.start, "double") for v in reals)
    names = ", ".join(f'"{v.signal.name}"' for v in reals)
    first_output = next(v.reference for v in reals if v.causality == "output")
    first_hold = next(v.reference for v in reals if v.causality == "parameter")
    ni = ny + 2
    return f"""\
/*
 * The FMI 2.0 co-simulation interface of smismo's {description.controller.label} controller.
 * Generated by smismo; see modelDescription.xml for the variables and their units.
 */
#include <float.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "{HEADER}"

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

enum mode {{ INSTANTIATED, INITIALISING, STEPPING, TERMINATED, BROKEN }};

typedef struct instance {{
    smismo_controller controller;
    fmi2Real real[N_REAL];
    fmi2Boolean fault;
    fmi2Real time;
    enum mode mode;
    fmi2Boolean logging;
    const fmi2CallbackFunctions *functions;
    char name[64];
}} instance;

static void say(instance *m, fmi2Status status, const char *category, const char *message)
{{
    if (m->logging || status != fmi2OK) {{
        m->functions->logger(m->functions->componentEnvironment, m->name, status, category,
                             "%s", message);
    }}
}}

static fmi2Status refuse(instance *m, const char *message)
{{
    say(m, fmi2Error, "logStatusError", message);
    return fmi2Error;
}}

/* A value for the controller's arithmetic (in single precision, beyond float's range
 * clamped to its largest: still out of the plausible range, without undefined behaviour). */
static controller_real narrow(fmi2Real value)
{{
    if (value > REAL_MAX) return (controller_real)REAL_MAX;
    if (value < -REAL_MAX) return (controller_real)-REAL_MAX;
    return (controller_real)value;
}}

static void gather(const instance *m, controller_real y[SMISMO_NY], controller_real r[SMISMO_NR])
{{
    int i;
    for (i = 0; i < SMISMO_NY; ++i) y[i] = narrow(m->real[i]);
    for (i = 0; i < SMISMO_NR; ++i) r[i] = narrow(m->real[SMISMO_NY + i]);
}}

static void publish(instance *m, const controller_real u[SMISMO_NU],
                    const controller_real raw[SMISMO_NU])
{{
    int j;
    for (j = 0; j < SMISMO_NU; ++j) {{
        m->real[FIRST_OUTPUT + j] = (fmi2Real)u[j];
        m->real[FIRST_OUTPUT + 2 + j] = (fmi2Real)raw[j];
    }}
    if (m->controller.fault && !m->fault) {{
        say(m, fmi2Warning, "logFault", "an input is not finite or out of its plausible "
            "range: the valves are commanded to the safe output until initialised again");
    }}
    m->fault = m->controller.fault ? fmi2True : fmi2False;
}}

const char *fmi2GetTypesPlatform(void) {{ return fmi2TypesPlatform; }}

const char *fmi2GetVersion(void) {{ return fmi2Version; }}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{{
    (void)nCategories;
    (void)categories;
    ((instance *)c)->logging = loggingOn;
    return fmi2OK;
}}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{{
    instance *m;
    int i;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->logger == NULL ||
        functions->freeMemory == NULL) {{
        return NULL;
    }}
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, GUID) != 0) {{
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError", "%s", "not this FMU's GUID, or not co-simulation");
        return NULL;
    }}
    m = (instance *)functions->allocateMemory(1, sizeof(instance));
    if (m == NULL) return NULL;
    m->functions = functions;
    m->logging = loggingOn;
    strncpy(m->name, instanceName == NULL ? "smismo" : instanceName, sizeof(m->name) - 1);
    m->name[sizeof(m->name) - 1] = '\\0';
    for (i = 0; i < N_REAL; ++i) m->real[i] = START[i];
    m->fault = fmi2False;
    m->time = 0.0;
    m->mode = INSTANTIATED;
    return m;
}}

void fmi2FreeInstance(fmi2Component c)
{{
    instance *m = (instance *)c;
    if (m != NULL) m->functions->freeMemory(m);
}}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{{
    instance *m = (instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (m->mode != INSTANTIATED) return refuse(m, "fmi2SetupExperiment after initialisation");
    m->time = startTime;
    return fmi2OK;
}}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{{
    instance *m = (instance *)c;
    if (m->mode != INSTANTIATED) return refuse(m, "fmi2EnterInitializationMode twice");
    m->mode = INITIALISING;
    return fmi2OK;
}}

/* The bumpless start from the inputs and parameters as they are now: the outputs are the
 * held command, or the safe output if the controller refuses the start. */
static void initialise(instance *m)
{{
    controller_real y[SMISMO_NY], r[SMISMO_NR], hold[SMISMO_NU], u[SMISMO_NU];
    int j;
    gather(m, y, r);
    for (j = 0; j < SMISMO_NU; ++j) hold[j] = narrow(m->real[FIRST_HOLD + j]);
    smismo_controller_init(&m->controller, y, r, hold);
    for (j = 0; j < SMISMO_NU; ++j) u[j] = m->controller.fault ? (controller_real)SAFE[j] : hold[j];
    publish(m, u, u);
}}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{{
    instance *m = (instance *)c;
    if (m->mode != INITIALISING) return refuse(m, "fmi2ExitInitializationMode outside it");
    initialise(m);
    m->mode = STEPPING;
    return fmi2OK;
}}

fmi2Status fmi2Terminate(fmi2Component c)
{{
    instance *m = (instance *)c;
    if (m->mode != STEPPING) return refuse(m, "fmi2Terminate before initialisation");
    m->mode = TERMINATED;
    return fmi2OK;
}}

fmi2Status fmi2Reset(fmi2Component c)
{{
    instance *m = (instance *)c;
    int i;
    for (i = 0; i < N_REAL; ++i) m->real[i] = START[i];
    m->fault = fmi2False;
    m->time = 0.0;
    m->mode = INSTANTIATED;
    return fmi2OK;
}}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{{
    instance *m = (instance *)c;
    size_t i;
    if (m->mode == INITIALISING) initialise(m); /* the initial unknowns, as they are now */
    for (i = 0; i < nvr; ++i) {{
        if (vr[i] >= N_REAL) return refuse(m, "fmi2GetReal: no such Real value reference");
        value[i] = m->real[vr[i]];
    }}
    return fmi2OK;
}}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{{
    instance *m = (instance *)c;
    char message[128];
    size_t i;
    if (m->mode == TERMINATED) return refuse(m, "fmi2SetReal after fmi2Terminate");
    for (i = 0; i < nvr; ++i) {{
        if (vr[i] >= N_REAL) return refuse(m, "fmi2SetReal: no such Real value reference");
        if (vr[i] >= FIRST_OUTPUT && vr[i] < FIRST_HOLD) {{
            snprintf(message, sizeof(message), "fmi2SetReal: %s is an output", NAMES[vr[i]]);
            return refuse(m, message);
        }}
        if (vr[i] >= FIRST_HOLD && m->mode != INSTANTIATED && m->mode != INITIALISING) {{
            snprintf(message, sizeof(message),
                     "fmi2SetReal: %s is a fixed parameter, set before initialisation",
                     NAMES[vr[i]]);
            return refuse(m, message);
        }}
    }}
    for (i = 0; i < nvr; ++i) m->real[vr[i]] = value[i];
    return fmi2OK;
}}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no Integer variables");
}}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no Integer variables");
}}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{{
    instance *m = (instance *)c;
    size_t i;
    if (m->mode == INITIALISING) initialise(m);
    for (i = 0; i < nvr; ++i) {{
        if (vr[i] != 0) return refuse(m, "fmi2GetBoolean: no such Boolean value reference");
        value[i] = m->fault;
    }}
    return fmi2OK;
}}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "fmi2SetBoolean: fault is an output");
}}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no String variables");
}}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no String variables");
}}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{{
    (void)FMUstate;
    return refuse((instance *)c, "canGetAndSetFMUstate is false");
}}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{{
    (void)FMUstate;
    return refuse((instance *)c, "canGetAndSetFMUstate is false");
}}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{{
    (void)FMUstate;
    return refuse((instance *)c, "canGetAndSetFMUstate is false");
}}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{{
    (void)FMUstate;
    (void)size;
    return refuse((instance *)c, "canSerializeFMUstate is false");
}}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return refuse((instance *)c, "canSerializeFMUstate is false");
}}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return refuse((instance *)c, "canSerializeFMUstate is false");
}}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return refuse((instance *)c, "providesDirectionalDerivative is false");
}}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{{
    (void)vr;
    (void)order;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "canInterpolateInputs is false");
}}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{{
    (void)vr;
    (void)order;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "maxOutputDerivativeOrder is 0");
}}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{{
    instance *m = (instance *)c;
    controller_real y[SMISMO_NY], r[SMISMO_NR], u[SMISMO_NU];
    char message[160];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m->mode != STEPPING) return refuse(m, "fmi2DoStep before initialisation or after it ended");
    if (!(communicationStepSize >= SAMPLE_TIME * (1.0 - 1e-9) &&
          communicationStepSize <= SAMPLE_TIME * (1.0 + 1e-9))) {{
        snprintf(message, sizeof(message),
                 "fmi2DoStep: the step must be the controller's sample time %.17g s, not %.17g s",
                 SAMPLE_TIME, communicationStepSize);
        return refuse(m, message);
    }}
    if (!(currentCommunicationPoint - m->time <= 1e-6 * SAMPLE_TIME &&
          m->time - currentCommunicationPoint <= 1e-6 * SAMPLE_TIME)) {{
        snprintf(message, sizeof(message),
                 "fmi2DoStep: the step starts at %.17g s, but the last one ended at %.17g s",
                 currentCommunicationPoint, m->time);
        return refuse(m, message);
    }}
    gather(m, y, r);
    smismo_controller_step(&m->controller, y, r, u);
    publish(m, u, m->controller.u_raw);
    m->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}}

fmi2Status fmi2CancelStep(fmi2Component c)
{{
    return refuse((instance *)c, "fmi2CancelStep: the step is never asynchronous");
}}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{{
    (void)s;
    (void)value;
    return refuse((instance *)c, "fmi2GetStatus: the step is never asynchronous");
}}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{{
    instance *m = (instance *)c;
    if (s != fmi2LastSuccessfulTime) return refuse(m, "fmi2GetRealStatus: not available");
    *value = m->time;
    return fmi2OK;
}}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{{
    (void)s;
    (void)value;
    return refuse((instance *)c, "fmi2GetIntegerStatus: not available");
}}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{{
    instance *m = (instance *)c;
    if (s != fmi2Terminated) return refuse(m, "fmi2GetBooleanStatus: not available");
    *value = fmi2False;
    return fmi2OK;
}}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{{
    (void)s;
    (void)value;
    return refuse((instance *)c, "fmi2GetStringStatus: not available");
}}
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
    guid = _guid(code, wrapper_source(description, "", precision))
    wrapper = wrapper_source(description, guid, precision)
    sources = {HEADER: code.header, SOURCE: code.source, WRAPPER: wrapper, **_headers()}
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
