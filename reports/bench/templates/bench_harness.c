/* bench_harness.c -- times the generated controller step without Python.
 *
 * Built by reports/bench/harness.py into build/bench/ together with the objects
 * of generated_c/<precision> (and, with -DHARNESS_WITH_LOOP, the C closed
 * loop of sim/c_loop.py). A benchmark program, not PLC code: it uses stdio
 * and malloc, but only outside the timed regions.
 *
 * Usage:
 *   harness step    INPUTS CALLS BATCH   time hydrosmc_controller_step
 *   harness plc     INPUTS CALLS BATCH   time hydrosmc_step (the PLC wrapper)
 *   harness profile INPUTS CALLS         CALLS of each, untimed (for callgrind)
 *   harness loop    LOOP                 one closed-loop run (for callgrind)
 *
 * INPUTS (raw little-endian doubles): rows, gains, modes, then rows x
 * (meas, ref, state) -- recorded from a closed-loop run, so the
 * calls see the values (and branches) the controller sees in operation.
 * LOOP: samples, quantize, delay, x0, state0, gains, modes, the truth plant's
 * substeps and run-time values (theta), then samples x (reference,
 * load_reference, noise); sizes from hydrosmc_loop.h.
 *
 * Timing: CLOCK_MONOTONIC around batches of BATCH consecutive calls, so the
 * clock's own cost (~20 ns) is spread over BATCH calls; prints the median,
 * the 10th and 90th percentile and the minimum of the per-call times of all
 * batches. Inputs cycle through the recorded rows.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "hydrosmc.h"
#include "hydrosmc_controller_step.h"
#include "hydrosmc_loop.h"   /* sizes (rendered from Python) and the loop's entry point */

#define ROW_WIDTH (LOOP_N_MEAS + LOOP_N_REF + LOOP_N_STATE)
#define N_GAINS LOOP_N_GAINS
#define N_MODES LOOP_N_MODES
/* LOOP file: samples, quantize, delay, x0, state0, gains, modes, substeps, theta;
 * then per sample the reference, the load reference and the noise. */
#define HEADER_WIDTH (4 + LOOP_N_TRUTH + LOOP_N_STATE + N_GAINS + N_MODES + LOOP_N_THETA)
#define SAMPLE_WIDTH (LOOP_N_REF + 1 + LOOP_N_MEAS)

static volatile double sink;   /* keeps the results observable */

static double *read_doubles(const char *path, long *count) {
  FILE *file = fopen(path, "rb");
  double *data;
  long size;
  if (!file) return NULL;
  if (fseek(file, 0, SEEK_END) != 0 || (size = ftell(file)) < 0 || fseek(file, 0, SEEK_SET) != 0) {
    fclose(file);
    return NULL;
  }
  *count = size / (long) sizeof(double);
  data = malloc((size_t) (*count > 0 ? *count : 1) * sizeof(double));
  if (data && fread(data, sizeof(double), (size_t) *count, file) != (size_t) *count) {
    free(data);
    data = NULL;
  }
  fclose(file);
  return data;
}

typedef struct {
  long rows;
  casadi_real gains[N_GAINS];
  casadi_real modes[N_MODES];
  casadi_real *data;     /* rows x ROW_WIDTH, converted to casadi_real */
} inputs_t;

static int load_inputs(const char *path, inputs_t *in) {
  long count, i;
  double *raw = read_doubles(path, &count);
  if (!raw || count < 1 + N_GAINS + N_MODES) return 1;
  in->rows = (long) raw[0];
  if (in->rows < 1 || count != 1 + N_GAINS + N_MODES + in->rows * ROW_WIDTH) {
    free(raw);
    return 1;
  }
  for (i = 0; i < N_GAINS; ++i) in->gains[i] = (casadi_real) raw[1 + i];
  for (i = 0; i < N_MODES; ++i) in->modes[i] = (casadi_real) raw[1 + N_GAINS + i];
  in->data = malloc((size_t) (in->rows * ROW_WIDTH) * sizeof(casadi_real));
  if (!in->data) {
    free(raw);
    return 1;
  }
  for (i = 0; i < in->rows * ROW_WIDTH; ++i) in->data[i] = (casadi_real) raw[1 + N_GAINS + N_MODES + i];
  free(raw);
  return 0;
}

static double seconds(const struct timespec *t) {
  return (double) t->tv_sec + 1e-9 * (double) t->tv_nsec;
}

static int compare_doubles(const void *a, const void *b) {
  double x = *(const double *) a, y = *(const double *) b;
  return (x > y) - (x < y);
}

/* One call of the generated function on input row `row`. */
static int step_once(const inputs_t *in, long row, casadi_real *state_next, casadi_real *outputs,
                     casadi_real *w) {
  const casadi_real *arg[hydrosmc_controller_step_SZ_ARG];
  casadi_real *res[hydrosmc_controller_step_SZ_RES];
  casadi_int iw[hydrosmc_controller_step_SZ_IW + 1];
  const casadi_real *values = in->data + row * ROW_WIDTH;
  arg[0] = values;
  arg[1] = values + LOOP_N_MEAS;
  arg[2] = values + LOOP_N_MEAS + LOOP_N_REF;
  arg[3] = in->gains;
  arg[4] = in->modes;
  res[0] = outputs;
  res[1] = state_next;
  res[2] = outputs + 1;
  res[3] = outputs + 2;
  res[4] = outputs + 3;
  res[5] = outputs + 4;
  return hydrosmc_controller_step(arg, res, iw, w, 0);
}

/* One hydrosmc_step on row `row` (the wrapper keeps its own memory). The
 * rows are replayed cyclically: at the wrap the recorded position jumps back,
 * which the wrapper's guards would flag (POSITION_JUMP), so the controller is
 * restarted there, at the first row's position (and its start-up hold is no error). */
static int plc_once(hydrosmc_controller *ctl, const inputs_t *in, long row, hydrosmc_output *out) {
  hydrosmc_input input;
  const casadi_real *values = in->data + row * ROW_WIDTH;
  int code;
  if (row == 0 && hydrosmc_init(ctl, NULL, values[0]) != HYDROSMC_OK) return 1;
  input.x_p = values[0];
  input.p_A = values[1];
  input.p_B = values[2];
  input.x_d = values[3];
  input.dx_d = values[4];
  input.ddx_d = values[5];
  input.load_compensation = in->modes[0] > (casadi_real) 0.5;
  input.friction_compensation = in->modes[1] > (casadi_real) 0.5;
  input.velocity_from_filter = in->modes[2] > (casadi_real) 0.5;
  input.cycle = (uint32_t) row;   /* one cycle per row; the restart at row 0 forgets it */
  code = hydrosmc_step(ctl, &input, out);
  /* after each (re)start the wrapper holds u = 0 for the recovery samples */
  if (code == HYDROSMC_ERR_FAULT && row < (long) HYDROSMC_RECOVERY_SAMPLES
      && (out->status & HYDROSMC_STATUS_FAULT_MASK) == HYDROSMC_STATUS_RECOVERING) return 0;
  return code;
}

static int time_calls(const char *mode, const inputs_t *in, long calls, long batch) {
  long batches = calls / batch, b, i, row = 0;
  double *per_call = malloc((size_t) (batches > 0 ? batches : 1) * sizeof(double));
  casadi_real state_next[LOOP_N_STATE], outputs[LOOP_N_OUT - 1], w[hydrosmc_controller_step_SZ_W + 1];
  hydrosmc_controller ctl;
  hydrosmc_output out;
  struct timespec start, stop;
  int plc = strcmp(mode, "plc") == 0, status = 0;
  if (!per_call || batches < 1) return 1;
  if (hydrosmc_init(&ctl, NULL, in->data[0]) != HYDROSMC_OK) return 1;
  for (b = 0; b < batches; ++b) {
    clock_gettime(CLOCK_MONOTONIC, &start);
    for (i = 0; i < batch; ++i) {
      status |= plc ? plc_once(&ctl, in, row, &out) : step_once(in, row, state_next, outputs, w);
      if (++row == in->rows) row = 0;
    }
    clock_gettime(CLOCK_MONOTONIC, &stop);
    per_call[b] = (seconds(&stop) - seconds(&start)) * 1e9 / (double) batch;
    sink = plc ? (double) out.u : (double) outputs[0];
  }
  qsort(per_call, (size_t) batches, sizeof(double), compare_doubles);
  printf("%s median_ns=%.3f p10_ns=%.3f p90_ns=%.3f min_ns=%.3f calls=%ld batch=%ld status=%d\n",
         mode, per_call[batches / 2], per_call[batches / 10], per_call[(batches * 9) / 10],
         per_call[0], batches * batch, batch, status);
  free(per_call);
  return status != 0;
}

static int profile_calls(const inputs_t *in, long calls) {
  casadi_real state_next[LOOP_N_STATE], outputs[LOOP_N_OUT - 1], w[hydrosmc_controller_step_SZ_W + 1];
  hydrosmc_controller ctl;
  hydrosmc_output out;
  long i;
  int status = 0;
  if (hydrosmc_init(&ctl, NULL, in->data[0]) != HYDROSMC_OK) return 1;
  for (i = 0; i < calls; ++i) status |= step_once(in, i % in->rows, state_next, outputs, w);
  for (i = 0; i < calls; ++i) status |= plc_once(&ctl, in, i % in->rows, &out);
  sink = (double) outputs[0] + (double) out.u;
  printf("profile calls=%ld status=%d\n", calls, status);
  return status != 0;
}

#ifdef HARNESS_WITH_LOOP
static int run_loop(const char *path) {
  long count, samples, k;
  int status = 1;
  double *raw = read_doubles(path, &count), *x0, *state0, *gains, *modes;
  double *reference, *load, *noise, *log_x, *log_meas, *log_state, *log_out, *theta;
  int substeps;
  if (!raw || count < HEADER_WIDTH) return 1;
  samples = (long) raw[0];
  if (samples < 1 || count != HEADER_WIDTH + samples * SAMPLE_WIDTH) {
    free(raw);
    return 1;
  }
  x0 = raw + 3;
  state0 = x0 + LOOP_N_TRUTH;
  gains = state0 + LOOP_N_STATE;
  modes = gains + N_GAINS;
  substeps = (int) modes[N_MODES];
  theta = modes + N_MODES + 1;
  reference = malloc((size_t) samples * LOOP_N_REF * sizeof(double));
  load = malloc((size_t) samples * sizeof(double));
  noise = malloc((size_t) samples * LOOP_N_MEAS * sizeof(double));
  log_x = malloc((size_t) samples * LOOP_N_TRUTH * sizeof(double));
  log_meas = malloc((size_t) samples * LOOP_N_MEAS * sizeof(double));
  log_state = malloc((size_t) samples * LOOP_N_STATE * sizeof(double));
  log_out = malloc((size_t) samples * LOOP_N_OUT * sizeof(double));
  if (reference && load && noise && log_x && log_meas && log_state && log_out) {
    const double *rows = theta + LOOP_N_THETA;
    for (k = 0; k < samples; ++k) {
      const double *row = rows + SAMPLE_WIDTH * k;
      memcpy(reference + LOOP_N_REF * k, row, LOOP_N_REF * sizeof(double));
      load[k] = row[LOOP_N_REF];
      memcpy(noise + LOOP_N_MEAS * k, row + LOOP_N_REF + 1, LOOP_N_MEAS * sizeof(double));
    }
    status = hydrosmc_loop_run(samples, x0, state0, gains, modes, reference, load, noise,
                               raw[1] > 0.5, raw[2] > 0.5, theta, substeps, NULL,
                               log_x, log_meas, log_state, log_out);
    printf("loop samples=%ld status=%d x_p_end=%.17g\n", samples, status,
           log_x[LOOP_N_TRUTH * (samples - 1)]);
  }
  free(reference); free(load); free(noise);
  free(log_x); free(log_meas); free(log_state); free(log_out);
  free(raw);
  return status != 0;
}
#endif

int main(int argc, char **argv) {
  inputs_t in;
  if (argc == 3 && strcmp(argv[1], "loop") == 0) {
#ifdef HARNESS_WITH_LOOP
    return run_loop(argv[2]);
#else
    fprintf(stderr, "built without the closed loop\n");
    return 2;
#endif
  }
  if (argc < 4 || load_inputs(argv[2], &in) != 0) {
    fprintf(stderr, "usage: %s step|plc INPUTS CALLS BATCH | profile INPUTS CALLS | loop LOOP\n",
            argv[0]);
    return 2;
  }
  if (strcmp(argv[1], "profile") == 0) return profile_calls(&in, atol(argv[3]));
  if (argc == 5 && (strcmp(argv[1], "step") == 0 || strcmp(argv[1], "plc") == 0)) {
    return time_calls(argv[1], &in, atol(argv[3]), atol(argv[4]));
  }
  fprintf(stderr, "unknown mode %s\n", argv[1]);
  return 2;
}
