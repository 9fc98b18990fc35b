/* make bench, row 8: the time of each generated function a compliant sample calls, in C (no ctypes in the way).
 *
 * Usage: stage_costs LIBRARY INPUTS CALLS REPEATS
 * INPUTS holds two states of the paper's case, each as its doubles in this order: x, fric, u, cstate, wrench,
 * sensor_sum, p, surface, control (the first with the foot clear of the surface, the second with it pushing);
 * their lengths are the first line's nine integers.  Prints one line per measurement: its name, the state and
 * the fastest of REPEATS means over CALLS calls, in ns, the functions taking turns (a shared VM's slow spells
 * only ever add, and each function meets the quiet stretches too).
 */
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef long long casadi_int;
typedef int (*eval_fn)(const double **, double **, casadi_int *, double *, int);
typedef int (*work_fn)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);

enum { NVEC = 9, MAXVEC = 256, MAXOUT = 64, NJOBS = 8 };

typedef struct {
  double v[NVEC][MAXVEC]; /* x, fric, u, cstate, wrench, sensor_sum, p, surface, control */
} state;

static double now_s(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* One function at one state: its arguments, its own work vectors and scratch slots, its fastest mean so far. */
typedef struct {
  const char *name, *where;
  eval_fn f;
  const double **arg;
  double **res, *out, *w, best;
  casadi_int *iw;
} job;

static void prepare(job *j, void *lib, const char *name, const char *where, const double **given, int n_given) {
  char work_name[128];
  work_fn work;
  casadi_int sz_arg, sz_res, sz_iw, sz_w, i;
  snprintf(work_name, sizeof work_name, "%s_work", name);
  j->name = name, j->where = where, j->best = 1e30;
  j->f = (eval_fn)dlsym(lib, name);
  work = (work_fn)dlsym(lib, work_name);
  if (j->f == NULL || work == NULL || work(&sz_arg, &sz_res, &sz_iw, &sz_w)) {
    fprintf(stderr, "stage_costs: no function %s\n", name);
    exit(2);
  }
  j->arg = calloc((size_t)sz_arg, sizeof *j->arg);
  j->res = calloc((size_t)sz_res, sizeof *j->res);
  j->out = calloc((size_t)sz_res * MAXOUT, sizeof *j->out);
  j->iw = calloc((size_t)sz_iw + 1, sizeof *j->iw);
  j->w = calloc((size_t)sz_w + 1, sizeof *j->w);
  for (i = 0; i < n_given; ++i) j->arg[i] = given[i];
  for (i = 0; i < sz_res; ++i) j->res[i] = j->out + i * MAXOUT; /* every output is shorter than MAXOUT */
}

static void run_once(job *j, long calls) {
  double t0 = now_s(), t;
  long k;
  for (k = 0; k < calls; ++k) j->f(j->arg, j->res, j->iw, j->w, 0);
  t = (now_s() - t0) / (double)calls;
  if (t < j->best) j->best = t;
}

int main(int argc, char **argv) {
  state st[2];
  job jobs[NJOBS];
  int len[NVEC], j, k, r;
  void *lib;
  FILE *in;
  long calls;
  int repeats;
  double h = 1e-3, scale = 1.0, t = 3.0;
  if (argc != 5) {
    fprintf(stderr, "usage: stage_costs LIBRARY INPUTS CALLS REPEATS\n");
    return 2;
  }
  calls = atol(argv[3]);
  repeats = atoi(argv[4]);
  lib = dlopen(argv[1], RTLD_NOW);
  in = fopen(argv[2], "r");
  if (lib == NULL || in == NULL) {
    fprintf(stderr, "stage_costs: cannot open %s or %s\n", argv[1], argv[2]);
    return 2;
  }
  for (j = 0; j < NVEC; ++j)
    if (fscanf(in, "%d", &len[j]) != 1 || len[j] > MAXVEC) return 2;
  for (k = 0; k < 2; ++k)
    for (j = 0; j < NVEC; ++j) {
      int i;
      for (i = 0; i < len[j]; ++i)
        if (fscanf(in, "%lf", &st[k].v[j][i]) != 1) return 2;
    }
  fclose(in);
  for (k = 0; k < 2; ++k) {
    const state *s = &st[k];
    const char *where = k == 0 ? "clear" : "pushing";
    const double *update[] = {s->v[0], s->v[1], s->v[6], s->v[7]};
    const double *period[] = {s->v[0], s->v[1], s->v[3], s->v[5], &scale, &t, s->v[6], s->v[7], s->v[8], &h};
    const double *substep[] = {s->v[0], s->v[1], s->v[2], s->v[6], s->v[7], &h, s->v[4]};
    const double *derivative[] = {s->v[0], s->v[1], s->v[2], s->v[6], s->v[7]};
    prepare(&jobs[4 * k], lib, "contact_update_aligned", where, update, 4);
    prepare(&jobs[4 * k + 1], lib, "closed_loop_period_aligned", where, period, 10);
    prepare(&jobs[4 * k + 2], lib, "closed_loop_substep_aligned", where, substep, 7);
    prepare(&jobs[4 * k + 3], lib, "closed_loop_derivative_aligned", where, derivative, 5);
  }
  /* Round robin: every function gets its turn in each stretch of the run, quiet or slow. */
  for (r = 0; r < repeats; ++r)
    for (k = 0; k < NJOBS; ++k) run_once(&jobs[k], calls);
  for (k = 0; k < NJOBS; ++k) { /* contact_update_aligned -> contact_update */
    char name[64];
    snprintf(name, sizeof name, "%.*s", (int)(strlen(jobs[k].name) - strlen("_aligned")), jobs[k].name);
    printf("%s %s %.1f\n", name, jobs[k].where, 1e9 * jobs[k].best);
  }
  return 0;
}
