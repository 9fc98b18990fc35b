/* The closed-loop simulation's inner loop, in C: the horizon driver of the generated functions.
 *
 * Per force-sensor sample: accept the last substep's end (the contact update:
 * stick/slip state, wrench, sensor reading), record, run the controller at its
 * samples, then n_sub RK4 substeps.  With the paper's controller a control
 * sample is one call of the generated closed_loop_period (update, controller,
 * saturation and first substep); with a Python controller the driver hands the
 * averaged reading back and resumes with its command, using contact_update and
 * closed_loop_substep.  A substep in which the lowest rim point crosses the
 * surface is redone, split at the crossing located by bisection to 2^-24 of
 * the substep.  Both paths of spacemanip.simulation.simulate() run this code;
 * sm_run_lanes runs up to SM_LANES runs at once, their periods, substeps and
 * contact updates in one call each of the generated *_lanes_aligned functions
 * (derive/lanes.py) and everything else per run through the same steps.
 *
 * Not generated: it is written by hand and compiled with generated/ by
 * spacemanip/backend.py.
 */
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include "sm_driver.h" /* the plant's API and the steps the rigid driver shares; closed_loop_layout.h (make derive) */

long long sm_struct_size(void) { return (long long)sizeof(sm_sim); }

/* A counter-based generator (splitmix64's finalizer): the same numbers for the same (seed, counter), in any order. */
static unsigned long long mix(unsigned long long z) {
  z += 0x9e3779b97f4a7c15ULL;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

static double uniform01(long long seed, unsigned long long counter) { /* in (0, 1] */
  return ((double)(mix((unsigned long long)seed ^ mix(counter)) >> 11) + 1.0) * 0x1.0p-53;
}

/* The force sensor's error at sample k: bias + white Gaussian noise (Box-Muller), per component of
 * [force (3), torque (3)].  Shared with rigid_loop.c and exported (spacemanip.native.sensor_offset). */
void sm_sensor_offset(long long seed, long long k, const double *std, const double *bias, double *out) {
  int j;
  for (j = 0; j < 6; ++j) {
    double n = 0.0;
    if (std[j] != 0.0) {
      const unsigned long long c = 12ULL * (unsigned long long)k + 2ULL * (unsigned long long)j;
      n = sqrt(-2.0 * log(uniform01(seed, c))) * cos(6.283185307179586 * uniform01(seed, c + 1));
    }
    out[j] = bias[j] + std[j] * n;
  }
}

typedef int (*work_size_fn)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);

/* Work vector sizes for any of the functions used here. */
void sm_work_size(long long *n_iw, long long *n_w) {
  static const work_size_fn sizes[] = {closed_loop_substep_work,         contact_update_work,
                                       closed_loop_period_work,          closed_loop_substep_aligned_work,
                                       contact_update_aligned_work,      closed_loop_period_aligned_work,
                                       table_substep_work,               table_substep_aligned_work,
                                       rigid_step_work,                  rigid_step_aligned_work,
                                       rigid_no_stops_step_work,       rigid_no_stops_step_aligned_work,
                                       rigid_derivative_work,            rigid_derivative_aligned_work,
                                       rigid_impact_work,                rigid_impact_aligned_work,
                                       rigid_kinematics_work,            rigid_kinematics_aligned_work,
                                       rigid_rim_work,                   rigid_rim_aligned_work,
                                       paper_control_work,               paper_control_aligned_work};
  casadi_int a, r, iw, w;
  size_t i;
  *n_iw = 0;
  *n_w = 0;
  for (i = 0; i < sizeof sizes / sizeof sizes[0]; ++i) {
    sizes[i](&a, &r, &iw, &w);
    if (iw > *n_iw) *n_iw = iw;
    if (w > *n_w) *n_w = w;
  }
}

/* The general functions, or those of the aligned geometry (derive/closed_loop.py's ALIGNED_GEOMETRY). */
/* wrench: the surface's wrench at (x, fric), from the contact update there (the first RK4 stage reuses it). */
static int substep(sm_sim *s, const double *x, const double *fric, const double *wrench, double h, double *x_out) {
  const double *arg[SZ_ARG] = {x, fric, s->u, s->p, s->surface, &h, wrench};
  double *res[SZ_RES] = {x_out};
  return (s->aligned ? closed_loop_substep_aligned : closed_loop_substep)(arg, res, s->iw, s->w, 0);
}

/* The contact update at x; with control_out, also the controller and the first substep (closed_loop_period). */
typedef struct {
  double fric[NFRIC], wrench[6], reading[6], gap, foot[6], stop_depth[NSTOPS], cstate[NCS], raw[5], x_next[NX];
} accepted;

/* The weight of each sensor sample in the average a control sample sees (the first sample stands alone). */
static double average_weight(const sm_sim *s) { return s->k == 0 ? 1.0 : 1.0 / (double)s->per_ctrl; }

static int update(sm_sim *s, const double *x, const double *fric, int with_control, double t, double h,
                  accepted *out) {
  if (with_control) {
    const double scale = average_weight(s);
    const double *arg[SZ_ARG] = {x, fric, s->cstate, s->sensor_sum, &scale, &t, s->p, s->surface, s->control, &h};
    double *res[SZ_RES] = {out->fric,       out->wrench, out->reading, &out->gap,   out->foot,
                      out->stop_depth, out->cstate, out->raw,     out->x_next};
    return (s->aligned ? closed_loop_period_aligned : closed_loop_period)(arg, res, s->iw, s->w, 0);
  } else {
    const double *arg[SZ_ARG] = {x, fric, s->p, s->surface};
    double *res[SZ_RES] = {out->fric, out->wrench, out->reading, &out->gap, out->foot, out->stop_depth};
    return (s->aligned ? contact_update_aligned : contact_update)(arg, res, s->iw, s->w, 0);
  }
}

int sm_event_value(sm_sim *s, double t, long long kind, long long detail, double value) {
  if (s->n_events >= s->max_events) return SM_EVENTS_FULL;
  s->event_t[s->n_events] = t;
  s->event_kind[s->n_events] = kind;
  s->event_detail[s->n_events] = detail;
  if (s->event_value) s->event_value[s->n_events] = value; /* optional: a plant caller may leave it NULL */
  s->n_events++;
  return 0;
}

static int event(sm_sim *s, double t, long long kind, long long detail) {
  return sm_event_value(s, t, kind, detail, 0.0);
}

/* The plant's counts and period, checked before any division (h_s / n_sub) or index uses them: a caller's bad
 * setup is SM_BAD_SETUP, never a SIGFPE or a write past the records.  A horizon run (sm_run, sm_rigid_run)
 * also needs per_ctrl >= 1 (k % per_ctrl): sm_horizon_ok. */
int sm_setup_ok(const sm_sim *s) {
  return s->n_sub >= 1 && s->n_samples >= 0 && s->max_events >= 0 && s->h_s > 0.0 && isfinite(s->h_s);
}

int sm_horizon_ok(const sm_sim *s) { return sm_setup_ok(s) && s->per_ctrl >= 1; }

int sm_start(sm_sim *s) {
  if (!sm_setup_ok(s)) return SM_BAD_SETUP;
  s->k = 0;
  s->resume = 0;
  s->pending = 0;
  s->n_events = 0;
  s->peak = 0.0;
  memset(s->sensor_sum, 0, sizeof s->sensor_sum);
  memset(s->stop_depth, 0, sizeof s->stop_depth);
  memset(s->stop_peak, 0, sizeof s->stop_peak);
  return 0;
}

static void record(sm_sim *s, long long k) {
  double touching = 0.0, slipping = 0.0, slid = 0.0;
  int i;
  memcpy(s->rec_x + NX * k, s->x, sizeof s->x);
  memcpy(s->rec_u + 5 * k, s->u, sizeof s->u);
  memcpy(s->rec_force + 3 * k, s->wrench, 3 * sizeof(double));
  memcpy(s->rec_foot + 6 * k, s->foot, sizeof s->foot);
  for (i = 0; i < NRIM; ++i) {
    touching += s->fric[TOUCHING + i];
    if (s->fric[SLIPPING + i] > 0.5) slipping = 1.0;
    if (s->fric[SLID + i] > slid) slid = s->fric[SLID + i];
  }
  s->rec_fric[3 * k] = touching;
  s->rec_fric[3 * k + 1] = slipping;
  s->rec_fric[3 * k + 2] = slid;
  s->rec_flags[2 * k] = s->saturated;
  s->rec_flags[2 * k + 1] = s->phase;
}

int sm_apply_command(sm_sim *s, const double *raw, double t) {
  int i;
  s->saturated = 0;
  for (i = 0; i < 5; ++i) {
    double r = raw[i], lim = s->limits[i];
    if (!isfinite(r)) {
      s->fail_t = t;
      s->fail_value = r;
      return SM_BAD_COMMAND;
    }
    if (fabs(r) > lim) s->saturated = 1;
    s->u[i] = r > lim ? lim : (r < -lim ? -lim : r);
  }
  return 0;
}

/* Accept the end of the pending substep (time t) from its contact update there (in a): after redoing the
 * substep split at a touchdown or lift-off inside it; the stick/slip events; the peak force. */
static int accept_updated(sm_sim *s, double t, double h, int with_control, accepted *a) {
  int i, rc;
  if (s->pending && (a->gap < 0.0) != (s->gap_start < 0.0)) {
    const int was = s->gap_start < 0.0;
    double lo = 0.0, hi = 1.0, xe[NX];
    for (i = 0; i < BISECTIONS; ++i) {
      double mid = 0.5 * (lo + hi);
      if (substep(s, s->x_start, s->fric, s->wrench, mid * h, xe) || update(s, xe, s->fric, 0, t, h, a))
        return SM_EVAL_FAILED;
      if ((a->gap < 0.0) == was) lo = mid; else hi = mid;
    }
    if (substep(s, s->x_start, s->fric, s->wrench, hi * h, xe) || update(s, xe, s->fric, 0, t, h, a))
      return SM_EVAL_FAILED;
    if ((rc = event(s, t - h + hi * h, was ? EV_LIFTOFF : EV_TOUCHDOWN, 0))) return rc;
    memcpy(s->fric, a->fric, sizeof a->fric);
    if (hi < 1.0) {
      if (substep(s, xe, s->fric, a->wrench, (1.0 - hi) * h, s->x)) return SM_EVAL_FAILED;
    } else {
      memcpy(s->x, xe, sizeof xe);
    }
    if (update(s, s->x, s->fric, with_control, t, h, a)) return SM_EVAL_FAILED;
  }
  for (i = 0; i < NRIM; ++i) {
    int before = s->fric[SLIPPING + i] > 0.5, after = a->fric[SLIPPING + i] > 0.5;
    if (before != after && (rc = event(s, t, after ? EV_SLIP : EV_STICK, i))) return rc;
  }
  /* A joint entering or leaving an end stop: detail 2 j + (1 at the upper end). */
  for (i = 0; i < NSTOPS; ++i) {
    const double before = s->stop_depth[i], after = a->stop_depth[i];
    if ((before != 0.0) != (after != 0.0)) {
      const double depth = after != 0.0 ? after : before;
      if ((rc = event(s, t, after != 0.0 ? EV_END_STOP : EV_END_STOP_LEFT, 2 * i + (depth > 0.0)))) return rc;
    }
    s->stop_depth[i] = after;
    if (fabs(after) > s->stop_peak[i]) s->stop_peak[i] = fabs(after);
  }
  memcpy(s->fric, a->fric, sizeof a->fric);
  memcpy(s->wrench, a->wrench, sizeof a->wrench);
  memcpy(s->reading, a->reading, sizeof a->reading);
  memcpy(s->foot, a->foot, sizeof a->foot);
  s->gap = a->gap;
  s->pending = 0;
  {
    const double *n = s->surface;
    double push = n[0] * a->wrench[0] + n[1] * a->wrench[1] + n[2] * a->wrench[2];
    if (push > s->peak) s->peak = push;
  }
  return 0;
}

static int accept(sm_sim *s, double t, double h, int with_control, accepted *a) {
  if (update(s, s->x, s->fric, with_control, t, h, a)) return SM_EVAL_FAILED;
  return accept_updated(s, t, h, with_control, a);
}

/* Start a substep from the accepted s->x: its end becomes the pending state. */
static int begin_substep(sm_sim *s, double h, const double *x_next) {
  memcpy(s->x_start, s->x, sizeof s->x);
  s->gap_start = s->gap;
  s->pending = 1;
  if (x_next) {
    memcpy(s->x, x_next, sizeof s->x);
    return 0;
  }
  return substep(s, s->x_start, s->fric, s->wrench, h, s->x) ? SM_EVAL_FAILED : 0;
}

int sm_check_state(sm_sim *s, double t) {
  double zmax = 0.0;
  int finite = 1, i;
  for (i = 0; i < NX; ++i) finite &= isfinite(s->x[i]);
  for (i = X_Z; i < X_Z + NZ; ++i) zmax = fabs(s->x[i]) > zmax ? fabs(s->x[i]) : zmax;
  if (!finite || zmax > DIVERGED_SPEED) {
    s->fail_t = t;
    s->fail_value = finite ? zmax : NAN;
    return SM_DIVERGED;
  }
  return 0;
}

/* The substeps of sample k after its first (begun already), each accepted; then k + 1. */
static int finish_period(sm_sim *s, double t, double h, accepted *a) {
  int i, rc;
  for (i = 1; i < s->n_sub; ++i) {
    if ((rc = accept(s, t + i * h, h, 0, a)) || (rc = begin_substep(s, h, NULL))) return rc;
  }
  s->k++;
  return 0;
}

/* Sample k's start: the state checked, the pending substep accepted (with the controller when fused). */
static int settle_updated(sm_sim *s, double t, double h, int fused, accepted *a) {
  int rc;
  if ((rc = accept_updated(s, t, h, fused, a))) return rc;
  if (-s->gap > TOO_DEEP) {
    s->fail_t = t;
    s->fail_value = -s->gap;
    return SM_TOO_DEEP;
  }
  return 0;
}

static int settle(sm_sim *s, double t, double h, int fused, accepted *a) {
  int rc;
  if ((rc = sm_check_state(s, t))) return rc;
  if (update(s, s->x, s->fric, fused, t, h, a)) return SM_EVAL_FAILED;
  return settle_updated(s, t, h, fused, a);
}

static double monotonic_ns(void) {
  struct timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return 1e9 * (double)now.tv_sec + (double)now.tv_nsec;
}

/* Real time: close the last sample's compute time, sleep to sample k's absolute deadline, record the lateness. */
static void pace(sm_sim *s, long long k) {
  double deadline, now = monotonic_ns();
  struct timespec at;
  if (s->rt_t0 == 0.0) {
    s->rt_t0 = now;
#ifdef __linux__
    prctl(PR_SET_TIMERSLACK, 1UL); /* wake at the deadline, not up to 50 µs after it (the default slack) */
#endif
  }
  if (k > 0) s->rec_compute[k - 1] = 1e-9 * (now - s->rt_wake);
  deadline = s->rt_t0 + 1e9 * (double)k * s->h_s;
  at.tv_sec = (time_t)(deadline / 1e9);
  at.tv_nsec = (long)(deadline - 1e9 * (double)at.tv_sec);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, NULL) == EINTR) {
  }
  s->rt_wake = monotonic_ns();
  s->rec_late[k] = 1e-9 * (s->rt_wake - deadline);
}

void sm_run_done(sm_sim *s, long long k) {
  if (s->realtime) s->rec_compute[k] = 1e-9 * (monotonic_ns() - s->rt_wake);
}

int sm_take_command(sm_sim *s, double t, const double *cstate, const double *raw) {
  int rc;
  if (s->cstate[CS_EXHAUSTED] == 0.0 && cstate[CS_EXHAUSTED] != 0.0 &&
      (rc = event(s, t, EV_EXHAUSTED, (long long)cstate[CS_EXHAUSTED])))
    return rc;
  memcpy(s->cstate, cstate, NCS * sizeof(double));
  if ((rc = sm_apply_command(s, raw, t))) return rc;
  if ((long long)s->cstate[CS_PHASE] != s->phase) {
    s->phase = (long long)s->cstate[CS_PHASE];
    if ((rc = event(s, t, EV_PHASE, s->phase))) return rc;
  }
  return 0;
}

enum { GO_ON = 100 }; /* a sample's steps: carry on (not a status) */

/* Sample k's start: paced in real time, the sensor's error at k added to the sum the controller averages. */
void sm_sample_start(sm_sim *s, long long k) {
  double offset[6];
  int i;
  if (s->realtime) pace(s, k);
  sm_sensor_offset(s->noise_seed, k, s->sensor_std, s->sensor_bias, offset);
  for (i = 0; i < 6; ++i) s->sensor_sum[i] += offset[i];
}

/* Sample k after its start is settled (a): record; at a control sample the averaged reading and, with the
 * paper's controller, its command; the first substep begun.  GO_ON, SM_DONE, SM_NEED_COMMAND or an error. */
static int sample_end(sm_sim *s, long long k, double t, double h, int control_sample, const accepted *a) {
  int i, rc;
  record(s, k);
  if (k == s->n_samples) {
    sm_run_done(s, k);
    return SM_DONE;
  }
  if (!control_sample) {
    for (i = 0; i < 6; ++i) s->sensor_sum[i] += s->reading[i];
    return (rc = begin_substep(s, h, NULL)) ? rc : GO_ON;
  }
  {
    const double scale = average_weight(s);
    for (i = 0; i < 6; ++i) s->average[i] = (s->sensor_sum[i] + s->reading[i]) * scale;
  }
  memset(s->sensor_sum, 0, sizeof s->sensor_sum);
  if (s->external) return SM_NEED_COMMAND;
  if ((rc = sm_take_command(s, t, a->cstate, a->raw))) return rc;
  return (rc = begin_substep(s, h, a->x_next)) ? rc : GO_ON;
}

static int control_sample_at(const sm_sim *s, long long k) { return k % s->per_ctrl == 0 && k < s->n_samples; }

/* Run samples s->k .. n_samples.  Returns SM_DONE, SM_NEED_COMMAND (external controller: the averaged
 * reading is in s->average; put the command in s->raw, set s->resume = 1 and call again) or an error. */
int sm_run(sm_sim *s) {
  const double h = s->n_sub >= 1 ? s->h_s / (double)s->n_sub : 0.0;
  accepted a;
  if (!sm_horizon_ok(s)) return SM_BAD_SETUP;
  for (;;) {
    const long long k = s->k;
    const double t = (double)k * s->h_s;
    const int control_sample = control_sample_at(s, k);
    int rc;
    if (s->interrupt) return SM_INTERRUPTED; /* checked once a sample: at most a sample's substeps late */
    if (s->resume) {
      s->resume = 0;
      if ((rc = sm_apply_command(s, s->raw, t)) || (rc = begin_substep(s, h, NULL))) return rc;
    } else {
      sm_sample_start(s, k);
      if ((rc = settle(s, t, h, control_sample && !s->external, &a))) return rc;
      if ((rc = sample_end(s, k, t, h, control_sample, &a)) != GO_ON) return rc;
    }
    if ((rc = finish_period(s, t, h, &a))) return rc;
  }
}

/* ---- Runs over SIMD lanes: SM_LANES runs' periods, substeps and contact updates each in one call of the
 * generated *_lanes_aligned functions (derive/lanes.py); every other step per run, as sm_run does it. */

int sm_lanes(void) { return SM_LANES; }

/* Whether sm_run_lanes can take s: the paper's controller, aligned geometry, a control sample at each sensor
 * sample, no real-time pacing (else sm_run). */
static int lane_ready(const sm_sim *s) {
  return !s->external && s->aligned && s->per_ctrl == 1 && !s->realtime && !s->resume;
}

/* One argument or result of a lanes function: element j for lane l at v[j * SM_LANES + l]. */
typedef struct {
  double *v;
  int n;
} lane_vec;

/* The next n elements of the block at *cursor, for every lane. */
static lane_vec lane_take(double **cursor, int n) {
  lane_vec out = {*cursor, n};
  *cursor += (size_t)n * SM_LANES;
  return out;
}

static void lane_put(lane_vec dst, int l, const double *src) {
  int j;
  for (j = 0; j < dst.n; ++j) dst.v[j * SM_LANES + l] = src[j];
}

static void lane_get(double *dst, lane_vec src, int l) {
  int j;
  for (j = 0; j < src.n; ++j) dst[j] = src.v[j * SM_LANES + l];
}

typedef struct { /* the lanes functions' arguments and results, by name */
  lane_vec x, fric, cstate, sum, scale, t, p, surface, control, h, u, wrench;
  lane_vec o_fric, o_wrench, o_reading, o_gap, o_foot, o_stop, o_cstate, o_raw, o_x;
} lane_io;

static void lane_scatter_update(accepted *a, const lane_io *io, int l) {
  lane_get(a->fric, io->o_fric, l);
  lane_get(a->wrench, io->o_wrench, l);
  lane_get(a->reading, io->o_reading, l);
  lane_get(&a->gap, io->o_gap, l);
  lane_get(a->foot, io->o_foot, l);
  lane_get(a->stop_depth, io->o_stop, l);
}

/* Run up to SM_LANES runs, all with the same substeps per sample, to their ends together; status[i] is each
 * one's outcome as sm_run returns it (SM_DONE or an error).  n_p, n_surface, n_control: the lengths of p,
 * surface and control. */
int sm_run_lanes(sm_sim **sims, int n, int n_p, int n_surface, int n_control, int *status) {
  enum { RUNNING = -1000 };
  lane_io io;
  accepted a;
  int i, l, active = 0, rc, n_sub;
  double *block, *cursor;
  size_t total;
  if (n < 1 || n > SM_LANES) return SM_EVAL_FAILED;
  for (i = 0; i < n; ++i)
    if (!sm_horizon_ok(sims[i]) || sims[i]->n_sub != sims[0]->n_sub) return SM_BAD_SETUP;
  n_sub = (int)sims[0]->n_sub;
  /* every argument and result in one block, in the order they are taken below */
  total = (size_t)(NX + NFRIC + NCS + 6 + 1 + 1 + n_p + n_surface + n_control + 1 + 5 + 6) +
          (size_t)(NFRIC + 6 + 6 + 1 + 6 + NSTOPS + NCS + 5 + NX);
  block = calloc(total * SM_LANES, sizeof(double));
  if (block == NULL) return SM_EVAL_FAILED;
  cursor = block;
  io.x = lane_take(&cursor, NX), io.fric = lane_take(&cursor, NFRIC), io.cstate = lane_take(&cursor, NCS);
  io.sum = lane_take(&cursor, 6), io.scale = lane_take(&cursor, 1), io.t = lane_take(&cursor, 1);
  io.p = lane_take(&cursor, n_p), io.surface = lane_take(&cursor, n_surface);
  io.control = lane_take(&cursor, n_control), io.h = lane_take(&cursor, 1), io.u = lane_take(&cursor, 5);
  io.wrench = lane_take(&cursor, 6), io.o_fric = lane_take(&cursor, NFRIC), io.o_wrench = lane_take(&cursor, 6);
  io.o_reading = lane_take(&cursor, 6), io.o_gap = lane_take(&cursor, 1), io.o_foot = lane_take(&cursor, 6);
  io.o_stop = lane_take(&cursor, NSTOPS), io.o_cstate = lane_take(&cursor, NCS), io.o_raw = lane_take(&cursor, 5);
  io.o_x = lane_take(&cursor, NX);
  if (cursor != block + total * SM_LANES) { /* the sum above and the takes disagree: a bug, not a run's failure */
    free(block);
    return SM_EVAL_FAILED;
  }
  for (l = 0; l < SM_LANES; ++l) { /* idle lanes compute a copy of lane 0: finite, and never read */
    sm_sim *s = sims[l < n ? l : 0];
    const double h = s->h_s / (double)s->n_sub;
    lane_put(io.p, l, s->p);
    lane_put(io.surface, l, s->surface);
    lane_put(io.control, l, s->control);
    lane_put(io.h, l, &h);
    lane_put(io.x, l, s->x);
    lane_put(io.fric, l, s->fric);
  }
  for (l = 0; l < n; ++l) {
    status[l] = lane_ready(sims[l]) && sims[l]->n_sub == n_sub ? RUNNING : SM_EVAL_FAILED;
    active += status[l] == RUNNING;
  }
#define LANE_STOP(rc_)  \
  do {                  \
    status[l] = (rc_);  \
    active--;           \
  } while (0)
  while (active > 0) {
    for (l = 0; l < n; ++l) { /* each run's sample start; its period's inputs into its lane */
      sm_sim *s = sims[l];
      const double t = (double)s->k * s->h_s, h = s->h_s / (double)s->n_sub, scale = average_weight(s);
      if (status[l] != RUNNING) continue;
      if (s->interrupt) {
        LANE_STOP(SM_INTERRUPTED);
        continue;
      }
      if (s->k == s->n_samples) { /* the last sample, without the controller: the run ends (SM_DONE) */
        sm_sample_start(s, s->k);
        if ((rc = settle(s, t, h, 0, &a)) == 0) rc = sample_end(s, s->k, t, h, 0, &a);
        LANE_STOP(rc);
        continue;
      }
      if ((rc = sm_check_state(s, t))) {
        LANE_STOP(rc);
        continue;
      }
      sm_sample_start(s, s->k);
      lane_put(io.x, l, s->x);
      lane_put(io.fric, l, s->fric);
      lane_put(io.cstate, l, s->cstate);
      lane_put(io.sum, l, s->sensor_sum);
      lane_put(io.scale, l, &scale);
      lane_put(io.t, l, &t);
    }
    if (active == 0) break;
    {
      const double *arg[] = {io.x.v, io.fric.v, io.cstate.v, io.sum.v, io.scale.v, io.t.v, io.p.v, io.surface.v,
                             io.control.v, io.h.v};
      double *res[] = {io.o_fric.v, io.o_wrench.v, io.o_reading.v, io.o_gap.v, io.o_foot.v, io.o_stop.v,
                       io.o_cstate.v, io.o_raw.v, io.o_x.v};
      closed_loop_period_lanes_aligned(arg, res);
    }
    for (l = 0; l < n; ++l) { /* each run's accept, record, command and first substep from its lane */
      sm_sim *s = sims[l];
      const double t = (double)s->k * s->h_s, h = s->h_s / (double)s->n_sub;
      if (status[l] != RUNNING) continue;
      lane_scatter_update(&a, &io, l);
      lane_get(a.cstate, io.o_cstate, l);
      lane_get(a.raw, io.o_raw, l);
      lane_get(a.x_next, io.o_x, l);
      if ((rc = settle_updated(s, t, h, 1, &a)) == 0) rc = sample_end(s, s->k, t, h, 1, &a);
      if (rc != GO_ON) LANE_STOP(rc);
    }
    for (i = 1; i < n_sub; ++i) { /* the sample's further substeps: a contact update, then a substep */
      for (l = 0; l < n; ++l)
        if (status[l] == RUNNING) {
          lane_put(io.x, l, sims[l]->x);
          lane_put(io.fric, l, sims[l]->fric);
        }
      {
        const double *arg[] = {io.x.v, io.fric.v, io.p.v, io.surface.v};
        double *res[] = {io.o_fric.v, io.o_wrench.v, io.o_reading.v, io.o_gap.v, io.o_foot.v, io.o_stop.v};
        contact_update_lanes_aligned(arg, res);
      }
      for (l = 0; l < n; ++l) {
        sm_sim *s = sims[l];
        const double h = s->h_s / (double)s->n_sub, t = (double)s->k * s->h_s + i * h;
        if (status[l] != RUNNING) continue;
        lane_scatter_update(&a, &io, l);
        if ((rc = accept_updated(s, t, h, 0, &a))) {
          LANE_STOP(rc);
          continue;
        }
        lane_put(io.x, l, s->x);
        lane_put(io.fric, l, s->fric);
        lane_put(io.u, l, s->u);
        lane_put(io.wrench, l, s->wrench);
      }
      {
        const double *arg[] = {io.x.v, io.fric.v, io.u.v, io.p.v, io.surface.v, io.h.v, io.wrench.v};
        double *res[] = {io.o_x.v};
        closed_loop_substep_lanes_aligned(arg, res);
      }
      for (l = 0; l < n; ++l)
        if (status[l] == RUNNING) {
          double x_next[NX];
          lane_get(x_next, io.o_x, l);
          begin_substep(sims[l], sims[l]->h_s / (double)sims[l]->n_sub, x_next);
        }
    }
    for (l = 0; l < n; ++l)
      if (status[l] == RUNNING) sims[l]->k++;
  }
#undef LANE_STOP
  free(block);
  return 0;
}

/* ---- The plant alone (sm_plant.h): the same steps, driven by a caller's commands, one sensor period a call. */

int sm_plant_start(sm_sim *s) {
  accepted a;
  int rc;
  if ((rc = sm_start(s))) return rc;
  return settle(s, 0.0, s->h_s / (double)s->n_sub, 0, &a);
}

int sm_plant_step(sm_sim *s, const double *command) {
  const double h = s->n_sub >= 1 ? s->h_s / (double)s->n_sub : 0.0, t = (double)s->k * s->h_s;
  accepted a;
  int rc;
  if (!sm_setup_ok(s)) return SM_BAD_SETUP;
  if ((rc = sm_apply_command(s, command, t)) || (rc = begin_substep(s, h, NULL)) || (rc = finish_period(s, t, h, &a)))
    return rc;
  return settle(s, (double)s->k * s->h_s, h, 0, &a);
}

int sm_table_step(sm_sim *s, const double *command, const double *reading) {
  const double h = s->n_sub >= 1 ? s->h_s / (double)s->n_sub : 0.0, t = (double)s->k * s->h_s;
  double x_next[NX];
  int i, rc;
  if (!sm_setup_ok(s)) return SM_BAD_SETUP;
  if ((rc = sm_apply_command(s, command, t))) return rc;
  for (i = 0; i < s->n_sub; ++i) {
    const double *arg[SZ_ARG] = {s->x, s->u, reading, s->p, &h};
    double *res[SZ_RES] = {x_next};
    if ((s->aligned ? table_substep_aligned : table_substep)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
    memcpy(s->x, x_next, sizeof x_next);
  }
  s->k++;
  memcpy(s->reading, reading, sizeof s->reading);
  return sm_check_state(s, (double)s->k * s->h_s);
}
