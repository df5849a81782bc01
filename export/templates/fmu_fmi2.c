/* fmu_fmi2.c -- generic FMI 2.0 Co-Simulation glue over a sampled model.
 * Same step rule and sample semantics as fmu_fmi3.c. FMI 2 has no UInt32:
 * UInt32 variables are Integer here (the status word fits in 31 bits).
 * Memory comes from the master's allocateMemory/freeMemory, as FMI 2 asks.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"
#include "fmu_model.h"

typedef enum { ST_INSTANTIATED, ST_INITIALIZATION, ST_STEP, ST_TERMINATED } fmu_state;

typedef struct {
  fmu_model m;
  fmu_state state;
  double start_time;
  unsigned long long samples;
  int logging;
  fmi2CallbackFunctions cb;
  char name[128];
} instance;

typedef struct {
  fmu_model m;
  fmu_state state;
  double start_time;
  unsigned long long samples;
} snapshot;

static void say(instance *inst, fmi2Status status, const char *category, const char *message) {
  if (inst == NULL || inst->cb.logger == NULL) return;
  if (status == fmi2OK && !inst->logging) return;
  /* the logger formats with printf rules: pass the text as an argument */
  inst->cb.logger(inst->cb.componentEnvironment, inst->name, status, category, "%s", message);
}

static double now(const instance *inst) {
  return inst->start_time + (double) inst->samples * FMU_SAMPLE_TIME;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
  instance *inst = (instance *) c;
  (void) nCategories; (void) categories;
  if (inst == NULL) return fmi2Error;
  inst->logging = loggingOn ? 1 : 0;
  return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
  instance *inst;
  (void) fmuResourceLocation; (void) visible;
  if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
    return NULL;
  }
  if (fmuType != fmi2CoSimulation || fmuGUID == NULL || strcmp(fmuGUID, FMU_INSTANTIATION_TOKEN) != 0) {
    if (functions->logger) functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                                             "logStatusError", "%s",
                                             "Co-Simulation only, and the GUID must match this binary");
    return NULL;
  }
  inst = (instance *) functions->allocateMemory(1, sizeof *inst);
  if (inst == NULL) return NULL;
  memset(inst, 0, sizeof *inst);
  inst->cb = *functions;
  inst->logging = loggingOn ? 1 : 0;
  snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : "");
  fmu_model_defaults(&inst->m);
  inst->state = ST_INSTANTIATED;
  return inst;
}

void fmi2FreeInstance(fmi2Component c) {
  instance *inst = (instance *) c;
  if (inst != NULL) inst->cb.freeMemory(inst);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined, fmi2Real tolerance,
                               fmi2Real startTime, fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
  instance *inst = (instance *) c;
  (void) toleranceDefined; (void) tolerance; (void) stopTimeDefined; (void) stopTime;
  if (inst == NULL || inst->state != ST_INSTANTIATED) return fmi2Error;
  inst->start_time = startTime;
  return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
  instance *inst = (instance *) c;
  if (inst == NULL || inst->state != ST_INSTANTIATED) return fmi2Error;
  inst->samples = 0;
  inst->state = ST_INITIALIZATION;
  return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
  instance *inst = (instance *) c;
  char msg[256] = "", text[320];
  if (inst == NULL || inst->state != ST_INITIALIZATION) return fmi2Error;
  if (fmu_model_start(&inst->m, msg, sizeof msg) != 0) {
    snprintf(text, sizeof text, "initialization refused: %s", msg);
    say(inst, fmi2Error, "logStatusError", text);
    return fmi2Error;
  }
  inst->m.outputs_stale = 1;
  inst->state = ST_STEP;
  return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
  instance *inst = (instance *) c;
  if (inst == NULL) return fmi2Error;
  inst->state = ST_TERMINATED;
  return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
  instance *inst = (instance *) c;
  if (inst == NULL) return fmi2Error;
  fmu_model_defaults(&inst->m);
  inst->samples = 0;
  inst->start_time = 0;
  inst->state = ST_INSTANTIATED;
  return fmi2OK;
}

static const fmu_variable *lookup(instance *inst, fmi2ValueReference vr, int kind) {
  int ok = vr > 0 && vr < FMU_N_VARIABLES;
  if (ok) {
    int k = fmu_variables[vr].kind;
    ok = kind == FMU_INT32 ? (k == FMU_INT32 || k == FMU_UINT32) : k == kind;
  }
  if (!ok) {
    char text[96];
    snprintf(text, sizeof text, "value reference %u is not a variable of this type", (unsigned) vr);
    say(inst, fmi2Error, "logStatusError", text);
    return NULL;
  }
  return &fmu_variables[vr];
}

static int refresh(instance *inst) {
  char msg[256] = "";
  if (inst->m.outputs_stale && inst->state == ST_STEP) {
    if (fmu_model_outputs(&inst->m, msg, sizeof msg) != 0) {
      say(inst, fmi2Error, "logStatusError", msg);
      return 1;
    }
    inst->m.outputs_stale = 0;
  }
  return 0;
}

static int settable(instance *inst, const fmu_variable *v) {
  int ok;
  if (v->causality == FMU_INPUT) {
    ok = inst->state != ST_TERMINATED;
  } else if (v->causality == FMU_PARAMETER) {
    ok = inst->state == ST_INSTANTIATED || inst->state == ST_INITIALIZATION
        || (inst->state == ST_STEP && v->variability == FMU_TUNABLE);
  } else {
    ok = 0;
  }
  if (!ok) say(inst, fmi2Error, "logStatusError", "variable cannot be set now");
  return !ok;
}

static void mark(instance *inst, const fmu_variable *v) {
  if (v->causality == FMU_PARAMETER && v->variability == FMU_TUNABLE) inst->m.params_changed = 1;
  if (v->causality == FMU_INPUT) inst->m.outputs_stale = 1;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Real value[]) {
  instance *inst = (instance *) c;
  size_t k;
  if (inst == NULL || refresh(inst)) return fmi2Error;
  for (k = 0; k < nvr; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_FLOAT64);
    if (v == NULL) return fmi2Error;
    value[k] = inst->m.r[v->index];
  }
  return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2Real value[]) {
  instance *inst = (instance *) c;
  size_t k;
  if (inst == NULL) return fmi2Error;
  for (k = 0; k < nvr; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_FLOAT64);
    if (v == NULL || settable(inst, v)) return fmi2Error;
    inst->m.r[v->index] = value[k];
    mark(inst, v);
  }
  return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Integer value[]) {
  instance *inst = (instance *) c;
  size_t k;
  if (inst == NULL || refresh(inst)) return fmi2Error;
  for (k = 0; k < nvr; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_INT32);
    if (v == NULL) return fmi2Error;
    value[k] = v->kind == FMU_UINT32 ? (fmi2Integer) inst->m.u[v->index] : inst->m.i[v->index];
  }
  return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
  instance *inst = (instance *) c;
  size_t k;
  if (inst == NULL) return fmi2Error;
  for (k = 0; k < nvr; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_INT32);
    if (v == NULL || settable(inst, v)) return fmi2Error;
    if (v->kind == FMU_UINT32) inst->m.u[v->index] = (uint32_t) value[k];
    else inst->m.i[v->index] = value[k];
    mark(inst, v);
  }
  return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2Boolean value[]) {
  instance *inst = (instance *) c;
  size_t k;
  if (inst == NULL || refresh(inst)) return fmi2Error;
  for (k = 0; k < nvr; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_BOOLEAN);
    if (v == NULL) return fmi2Error;
    value[k] = inst->m.b[v->index] ? fmi2True : fmi2False;
  }
  return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
  instance *inst = (instance *) c;
  size_t k;
  if (inst == NULL) return fmi2Error;
  for (k = 0; k < nvr; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_BOOLEAN);
    if (v == NULL || settable(inst, v)) return fmi2Error;
    inst->m.b[v->index] = value[k] ? 1 : 0;
    mark(inst, v);
  }
  return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, fmi2String value[]) {
  (void) c; (void) vr; (void) value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr, const fmi2String value[]) {
  (void) c; (void) vr; (void) value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint, fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
  instance *inst = (instance *) c;
  long long n, k;
  char msg[256] = "", text[400];
  (void) noSetFMUStatePriorToCurrentPoint;
  if (inst == NULL) return fmi2Error;
  if (inst->state != ST_STEP) {
    say(inst, fmi2Error, "logStatusError", "fmi2DoStep before initialization");
    return fmi2Error;
  }
  n = (long long) floor(communicationStepSize / FMU_SAMPLE_TIME + 0.5);
  if (!(n >= 1) || fabs(communicationStepSize - (double) n * FMU_SAMPLE_TIME) > 1e-9 * FMU_SAMPLE_TIME) {
    snprintf(text, sizeof text, "communication step %.17g s refused: it must be a whole multiple "
             "of the sample time %.17g s", communicationStepSize, FMU_SAMPLE_TIME);
    say(inst, fmi2Error, "logStatusError", text);
    return fmi2Error;
  }
  if (fabs(currentCommunicationPoint - now(inst)) > 1e-6 * FMU_SAMPLE_TIME) {
    snprintf(text, sizeof text, "communication point %.17g s is not this instance's time %.17g s",
             currentCommunicationPoint, now(inst));
    say(inst, fmi2Error, "logStatusError", text);
    return fmi2Error;
  }
  for (k = 0; k < n; ++k) {
    if (fmu_model_sample(&inst->m, (uint32_t) k, msg, sizeof msg) != 0) {
      say(inst, fmi2Error, "logStatusError", msg);
      return fmi2Error;
    }
    inst->samples += 1;
  }
  inst->m.outputs_stale = 1;
  return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c) { (void) c; return fmi2Error; }

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
  (void) c; (void) s; (void) value; return fmi2Discard;
}
fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
  instance *inst = (instance *) c;
  if (inst == NULL || s != fmi2LastSuccessfulTime || value == NULL) return fmi2Discard;
  *value = now(inst);
  return fmi2OK;
}
fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
  (void) c; (void) s; (void) value; return fmi2Discard;
}
fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
  instance *inst = (instance *) c;
  if (inst == NULL || s != fmi2Terminated || value == NULL) return fmi2Discard;
  *value = fmi2False;
  return fmi2OK;
}
fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
  (void) c; (void) s; (void) value; return fmi2Discard;
}

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                       const fmi2Integer order[], const fmi2Real value[]) {
  (void) c; (void) vr; (void) order; (void) value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}
fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                                        const fmi2Integer order[], fmi2Real value[]) {
  (void) c; (void) vr; (void) order; (void) value;
  return nvr == 0 ? fmi2OK : fmi2Error;
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
  instance *inst = (instance *) c;
  snapshot *s;
  if (inst == NULL || FMUstate == NULL) return fmi2Error;
  s = *FMUstate != NULL ? (snapshot *) *FMUstate : (snapshot *) inst->cb.allocateMemory(1, sizeof *s);
  if (s == NULL) return fmi2Error;
  s->m = inst->m;
  s->state = inst->state;
  s->start_time = inst->start_time;
  s->samples = inst->samples;
  *FMUstate = s;
  return fmi2OK;
}
fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
  instance *inst = (instance *) c;
  const snapshot *s = (const snapshot *) FMUstate;
  if (inst == NULL || s == NULL) return fmi2Error;
  inst->m = s->m;
  inst->state = s->state;
  inst->start_time = s->start_time;
  inst->samples = s->samples;
  return fmi2OK;
}
fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
  instance *inst = (instance *) c;
  if (inst == NULL || FMUstate == NULL) return fmi2Error;
  if (*FMUstate != NULL) inst->cb.freeMemory(*FMUstate);
  *FMUstate = NULL;
  return fmi2OK;
}
fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
  (void) c; (void) FMUstate;
  if (size == NULL) return fmi2Error;
  *size = sizeof(snapshot);
  return fmi2OK;
}
fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate, fmi2Byte serializedState[],
                                 size_t size) {
  (void) c;
  if (FMUstate == NULL || size != sizeof(snapshot)) return fmi2Error;
  memcpy(serializedState, FMUstate, sizeof(snapshot));
  return fmi2OK;
}
fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[], size_t size,
                                   fmi2FMUstate *FMUstate) {
  instance *inst = (instance *) c;
  snapshot *s;
  if (inst == NULL || FMUstate == NULL || size != sizeof(snapshot)) return fmi2Error;
  s = (snapshot *) inst->cb.allocateMemory(1, sizeof *s);
  if (s == NULL) return fmi2Error;
  memcpy(s, serializedState, sizeof *s);
  *FMUstate = s;
  return fmi2OK;
}
fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[], fmi2Real dvUnknown[]) {
  (void) c; (void) vUnknown_ref; (void) nUnknown; (void) vKnown_ref; (void) nKnown; (void) dvKnown;
  (void) dvUnknown;
  return fmi2Error;
}
