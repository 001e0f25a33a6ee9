/*
 * The FMI 2.0 co-simulation interface of a controller smismo exported.
 *
 * A template: smismo writes it into the FMU as it is. What is the controller's own (its
 * GUID, the number and start values of its variables, its sample time, its precision)
 * comes from the configuration header smismo generates beside it.
 */
#include <float.h>
#include <stddef.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "smismo_controller.h"
#include "smismo_fmu_config.h"

enum mode { INSTANTIATED, INITIALISING, STEPPING, TERMINATED, BROKEN };

typedef struct instance {
    smismo_controller controller;
    fmi2Real real[N_REAL];
    fmi2Boolean fault;
    fmi2Real time;
    enum mode mode;
    fmi2Boolean logging;
    const fmi2CallbackFunctions *functions;
    char name[64];
} instance;

static void say(instance *m, fmi2Status status, const char *category, const char *message)
{
    if (m->logging || status != fmi2OK) {
        m->functions->logger(m->functions->componentEnvironment, m->name, status, category,
                             "%s", message);
    }
}

static fmi2Status refuse(instance *m, const char *message)
{
    say(m, fmi2Error, "logStatusError", message);
    return fmi2Error;
}

/* A value for the controller's arithmetic (in single precision, beyond float's range
 * clamped to its largest: still out of the plausible range, without undefined behaviour). */
static controller_real narrow(fmi2Real value)
{
    if (value > REAL_MAX) return (controller_real)REAL_MAX;
    if (value < -REAL_MAX) return (controller_real)-REAL_MAX;
    return (controller_real)value;
}

static void gather(const instance *m, controller_real y[SMISMO_NY], controller_real r[SMISMO_NR])
{
    int i;
    for (i = 0; i < SMISMO_NY; ++i) y[i] = narrow(m->real[i]);
    for (i = 0; i < SMISMO_NR; ++i) r[i] = narrow(m->real[SMISMO_NY + i]);
}

static void publish(instance *m, const controller_real u[SMISMO_NU],
                    const controller_real raw[SMISMO_NU])
{
    int j;
    for (j = 0; j < SMISMO_NU; ++j) {
        m->real[FIRST_OUTPUT + j] = (fmi2Real)u[j];
        m->real[FIRST_OUTPUT + 2 + j] = (fmi2Real)raw[j];
    }
    if (m->controller.fault && !m->fault) {
        say(m, fmi2Warning, "logFault", "an input is not finite or out of its plausible "
            "range: the valves are commanded to the safe output until initialised again");
    }
    m->fault = m->controller.fault ? fmi2True : fmi2False;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    (void)nCategories;
    (void)categories;
    ((instance *)c)->logging = loggingOn;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    instance *m;
    int i;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->logger == NULL ||
        functions->freeMemory == NULL) {
        return NULL;
    }
    if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, GUID) != 0) {
        functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                          "logStatusError", "%s", "not this FMU's GUID, or not co-simulation");
        return NULL;
    }
    m = (instance *)functions->allocateMemory(1, sizeof(instance));
    if (m == NULL) return NULL;
    m->functions = functions;
    m->logging = loggingOn;
    strncpy(m->name, instanceName == NULL ? "smismo" : instanceName, sizeof(m->name) - 1);
    m->name[sizeof(m->name) - 1] = '\0';
    for (i = 0; i < N_REAL; ++i) m->real[i] = START[i];
    m->fault = fmi2False;
    m->time = 0.0;
    m->mode = INSTANTIATED;
    return m;
}

void fmi2FreeInstance(fmi2Component c)
{
    instance *m = (instance *)c;
    if (m != NULL) m->functions->freeMemory(m);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    instance *m = (instance *)c;
    (void)toleranceDefined;
    (void)tolerance;
    (void)stopTimeDefined;
    (void)stopTime;
    if (m->mode != INSTANTIATED) return refuse(m, "fmi2SetupExperiment after initialisation");
    m->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    instance *m = (instance *)c;
    if (m->mode != INSTANTIATED) return refuse(m, "fmi2EnterInitializationMode twice");
    m->mode = INITIALISING;
    return fmi2OK;
}

/* The bumpless start from the inputs and parameters as they are now: the outputs are the
 * held command, or the safe output if the controller refuses the start. */
static void initialise(instance *m)
{
    controller_real y[SMISMO_NY], r[SMISMO_NR], hold[SMISMO_NU], u[SMISMO_NU];
    int j;
    gather(m, y, r);
    for (j = 0; j < SMISMO_NU; ++j) hold[j] = narrow(m->real[FIRST_HOLD + j]);
    smismo_controller_init(&m->controller, y, r, hold);
    for (j = 0; j < SMISMO_NU; ++j) u[j] = m->controller.fault ? (controller_real)SAFE[j] : hold[j];
    publish(m, u, u);
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    instance *m = (instance *)c;
    if (m->mode != INITIALISING) return refuse(m, "fmi2ExitInitializationMode outside it");
    initialise(m);
    m->mode = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    instance *m = (instance *)c;
    if (m->mode != STEPPING) return refuse(m, "fmi2Terminate before initialisation");
    m->mode = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    instance *m = (instance *)c;
    int i;
    for (i = 0; i < N_REAL; ++i) m->real[i] = START[i];
    m->fault = fmi2False;
    m->time = 0.0;
    m->mode = INSTANTIATED;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    instance *m = (instance *)c;
    size_t i;
    if (m->mode == INITIALISING) initialise(m); /* the initial unknowns, as they are now */
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= N_REAL) return refuse(m, "fmi2GetReal: no such Real value reference");
        value[i] = m->real[vr[i]];
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    instance *m = (instance *)c;
    char message[128];
    size_t i;
    if (m->mode == TERMINATED) return refuse(m, "fmi2SetReal after fmi2Terminate");
    for (i = 0; i < nvr; ++i) {
        if (vr[i] >= N_REAL) return refuse(m, "fmi2SetReal: no such Real value reference");
        if (vr[i] >= FIRST_OUTPUT && vr[i] < FIRST_HOLD) {
            snprintf(message, sizeof(message), "fmi2SetReal: %s is an output", NAMES[vr[i]]);
            return refuse(m, message);
        }
        if (vr[i] >= FIRST_HOLD && m->mode != INSTANTIATED && m->mode != INITIALISING) {
            snprintf(message, sizeof(message),
                     "fmi2SetReal: %s is a fixed parameter, set before initialisation",
                     NAMES[vr[i]]);
            return refuse(m, message);
        }
    }
    for (i = 0; i < nvr; ++i) m->real[vr[i]] = value[i];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no Integer variables");
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no Integer variables");
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    instance *m = (instance *)c;
    size_t i;
    if (m->mode == INITIALISING) initialise(m);
    for (i = 0; i < nvr; ++i) {
        if (vr[i] != 0) return refuse(m, "fmi2GetBoolean: no such Boolean value reference");
        value[i] = m->fault;
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "fmi2SetBoolean: fault is an output");
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no String variables");
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    (void)vr;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "the FMU has no String variables");
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return refuse((instance *)c, "canGetAndSetFMUstate is false");
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    (void)FMUstate;
    return refuse((instance *)c, "canGetAndSetFMUstate is false");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    (void)FMUstate;
    return refuse((instance *)c, "canGetAndSetFMUstate is false");
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    (void)FMUstate;
    (void)size;
    return refuse((instance *)c, "canSerializeFMUstate is false");
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size)
{
    (void)FMUstate;
    (void)serializedState;
    (void)size;
    return refuse((instance *)c, "canSerializeFMUstate is false");
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate)
{
    (void)serializedState;
    (void)size;
    (void)FMUstate;
    return refuse((instance *)c, "canSerializeFMUstate is false");
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    (void)vUnknown_ref;
    (void)nUnknown;
    (void)vKnown_ref;
    (void)nKnown;
    (void)dvKnown;
    (void)dvUnknown;
    return refuse((instance *)c, "providesDirectionalDerivative is false");
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[])
{
    (void)vr;
    (void)order;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "canInterpolateInputs is false");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[], fmi2Real value[])
{
    (void)vr;
    (void)order;
    (void)value;
    return nvr == 0 ? fmi2OK : refuse((instance *)c, "maxOutputDerivativeOrder is 0");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    instance *m = (instance *)c;
    controller_real y[SMISMO_NY], r[SMISMO_NR], u[SMISMO_NU];
    char message[160];
    (void)noSetFMUStatePriorToCurrentPoint;
    if (m->mode != STEPPING) return refuse(m, "fmi2DoStep before initialisation or after it ended");
    if (!(communicationStepSize >= SAMPLE_TIME * (1.0 - 1e-9) &&
          communicationStepSize <= SAMPLE_TIME * (1.0 + 1e-9))) {
        snprintf(message, sizeof(message),
                 "fmi2DoStep: the step must be the controller's sample time %.17g s, not %.17g s",
                 SAMPLE_TIME, communicationStepSize);
        return refuse(m, message);
    }
    if (!(currentCommunicationPoint - m->time <= 1e-6 * SAMPLE_TIME &&
          m->time - currentCommunicationPoint <= 1e-6 * SAMPLE_TIME)) {
        snprintf(message, sizeof(message),
                 "fmi2DoStep: the step starts at %.17g s, but the last one ended at %.17g s",
                 currentCommunicationPoint, m->time);
        return refuse(m, message);
    }
    gather(m, y, r);
    smismo_controller_step(&m->controller, y, r, u);
    publish(m, u, m->controller.u_raw);
    m->time = currentCommunicationPoint + communicationStepSize;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    return refuse((instance *)c, "fmi2CancelStep: the step is never asynchronous");
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return refuse((instance *)c, "fmi2GetStatus: the step is never asynchronous");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    instance *m = (instance *)c;
    if (s != fmi2LastSuccessfulTime) return refuse(m, "fmi2GetRealStatus: not available");
    *value = m->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    (void)s;
    (void)value;
    return refuse((instance *)c, "fmi2GetIntegerStatus: not available");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    instance *m = (instance *)c;
    if (s != fmi2Terminated) return refuse(m, "fmi2GetBooleanStatus: not available");
    *value = fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    (void)s;
    (void)value;
    return refuse((instance *)c, "fmi2GetStringStatus: not available");
}
