/* A configuration's case from C alone: the plant library (sm_plant.h) and the generated paper controller.
 *
 *   make example                 (the paper's case: builds build/plant, writes its case file, runs this program)
 *   make example PRESET=flight   (the flight configuration's gimbal: build/plant-flight, its own build of this)
 *   paper_case CASE OUT.csv
 *
 * CASE is written by `python -m spacemanip.hil.build --case` (the compliance variant, the robot's parameters, the
 * surface, the controller's gains and limits, the initial state).  This program is compiled for the variant of
 * the sm_plant.h it includes (SM_AXES, from the library's folder) and refuses a case or a library of another.
 * OUT.csv gets, per sensor sample: t, the surface's force on the end effector (inertial, N), the base's position
 * and the contact point's (inertial, m).  The same numbers as spacemanip.simulate() on the same case, to
 * round-off.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "sm_plant.h"

#define MAX_VALUES 256

typedef struct {
  double axes, n_samples, per_ctrl, n_sub, aligned, h_s;
  double p[MAX_VALUES], surface[MAX_VALUES], control[MAX_VALUES], limits[5], x0[NX], cstate0[NCS];
} paper_case;

/* Read one "name count values…" line into dst (at most cap values); 0 on success. */
static int read_entry(FILE *f, const char *want, double *dst, int cap) {
  char name[64];
  int n, i;
  if (fscanf(f, "%63s %d", name, &n) != 2 || strcmp(name, want) != 0 || n > cap) {
    fprintf(stderr, "case: expected '%s' with at most %d values\n", want, cap);
    return 1;
  }
  for (i = 0; i < n; ++i)
    if (fscanf(f, "%lf", &dst[i]) != 1) return 1;
  return 0;
}

static int read_case(const char *path, paper_case *c) {
  FILE *f = fopen(path, "r");
  int bad;
  if (!f) {
    perror(path);
    return 1;
  }
  bad = read_entry(f, "axes", &c->axes, 1) || read_entry(f, "n_samples", &c->n_samples, 1) || read_entry(f, "per_ctrl", &c->per_ctrl, 1) ||
        read_entry(f, "n_sub", &c->n_sub, 1) || read_entry(f, "aligned", &c->aligned, 1) ||
        read_entry(f, "h_s", &c->h_s, 1) || read_entry(f, "p", c->p, MAX_VALUES) ||
        read_entry(f, "surface", c->surface, MAX_VALUES) || read_entry(f, "control", c->control, MAX_VALUES) ||
        read_entry(f, "limits", c->limits, 5) || read_entry(f, "x0", c->x0, NX) ||
        read_entry(f, "cstate0", c->cstate0, NCS);
  fclose(f);
  return bad;
}

static void write_sample(FILE *out, double t, const sm_sim *s) {
  fprintf(out, "%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g,%.17g\n", t, s->wrench[0], s->wrench[1],
          s->wrench[2], s->x[0], s->x[1], s->x[2], s->foot[0], s->foot[1], s->foot[2]);
}

int main(int argc, char **argv) {
  static paper_case c;
  static double event_t[4096];
  static long long event_kind[4096], event_detail[4096];
  sm_model m;
  sm_sim s;
  long long n_iw, n_w, k;
  double cstate[NCS], sum[6] = {0}, command[5] = {0};
  FILE *out;
  int rc, i;
  if (argc != 3) {
    fprintf(stderr, "usage: %s CASE OUT.csv\n", argv[0]);
    return 2;
  }
  if (read_case(argv[1], &c)) return 2;
  if ((long long)c.axes != SM_AXES || sm_plant_axes() != SM_AXES) {
    fprintf(stderr, "case: compliance.axes = %g, this program is built for %d and its library for %lld: build both for "
            "the case's (make example PRESET=...)\n", c.axes, SM_AXES, sm_plant_axes());
    return 2;
  }
  memset(&m, 0, sizeof m); /* the model: what the run is set up with */
  m.n_sub = (long long)c.n_sub;
  m.aligned = (long long)c.aligned;
  m.h_s = c.h_s;
  m.p = c.p;
  m.surface = c.surface;
  m.control = c.control;
  memcpy(m.limits, c.limits, sizeof m.limits);
  m.max_events = 4096;
  memset(&s, 0, sizeof s); /* the run's data */
  s.model = &m;
  memcpy(s.x, c.x0, sizeof s.x);
  s.event_t = event_t;
  s.event_kind = event_kind;
  s.event_detail = event_detail;
  sm_work_size(&n_iw, &n_w);
  s.iw = calloc((size_t)n_iw + 1, sizeof *s.iw);
  s.w = calloc((size_t)n_w + 1, sizeof *s.w);
  memcpy(cstate, c.cstate0, sizeof cstate);
  if (!(out = fopen(argv[2], "w"))) {
    perror(argv[2]);
    return 2;
  }
  fprintf(out, "t,fx,fy,fz,base_x,base_y,base_z,ee_x,ee_y,ee_z\n");
  if ((rc = sm_plant_start(&s))) goto failed;
  for (k = 0;; ++k) {
    const double t = (double)k * c.h_s;
    write_sample(out, t, &s);
    if (k == (long long)c.n_samples) break;
    if (k % (long long)c.per_ctrl == 0) {
      /* The controller sees the readings averaged since its last sample (the first sample stands alone). */
      const double scale = k == 0 ? 1.0 : 1.0 / c.per_ctrl;
      const double zero_loop[4] = {0, 0, 0, 0};
      double reading[6], next[NCS];
      const double *arg[SZ_ARG];
      double *res[SZ_RES];
      for (i = 0; i < 6; ++i) reading[i] = (sum[i] + s.reading[i]) * scale, sum[i] = 0.0;
      arg[0] = cstate, arg[1] = &t, arg[2] = s.x, arg[3] = s.x + X_Z, arg[4] = reading, arg[5] = c.control;
      arg[6] = c.p, arg[7] = zero_loop;
      res[0] = next, res[1] = command;
      if ((m.aligned ? paper_control_aligned : paper_control)(arg, res, s.iw, s.w, 0)) {
        rc = SM_EVAL_FAILED;
        goto failed;
      }
      memcpy(cstate, next, sizeof cstate);
    } else {
      for (i = 0; i < 6; ++i) sum[i] += s.reading[i];
    }
    if ((rc = sm_plant_step(&s, command))) goto failed;
  }
  fclose(out);
  return 0;
failed:
  fclose(out);
  fprintf(stderr, "plant stopped: code %d at t = %.4f s (%g)\n", rc, s.fail_t, s.fail_value);
  return 1;
}
