/* interleave.c -- re-entrancy of hydrosmc_step, at every instruction (x86-64 Linux).
 *
 * Controller A steps sample k_a; controller B (another axis: the same
 * recording, OFFSET_B samples on, wrapping around) steps sample k_b. First both
 * run apart (the reference). Then A's step runs with the trap flag set, so a
 * SIGTRAP follows every instruction; at each one the handler fork()s, and
 * the child runs B's whole step right there -- inside A's step, on the same
 * stack below A's live frames, as an interrupt would -- then clears the
 * trap flag, lets A finish, and _exit()s 0 if A's and B's outputs and
 * memory equal the reference bit for bit (1 otherwise). The parent waits and
 * goes on to the next instruction of A. One pass per sample: a fork per
 * instruction.
 *
 * usage: interleave INPUTS SAMPLE...  (INPUTS as cbuild/target.py writes them)
 * prints one line per sample; exit status 0 if every interleaving is identical. */
#define _GNU_SOURCE
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <ucontext.h>
#include <unistd.h>

#include "hydrosmc.h"

#define ROW 6
#define FLAGS 3
#define OFFSET_B 700
#define MAX_ROWS 8192

static double raw[1 + FLAGS + MAX_ROWS * ROW];
static hydrosmc_input in[MAX_ROWS];

/* what the handler needs */
static hydrosmc_controller ctl_b;
static const hydrosmc_input *input_b;
static hydrosmc_output out_b;
static int32_t code_b;
static volatile sig_atomic_t in_child;
static volatile long points, differing, lost;

static void on_trap(int sig, siginfo_t *info, void *context) {
  ucontext_t *uc = context;
  pid_t child;
  int status;
  (void) sig;
  (void) info;
  if (in_child) return;
  ++points;
  child = fork();
  if (child == 0) {
    in_child = 1;
    memset(&out_b, 0, sizeof out_b);
    code_b = hydrosmc_step(&ctl_b, input_b, &out_b);      /* B inside A's step */
    uc->uc_mcontext.gregs[REG_EFL] &= ~0x100LL;            /* A runs on undisturbed */
    return;
  }
  if (child < 0 || waitpid(child, &status, 0) != child || !WIFEXITED(status)) {
    ++lost;
  } else if (WEXITSTATUS(status) != 0) {
    ++differing;
  }
}

static void trap_flag_on(void) {
  __asm__ volatile("pushfq\n\torq $0x100, (%%rsp)\n\tpopfq" ::: "memory", "cc");
}
static void trap_flag_off(void) {
  __asm__ volatile("pushfq\n\tandq $~0x100, (%%rsp)\n\tpopfq" ::: "memory", "cc");
}

static int same(const void *a, const void *b, size_t n) { return memcmp(a, b, n) == 0; }

static void run_to(hydrosmc_controller *ctl, long first, long count) {
  hydrosmc_output out;
  long k;
  memset(ctl, 0, sizeof *ctl);              /* padding bytes defined: memcmp below */
  if (hydrosmc_init(ctl, NULL, in[first].x_p) != HYDROSMC_OK) exit(3);
  for (k = 0; k < count; ++k) (void) hydrosmc_step(ctl, &in[first + k], &out);
}

int main(int argc, char **argv) {
  FILE *f;
  long n, k, count, failures = 0;
  int s;
  struct sigaction sa;
  if (argc < 3) {
    fprintf(stderr, "usage: interleave INPUTS SAMPLE...\n");
    return 2;
  }
  f = fopen(argv[1], "rb");
  if (f == NULL) return 2;
  count = (long) fread(raw, sizeof(double), sizeof raw / sizeof(double), f);
  fclose(f);
  n = (long) raw[0];
  if (n < 1 || n > MAX_ROWS || count != 1 + FLAGS + n * ROW) return 2;
  for (k = 0; k < n; ++k) {
    const double *r = raw + 1 + FLAGS + k * ROW;
    in[k].x_p = (hydrosmc_real) r[0];
    in[k].p_A = (hydrosmc_real) r[1];
    in[k].p_B = (hydrosmc_real) r[2];
    in[k].x_d = (hydrosmc_real) r[3];
    in[k].dx_d = (hydrosmc_real) r[4];
    in[k].ddx_d = (hydrosmc_real) r[5];
    in[k].load_compensation = raw[1] > 0.5;
    in[k].friction_compensation = raw[2] > 0.5;
    in[k].velocity_from_filter = raw[3] > 0.5;
    in[k].cycle = (uint32_t) k;          /* one PLC cycle per recorded row */
  }
  memset(&sa, 0, sizeof sa);
  sa.sa_sigaction = on_trap;
  sa.sa_flags = SA_SIGINFO;
  sigemptyset(&sa.sa_mask);
  if (sigaction(SIGTRAP, &sa, NULL) != 0) return 2;

  for (s = 2; s < argc; ++s) {
    const long k_a = atol(argv[s]), k_b = (k_a + OFFSET_B) % n;
    static hydrosmc_controller a0, b0, a_ref, b_ref, a;
    hydrosmc_output out_a_ref, out_b_ref, out_a;
    int32_t code_a_ref, code_b_ref, code_a;
    if (k_a < 0 || k_a >= n) {
      fprintf(stderr, "sample %ld outside the input\n", k_a);
      return 2;
    }
    run_to(&a0, 0, k_a);                 /* A just before its sample k_a */
    run_to(&b0, 0, k_b);                 /* B just before its sample k_b (the same
                                            recording from its start: the wrapper's
                                            model checks hold on it, so B is a running
                                            controller, not one that latched a fault) */
    a_ref = a0;
    b_ref = b0;
    memset(&out_a_ref, 0, sizeof out_a_ref);
    memset(&out_b_ref, 0, sizeof out_b_ref);
    code_a_ref = hydrosmc_step(&a_ref, &in[k_a], &out_a_ref);
    code_b_ref = hydrosmc_step(&b_ref, &in[k_b], &out_b_ref);

    a = a0;
    ctl_b = b0;
    input_b = &in[k_b];
    points = differing = lost = 0;
    memset(&out_a, 0, sizeof out_a);
    fflush(stdout);
    trap_flag_on();
    code_a = hydrosmc_step(&a, &in[k_a], &out_a);
    trap_flag_off();
    if (in_child) {
      /* the child: B ran inside A's step; both must equal the runs apart */
      _exit(code_a == code_a_ref && code_b == code_b_ref && same(&out_a, &out_a_ref, sizeof out_a)
            && same(&out_b, &out_b_ref, sizeof out_b) && same(&a, &a_ref, sizeof a)
            && same(&ctl_b, &b_ref, sizeof ctl_b) ? 0 : 1);
    }
    printf("sample %ld: code %d/%d, %ld interleaving points, %ld differing, %ld lost\n",
           k_a, (int) code_a_ref, (int) code_b_ref, (long) points, (long) differing, (long) lost);
    failures += differing + lost + (points < 50) + !same(&out_a, &out_a_ref, sizeof out_a);
  }
  return failures == 0 ? 0 : 1;
}
