/* fmu_fmi3.c -- generic FMI 3.0 Co-Simulation glue over a sampled model.
 *
 * The communication step must be a whole number n >= 1 of samples
 * (FMU_SAMPLE_TIME, to 1e-9 of a sample); doStep then runs n samples with the
 * inputs held (zero-order hold, what a PLC task sees between two samples).
 * Any other step is refused with fmi3Error before anything changes.
 *
 * Semantics of a sample (controller): doStep(t_k, h) reads the inputs set
 * for t_k, computes the sample and its outputs; the outputs read after
 * doStep are the command for [t_k+h, ...) in a Jacobi master, or, in a
 * Gauss-Seidel master that steps the controller first, for [t_k, t_k+h).
 *
 * Plain C99 + libc (malloc, vsnprintf): host-side glue, never PLC code.
 * Headers: fmpy/c-code (FMI 3.0, 2-Clause BSD, Modelica Association).
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi3Functions.h"
#include "fmu_model.h"

typedef enum { ST_INSTANTIATED, ST_INITIALIZATION, ST_STEP, ST_TERMINATED } fmu_state;

typedef struct {
  fmu_model m;
  fmu_state state;
  double start_time;
  unsigned long long samples;
  int logging;
  fmi3InstanceEnvironment env;
  fmi3LogMessageCallback log;
  char name[128];
} instance;

/* what fmi3GetFMUState keeps */
typedef struct {
  fmu_model m;
  fmu_state state;
  double start_time;
  unsigned long long samples;
} snapshot;

static void say(instance *inst, fmi3Status status, const char *category, const char *format, ...) {
  char text[512];
  va_list args;
  if (inst == NULL || inst->log == NULL) return;
  if (status == fmi3OK && !inst->logging) return;
  va_start(args, format);
  vsnprintf(text, sizeof text, format, args);
  va_end(args);
  inst->log(inst->env, status, category, text);
}

static double now(const instance *inst) {
  return inst->start_time + (double) inst->samples * FMU_SAMPLE_TIME;
}

/* ------------------------------------------------------------ lifecycle */

const char *fmi3GetVersion(void) { return fmi3Version; }

fmi3Status fmi3SetDebugLogging(fmi3Instance instance_, fmi3Boolean loggingOn, size_t nCategories,
                               const fmi3String categories[]) {
  instance *inst = (instance *) instance_;
  (void) nCategories; (void) categories;
  if (inst == NULL) return fmi3Error;
  inst->logging = loggingOn ? 1 : 0;
  return fmi3OK;
}

fmi3Instance fmi3InstantiateModelExchange(fmi3String instanceName, fmi3String instantiationToken,
                                          fmi3String resourcePath, fmi3Boolean visible,
                                          fmi3Boolean loggingOn,
                                          fmi3InstanceEnvironment instanceEnvironment,
                                          fmi3LogMessageCallback logMessage) {
  (void) instanceName; (void) instantiationToken; (void) resourcePath; (void) visible;
  (void) loggingOn;
  if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                             "this FMU supports Co-Simulation only");
  return NULL;
}

fmi3Instance fmi3InstantiateScheduledExecution(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3ClockUpdateCallback clockUpdate,
    fmi3LockPreemptionCallback lockPreemption, fmi3UnlockPreemptionCallback unlockPreemption) {
  (void) instanceName; (void) instantiationToken; (void) resourcePath; (void) visible;
  (void) loggingOn; (void) clockUpdate; (void) lockPreemption; (void) unlockPreemption;
  if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                             "this FMU supports Co-Simulation only");
  return NULL;
}

fmi3Instance fmi3InstantiateCoSimulation(
    fmi3String instanceName, fmi3String instantiationToken, fmi3String resourcePath,
    fmi3Boolean visible, fmi3Boolean loggingOn, fmi3Boolean eventModeUsed,
    fmi3Boolean earlyReturnAllowed, const fmi3ValueReference requiredIntermediateVariables[],
    size_t nRequiredIntermediateVariables, fmi3InstanceEnvironment instanceEnvironment,
    fmi3LogMessageCallback logMessage, fmi3IntermediateUpdateCallback intermediateUpdate) {
  instance *inst;
  (void) resourcePath; (void) visible; (void) earlyReturnAllowed;
  (void) requiredIntermediateVariables; (void) nRequiredIntermediateVariables;
  (void) intermediateUpdate;
  if (instantiationToken == NULL || strcmp(instantiationToken, FMU_INSTANTIATION_TOKEN) != 0) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "instantiationToken does not match this binary");
    return NULL;
  }
  if (eventModeUsed) {
    if (logMessage) logMessage(instanceEnvironment, fmi3Error, "logStatusError",
                               "this FMU has no event mode (hasEventMode=false)");
    return NULL;
  }
  inst = (instance *) calloc(1, sizeof *inst);
  if (inst == NULL) return NULL;
  inst->env = instanceEnvironment;
  inst->log = logMessage;
  inst->logging = loggingOn ? 1 : 0;
  snprintf(inst->name, sizeof inst->name, "%s", instanceName ? instanceName : "");
  fmu_model_defaults(&inst->m);
  inst->state = ST_INSTANTIATED;
  return inst;
}

void fmi3FreeInstance(fmi3Instance instance_) { free(instance_); }

fmi3Status fmi3EnterInitializationMode(fmi3Instance instance_, fmi3Boolean toleranceDefined,
                                       fmi3Float64 tolerance, fmi3Float64 startTime,
                                       fmi3Boolean stopTimeDefined, fmi3Float64 stopTime) {
  instance *inst = (instance *) instance_;
  (void) toleranceDefined; (void) tolerance; (void) stopTimeDefined; (void) stopTime;
  if (inst == NULL || inst->state != ST_INSTANTIATED) return fmi3Error;
  inst->start_time = startTime;
  inst->samples = 0;
  inst->state = ST_INITIALIZATION;
  return fmi3OK;
}

fmi3Status fmi3ExitInitializationMode(fmi3Instance instance_) {
  instance *inst = (instance *) instance_;
  char msg[256] = "";
  if (inst == NULL || inst->state != ST_INITIALIZATION) return fmi3Error;
  if (fmu_model_start(&inst->m, msg, sizeof msg) != 0) {
    say(inst, fmi3Error, "logStatusError", "initialization refused: %s", msg);
    return fmi3Error;
  }
  inst->m.outputs_stale = 1;
  inst->state = ST_STEP;
  return fmi3OK;
}

fmi3Status fmi3EnterEventMode(fmi3Instance instance_) {
  say((instance *) instance_, fmi3Error, "logStatusError", "no event mode");
  return fmi3Error;
}

fmi3Status fmi3Terminate(fmi3Instance instance_) {
  instance *inst = (instance *) instance_;
  if (inst == NULL) return fmi3Error;
  inst->state = ST_TERMINATED;
  return fmi3OK;
}

fmi3Status fmi3Reset(fmi3Instance instance_) {
  instance *inst = (instance *) instance_;
  if (inst == NULL) return fmi3Error;
  fmu_model_defaults(&inst->m);
  inst->samples = 0;
  inst->start_time = 0;
  inst->state = ST_INSTANTIATED;
  return fmi3OK;
}

/* ------------------------------------------------------------ get / set */

static const fmu_variable *lookup(instance *inst, fmi3ValueReference vr, int kind) {
  if (vr >= FMU_N_VARIABLES || fmu_variables[vr].kind != kind
      || (vr == 0 && kind != FMU_FLOAT64)) {
    say(inst, fmi3Error, "logStatusError", "value reference %u is not a variable of this type",
        (unsigned) vr);
    return NULL;
  }
  return &fmu_variables[vr];
}

static int refresh(instance *inst) {
  char msg[256] = "";
  if (inst->m.outputs_stale && inst->state == ST_STEP) {
    if (fmu_model_outputs(&inst->m, msg, sizeof msg) != 0) {
      say(inst, fmi3Error, "logStatusError", "outputs: %s", msg);
      return 1;
    }
    inst->m.outputs_stale = 0;
  }
  return 0;
}

/* 0 if the variable may be set now, else logs and returns 1 */
static int settable(instance *inst, fmi3ValueReference vr, const fmu_variable *v) {
  int ok;
  if (v->causality == FMU_INPUT) {
    ok = inst->state != ST_TERMINATED;
  } else if (v->causality == FMU_PARAMETER) {
    ok = inst->state == ST_INSTANTIATED || inst->state == ST_INITIALIZATION
        || (inst->state == ST_STEP && v->variability == FMU_TUNABLE);
  } else {
    ok = 0;
  }
  if (!ok) say(inst, fmi3Error, "logStatusError", "variable %u cannot be set now", (unsigned) vr);
  return !ok;
}

static void mark(instance *inst, const fmu_variable *v) {
  if (v->causality == FMU_PARAMETER && v->variability == FMU_TUNABLE) inst->m.params_changed = 1;
  if (v->causality == FMU_INPUT) inst->m.outputs_stale = 1;
}

#define CHECK_COUNT()                                                                   \
  if (inst == NULL) return fmi3Error;                                                   \
  if (nValues != nValueReferences) {                                                    \
    say(inst, fmi3Error, "logStatusError", "arrays are not supported (nValues != nVr)"); \
    return fmi3Error;                                                                   \
  }

fmi3Status fmi3GetFloat64(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                          fmi3Float64 values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  if (refresh(inst)) return fmi3Error;
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_FLOAT64);
    if (v == NULL) return fmi3Error;
    values[k] = vr[k] == 0 ? now(inst) : inst->m.r[v->index];
  }
  return fmi3OK;
}

fmi3Status fmi3SetFloat64(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                          const fmi3Float64 values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_FLOAT64);
    if (v == NULL || vr[k] == 0 || settable(inst, vr[k], v)) return fmi3Error;
    inst->m.r[v->index] = values[k];
    mark(inst, v);
  }
  return fmi3OK;
}

fmi3Status fmi3GetInt32(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                        fmi3Int32 values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  if (refresh(inst)) return fmi3Error;
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_INT32);
    if (v == NULL) return fmi3Error;
    values[k] = inst->m.i[v->index];
  }
  return fmi3OK;
}

fmi3Status fmi3SetInt32(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                        const fmi3Int32 values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_INT32);
    if (v == NULL || settable(inst, vr[k], v)) return fmi3Error;
    inst->m.i[v->index] = values[k];
    mark(inst, v);
  }
  return fmi3OK;
}

fmi3Status fmi3GetUInt32(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                         fmi3UInt32 values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  if (refresh(inst)) return fmi3Error;
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_UINT32);
    if (v == NULL) return fmi3Error;
    values[k] = inst->m.u[v->index];
  }
  return fmi3OK;
}

fmi3Status fmi3SetUInt32(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                         const fmi3UInt32 values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_UINT32);
    if (v == NULL || settable(inst, vr[k], v)) return fmi3Error;
    inst->m.u[v->index] = values[k];
    mark(inst, v);
  }
  return fmi3OK;
}

fmi3Status fmi3GetBoolean(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                          fmi3Boolean values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  if (refresh(inst)) return fmi3Error;
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_BOOLEAN);
    if (v == NULL) return fmi3Error;
    values[k] = inst->m.b[v->index] ? fmi3True : fmi3False;
  }
  return fmi3OK;
}

fmi3Status fmi3SetBoolean(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                          const fmi3Boolean values[], size_t nValues) {
  instance *inst = (instance *) instance_;
  size_t k;
  CHECK_COUNT();
  for (k = 0; k < nValueReferences; ++k) {
    const fmu_variable *v = lookup(inst, vr[k], FMU_BOOLEAN);
    if (v == NULL || settable(inst, vr[k], v)) return fmi3Error;
    inst->m.b[v->index] = values[k] ? 1 : 0;
    mark(inst, v);
  }
  return fmi3OK;
}

/* Types this FMU has no variables of: only the empty call succeeds. */
#define NO_VARIABLES(NAME, TYPE, CONST)                                                      \
  fmi3Status NAME(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences, \
                  CONST TYPE values[], size_t nValues) {                                     \
    (void) vr; (void) values; (void) nValues;                                                \
    if (nValueReferences == 0) return fmi3OK;                                                \
    say((instance *) instance_, fmi3Error, "logStatusError", #NAME ": no such variables");    \
    return fmi3Error;                                                                        \
  }
NO_VARIABLES(fmi3GetFloat32, fmi3Float32, )
NO_VARIABLES(fmi3GetInt8, fmi3Int8, )
NO_VARIABLES(fmi3GetUInt8, fmi3UInt8, )
NO_VARIABLES(fmi3GetInt16, fmi3Int16, )
NO_VARIABLES(fmi3GetUInt16, fmi3UInt16, )
NO_VARIABLES(fmi3GetInt64, fmi3Int64, )
NO_VARIABLES(fmi3GetUInt64, fmi3UInt64, )
NO_VARIABLES(fmi3GetString, fmi3String, )
NO_VARIABLES(fmi3SetFloat32, fmi3Float32, const)
NO_VARIABLES(fmi3SetInt8, fmi3Int8, const)
NO_VARIABLES(fmi3SetUInt8, fmi3UInt8, const)
NO_VARIABLES(fmi3SetInt16, fmi3Int16, const)
NO_VARIABLES(fmi3SetUInt16, fmi3UInt16, const)
NO_VARIABLES(fmi3SetInt64, fmi3Int64, const)
NO_VARIABLES(fmi3SetUInt64, fmi3UInt64, const)
NO_VARIABLES(fmi3SetString, fmi3String, const)

fmi3Status fmi3GetBinary(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                         size_t valueSizes[], fmi3Binary values[], size_t nValues) {
  (void) instance_; (void) vr; (void) valueSizes; (void) values; (void) nValues;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetBinary(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                         const size_t valueSizes[], const fmi3Binary values[], size_t nValues) {
  (void) instance_; (void) vr; (void) valueSizes; (void) values; (void) nValues;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3GetClock(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                        fmi3Clock values[]) {
  (void) instance_; (void) vr; (void) values;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}
fmi3Status fmi3SetClock(fmi3Instance instance_, const fmi3ValueReference vr[], size_t nValueReferences,
                        const fmi3Clock values[]) {
  (void) instance_; (void) vr; (void) values;
  return nValueReferences == 0 ? fmi3OK : fmi3Error;
}

/* ------------------------------------------------------------ stepping */

fmi3Status fmi3EnterStepMode(fmi3Instance instance_) {
  instance *inst = (instance *) instance_;
  return inst != NULL && inst->state == ST_STEP ? fmi3OK : fmi3Error;
}

fmi3Status fmi3DoStep(fmi3Instance instance_, fmi3Float64 currentCommunicationPoint,
                      fmi3Float64 communicationStepSize, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                      fmi3Boolean *eventHandlingNeeded, fmi3Boolean *terminateSimulation,
                      fmi3Boolean *earlyReturn, fmi3Float64 *lastSuccessfulTime) {
  instance *inst = (instance *) instance_;
  double samples_f;
  long long n, k;
  char msg[256] = "";
  (void) noSetFMUStatePriorToCurrentPoint;
  if (inst == NULL) return fmi3Error;
  if (eventHandlingNeeded) *eventHandlingNeeded = fmi3False;
  if (terminateSimulation) *terminateSimulation = fmi3False;
  if (earlyReturn) *earlyReturn = fmi3False;
  if (lastSuccessfulTime) *lastSuccessfulTime = now(inst);
  if (inst->state != ST_STEP) {
    say(inst, fmi3Error, "logStatusError", "fmi3DoStep outside Step Mode");
    return fmi3Error;
  }
  samples_f = communicationStepSize / FMU_SAMPLE_TIME;
  n = (long long) floor(samples_f + 0.5);
  if (!(n >= 1) || fabs(communicationStepSize - (double) n * FMU_SAMPLE_TIME) > 1e-9 * FMU_SAMPLE_TIME) {
    say(inst, fmi3Error, "logStatusError",
        "communication step %.17g s refused: it must be a whole multiple of the sample time %.17g s",
        communicationStepSize, FMU_SAMPLE_TIME);
    return fmi3Error;
  }
  if (fabs(currentCommunicationPoint - now(inst)) > 1e-6 * FMU_SAMPLE_TIME) {
    say(inst, fmi3Error, "logStatusError",
        "communication point %.17g s is not this instance's time %.17g s",
        currentCommunicationPoint, now(inst));
    return fmi3Error;
  }
  for (k = 0; k < n; ++k) {
    if (fmu_model_sample(&inst->m, (uint32_t) k, msg, sizeof msg) != 0) {
      say(inst, fmi3Error, "logStatusError", "sample %llu failed: %s", inst->samples, msg);
      return fmi3Error;
    }
    inst->samples += 1;
  }
  inst->m.outputs_stale = 1;
  if (lastSuccessfulTime) *lastSuccessfulTime = now(inst);
  return fmi3OK;
}

fmi3Status fmi3GetOutputDerivatives(fmi3Instance instance_, const fmi3ValueReference vr[],
                                    size_t nValueReferences, const fmi3Int32 orders[],
                                    fmi3Float64 values[], size_t nValues) {
  (void) vr; (void) orders; (void) values; (void) nValues;
  if (nValueReferences == 0) return fmi3OK;
  say((instance *) instance_, fmi3Error, "logStatusError", "no output derivatives (maxOutputDerivativeOrder=0)");
  return fmi3Error;
}

/* ------------------------------------------------------------ FMU state */

fmi3Status fmi3GetFMUState(fmi3Instance instance_, fmi3FMUState *FMUState) {
  instance *inst = (instance *) instance_;
  snapshot *s;
  if (inst == NULL || FMUState == NULL) return fmi3Error;
  s = *FMUState != NULL ? (snapshot *) *FMUState : (snapshot *) malloc(sizeof *s);
  if (s == NULL) return fmi3Error;
  s->m = inst->m;
  s->state = inst->state;
  s->start_time = inst->start_time;
  s->samples = inst->samples;
  *FMUState = s;
  return fmi3OK;
}

fmi3Status fmi3SetFMUState(fmi3Instance instance_, fmi3FMUState FMUState) {
  instance *inst = (instance *) instance_;
  const snapshot *s = (const snapshot *) FMUState;
  if (inst == NULL || s == NULL) return fmi3Error;
  inst->m = s->m;
  inst->state = s->state;
  inst->start_time = s->start_time;
  inst->samples = s->samples;
  return fmi3OK;
}

fmi3Status fmi3FreeFMUState(fmi3Instance instance_, fmi3FMUState *FMUState) {
  (void) instance_;
  if (FMUState == NULL) return fmi3Error;
  free(*FMUState);
  *FMUState = NULL;
  return fmi3OK;
}

fmi3Status fmi3SerializedFMUStateSize(fmi3Instance instance_, fmi3FMUState FMUState, size_t *size) {
  (void) instance_; (void) FMUState;
  if (size == NULL) return fmi3Error;
  *size = sizeof(snapshot);
  return fmi3OK;
}

fmi3Status fmi3SerializeFMUState(fmi3Instance instance_, fmi3FMUState FMUState,
                                 fmi3Byte serializedState[], size_t size) {
  (void) instance_;
  if (FMUState == NULL || size != sizeof(snapshot)) return fmi3Error;
  memcpy(serializedState, FMUState, sizeof(snapshot));
  return fmi3OK;
}

fmi3Status fmi3DeserializeFMUState(fmi3Instance instance_, const fmi3Byte serializedState[],
                                   size_t size, fmi3FMUState *FMUState) {
  snapshot *s;
  (void) instance_;
  if (FMUState == NULL || size != sizeof(snapshot)) return fmi3Error;
  s = (snapshot *) malloc(sizeof *s);
  if (s == NULL) return fmi3Error;
  memcpy(s, serializedState, sizeof *s);
  *FMUState = s;
  return fmi3OK;
}

/* ------------------------------------------------------------ not supported */

#define UNSUPPORTED(CALL)                                                          \
  {                                                                                \
    say((instance *) instance_, fmi3Error, "logStatusError", CALL " is not supported"); \
    return fmi3Error;                                                              \
  }

fmi3Status fmi3GetNumberOfVariableDependencies(fmi3Instance instance_, fmi3ValueReference valueReference,
                                               size_t *nDependencies) {
  (void) valueReference; (void) nDependencies;
  UNSUPPORTED("fmi3GetNumberOfVariableDependencies")
}
fmi3Status fmi3GetVariableDependencies(fmi3Instance instance_, fmi3ValueReference dependent,
                                       size_t elementIndicesOfDependent[], fmi3ValueReference independents[],
                                       size_t elementIndicesOfIndependents[],
                                       fmi3DependencyKind dependencyKinds[], size_t nDependencies) {
  (void) dependent; (void) elementIndicesOfDependent; (void) independents;
  (void) elementIndicesOfIndependents; (void) dependencyKinds; (void) nDependencies;
  UNSUPPORTED("fmi3GetVariableDependencies")
}
fmi3Status fmi3GetDirectionalDerivative(fmi3Instance instance_, const fmi3ValueReference unknowns[],
                                        size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                        const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                        size_t nSensitivity) {
  (void) unknowns; (void) nUnknowns; (void) knowns; (void) nKnowns; (void) seed; (void) nSeed;
  (void) sensitivity; (void) nSensitivity;
  UNSUPPORTED("fmi3GetDirectionalDerivative")
}
fmi3Status fmi3GetAdjointDerivative(fmi3Instance instance_, const fmi3ValueReference unknowns[],
                                    size_t nUnknowns, const fmi3ValueReference knowns[], size_t nKnowns,
                                    const fmi3Float64 seed[], size_t nSeed, fmi3Float64 sensitivity[],
                                    size_t nSensitivity) {
  (void) unknowns; (void) nUnknowns; (void) knowns; (void) nKnowns; (void) seed; (void) nSeed;
  (void) sensitivity; (void) nSensitivity;
  UNSUPPORTED("fmi3GetAdjointDerivative")
}
fmi3Status fmi3EnterConfigurationMode(fmi3Instance instance_) UNSUPPORTED("fmi3EnterConfigurationMode")
fmi3Status fmi3ExitConfigurationMode(fmi3Instance instance_) UNSUPPORTED("fmi3ExitConfigurationMode")
fmi3Status fmi3GetIntervalDecimal(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                                  fmi3Float64 intervals[], fmi3IntervalQualifier qualifiers[]) {
  (void) vr; (void) n; (void) intervals; (void) qualifiers;
  UNSUPPORTED("fmi3GetIntervalDecimal")
}
fmi3Status fmi3GetIntervalFraction(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                                   fmi3UInt64 counters[], fmi3UInt64 resolutions[],
                                   fmi3IntervalQualifier qualifiers[]) {
  (void) vr; (void) n; (void) counters; (void) resolutions; (void) qualifiers;
  UNSUPPORTED("fmi3GetIntervalFraction")
}
fmi3Status fmi3GetShiftDecimal(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                               fmi3Float64 shifts[]) {
  (void) vr; (void) n; (void) shifts;
  UNSUPPORTED("fmi3GetShiftDecimal")
}
fmi3Status fmi3GetShiftFraction(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                                fmi3UInt64 counters[], fmi3UInt64 resolutions[]) {
  (void) vr; (void) n; (void) counters; (void) resolutions;
  UNSUPPORTED("fmi3GetShiftFraction")
}
fmi3Status fmi3SetIntervalDecimal(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                                  const fmi3Float64 intervals[]) {
  (void) vr; (void) n; (void) intervals;
  UNSUPPORTED("fmi3SetIntervalDecimal")
}
fmi3Status fmi3SetIntervalFraction(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                                   const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
  (void) vr; (void) n; (void) counters; (void) resolutions;
  UNSUPPORTED("fmi3SetIntervalFraction")
}
fmi3Status fmi3SetShiftDecimal(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                               const fmi3Float64 shifts[]) {
  (void) vr; (void) n; (void) shifts;
  UNSUPPORTED("fmi3SetShiftDecimal")
}
fmi3Status fmi3SetShiftFraction(fmi3Instance instance_, const fmi3ValueReference vr[], size_t n,
                                const fmi3UInt64 counters[], const fmi3UInt64 resolutions[]) {
  (void) vr; (void) n; (void) counters; (void) resolutions;
  UNSUPPORTED("fmi3SetShiftFraction")
}
fmi3Status fmi3EvaluateDiscreteStates(fmi3Instance instance_) UNSUPPORTED("fmi3EvaluateDiscreteStates")
fmi3Status fmi3UpdateDiscreteStates(fmi3Instance instance_, fmi3Boolean *discreteStatesNeedUpdate,
                                    fmi3Boolean *terminateSimulation,
                                    fmi3Boolean *nominalsOfContinuousStatesChanged,
                                    fmi3Boolean *valuesOfContinuousStatesChanged,
                                    fmi3Boolean *nextEventTimeDefined, fmi3Float64 *nextEventTime) {
  (void) discreteStatesNeedUpdate; (void) terminateSimulation; (void) nominalsOfContinuousStatesChanged;
  (void) valuesOfContinuousStatesChanged; (void) nextEventTimeDefined; (void) nextEventTime;
  UNSUPPORTED("fmi3UpdateDiscreteStates")
}
fmi3Status fmi3EnterContinuousTimeMode(fmi3Instance instance_) UNSUPPORTED("fmi3EnterContinuousTimeMode")
fmi3Status fmi3CompletedIntegratorStep(fmi3Instance instance_, fmi3Boolean noSetFMUStatePriorToCurrentPoint,
                                       fmi3Boolean *enterEventMode, fmi3Boolean *terminateSimulation) {
  (void) noSetFMUStatePriorToCurrentPoint; (void) enterEventMode; (void) terminateSimulation;
  UNSUPPORTED("fmi3CompletedIntegratorStep")
}
fmi3Status fmi3SetTime(fmi3Instance instance_, fmi3Float64 time) {
  (void) time;
  UNSUPPORTED("fmi3SetTime")
}
fmi3Status fmi3SetContinuousStates(fmi3Instance instance_, const fmi3Float64 x[], size_t n) {
  (void) x; (void) n;
  UNSUPPORTED("fmi3SetContinuousStates")
}
fmi3Status fmi3GetContinuousStateDerivatives(fmi3Instance instance_, fmi3Float64 d[], size_t n) {
  (void) d; (void) n;
  UNSUPPORTED("fmi3GetContinuousStateDerivatives")
}
fmi3Status fmi3GetEventIndicators(fmi3Instance instance_, fmi3Float64 e[], size_t n) {
  (void) e; (void) n;
  UNSUPPORTED("fmi3GetEventIndicators")
}
fmi3Status fmi3GetContinuousStates(fmi3Instance instance_, fmi3Float64 x[], size_t n) {
  (void) x; (void) n;
  UNSUPPORTED("fmi3GetContinuousStates")
}
fmi3Status fmi3GetNominalsOfContinuousStates(fmi3Instance instance_, fmi3Float64 x[], size_t n) {
  (void) x; (void) n;
  UNSUPPORTED("fmi3GetNominalsOfContinuousStates")
}
fmi3Status fmi3GetNumberOfEventIndicators(fmi3Instance instance_, size_t *n) {
  (void) n;
  UNSUPPORTED("fmi3GetNumberOfEventIndicators")
}
fmi3Status fmi3GetNumberOfContinuousStates(fmi3Instance instance_, size_t *n) {
  (void) n;
  UNSUPPORTED("fmi3GetNumberOfContinuousStates")
}
fmi3Status fmi3ActivateModelPartition(fmi3Instance instance_, fmi3ValueReference clockReference,
                                      fmi3Float64 activationTime) {
  (void) clockReference; (void) activationTime;
  UNSUPPORTED("fmi3ActivateModelPartition")
}
