/* fmu_model.h -- what the generic FMI glue (fmu_fmi3.c, fmu_fmi2.c) needs
 * from one sampled model. The per-FMU part (fmu_vars.h: value arrays and
 * the variable table; fmu_model_<name>.c: the hooks) is rendered by
 * export/fmu/csource.py from the same variable list as modelDescription.xml.
 *
 * Time is discrete: the model advances by whole samples of FMU_SAMPLE_TIME.
 */
#ifndef FMU_MODEL_H
#define FMU_MODEL_H

#include <stddef.h>
#include <stdint.h>

#include "fmu_vars.h"   /* FMU_N_*, FMU_SAMPLE_TIME, fmu_private, fmu_variables[] */

enum fmu_kind { FMU_FLOAT64, FMU_INT32, FMU_UINT32, FMU_BOOLEAN };
enum fmu_causality { FMU_PARAMETER, FMU_INPUT, FMU_OUTPUT, FMU_LOCAL, FMU_INDEPENDENT };
enum fmu_variability { FMU_FIXED, FMU_TUNABLE, FMU_DISCRETE, FMU_CONTINUOUS };

typedef struct {
  unsigned char kind;        /* enum fmu_kind */
  unsigned char causality;   /* enum fmu_causality */
  unsigned char variability; /* enum fmu_variability */
  unsigned short index;      /* into the array of its kind */
} fmu_variable;

typedef struct {
  double r[FMU_N_FLOAT64 > 0 ? FMU_N_FLOAT64 : 1];
  int32_t i[FMU_N_INT32 > 0 ? FMU_N_INT32 : 1];
  uint32_t u[FMU_N_UINT32 > 0 ? FMU_N_UINT32 : 1];
  int b[FMU_N_BOOLEAN > 0 ? FMU_N_BOOLEAN : 1];
  int params_changed;        /* a tunable parameter was set since the last sample */
  int outputs_stale;         /* an input was set: fmu_model_outputs before the next get */
  fmu_private priv;          /* model state (e.g. hydrosmc_controller) */
} fmu_model;

/* vr 0 is the independent variable time (FMI 3) or unused (FMI 2). */
extern const fmu_variable fmu_variables[FMU_N_VARIABLES];

/** All values to their start values (modelDescription.xml's). */
void fmu_model_defaults(fmu_model *m);
/** End of initialization: start the model from its parameters.
 *  Returns 0, or nonzero with a reason in msg. */
int fmu_model_start(fmu_model *m, char *msg, size_t size);
/** One sample: inputs and parameters -> outputs, memory advanced. sub_step
 *  counts the samples of one doStep (0, 1, ... n-1): a cycle counter input
 *  is passed as its value + sub_step, so sub-stepping is not a missed cycle. */
int fmu_model_sample(fmu_model *m, uint32_t sub_step, char *msg, size_t size);
/** Outputs that depend on inputs at the same instant (direct feedthrough),
 *  recomputed from the memory without advancing it. */
int fmu_model_outputs(fmu_model *m, char *msg, size_t size);

#endif
