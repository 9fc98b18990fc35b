/* The compliant model's steps (compliant_steps.h): a substep, the contact update, a substep's end accepted
 * (touchdowns and lift-offs located in it by bisection, stick/slip and end-stop events), a sample settled,
 * recorded and ended.  The compliant loop (compliant_loop.c), the lanes (lanes.c) and the plant alone
 * (plant_api.c) are made of them.  Not generated: written by hand.
 */
#include <math.h>
#include <string.h>

#include "compliant_steps.h"

/* The general functions, or those of the aligned geometry (derive/closed_loop.py's ALIGNED_GEOMETRY). */
/* wrench: the surface's wrench at (x, fric), from the contact update there (the first RK4 stage reuses it). */
static int substep(sm_sim *s, const double *x, const double *fric, const double *wrench, double h, double *x_out) {
  const double *arg[SZ_ARG] = {x, fric, s->u, s->model->p, s->model->surface, &h, wrench};
  double *res[SZ_RES] = {x_out};
  return (s->model->aligned ? closed_loop_substep_aligned : closed_loop_substep)(arg, res, s->iw, s->w, 0);
}

/* The weight of each sensor sample in the average a control sample sees (the first sample stands alone). */
double sm_average_weight(const sm_sim *s) { return s->k == 0 ? 1.0 : 1.0 / (double)s->model->per_ctrl; }

static int update(sm_sim *s, const double *x, const double *fric, int with_control, double t, double h,
                  accepted *out) {
  if (with_control) {
    const double scale = sm_average_weight(s);
    const double *arg[SZ_ARG] = {x, fric, s->cstate, s->sensor_sum, &scale, &t, s->model->p, s->model->surface, s->model->control, &h};
    double *res[SZ_RES] = {out->fric,       out->wrench, out->reading, &out->gap,   out->foot,
                      out->stop_depth, out->cstate, out->raw,     out->x_next};
    return (s->model->aligned ? closed_loop_period_aligned : closed_loop_period)(arg, res, s->iw, s->w, 0);
  } else {
    const double *arg[SZ_ARG] = {x, fric, s->model->p, s->model->surface};
    double *res[SZ_RES] = {out->fric, out->wrench, out->reading, &out->gap, out->foot, out->stop_depth};
    return (s->model->aligned ? contact_update_aligned : contact_update)(arg, res, s->iw, s->w, 0);
  }
}

static int event(sm_sim *s, double t, long long kind, long long detail) {
  return sm_event_value(s, t, kind, detail, 0.0);
}

/* Ask for the lines of a record's row AHEAD samples on, to be written: a run's records are megabytes that no
 * cache holds, each a stream of rows, and a store to a line not in cache waits for it (the lanes write 8 runs'
 * 6 records at once, 48 streams).  A hint only: no value changes. */
enum { AHEAD = 4 };
static void prefetch_row(const void *rec, long long row_bytes, long long k) {
  const char *at = (const char *)rec + row_bytes * (k + AHEAD);
  long long b;
  for (b = 0; b < row_bytes; b += 64) __builtin_prefetch(at + b, 1, 3);
  __builtin_prefetch(at + row_bytes - 1, 1, 3);
}

static void record(sm_sim *s, long long k) {
  double touching = 0.0, slipping = 0.0, slid = 0.0;
  int i;
  if (k + AHEAD <= s->model->n_samples) { /* a row of the records (n_samples + 1 of them) */
    prefetch_row(s->rec_x, NX * sizeof(double), k);
    prefetch_row(s->rec_u, 5 * sizeof(double), k);
    prefetch_row(s->rec_force, 3 * sizeof(double), k);
    prefetch_row(s->rec_foot, 6 * sizeof(double), k);
    prefetch_row(s->rec_fric, 3 * sizeof(double), k);
    prefetch_row(s->rec_flags, 2 * sizeof(long long), k);
  }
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
  /* The metrics' max_penetration, reduced here: s->gap is the lowest rim point's at the state just recorded,
   * so a run's records need no second pass over their poses (spacemanip.metrics.rigid_contact_checks). */
  if (-s->gap > s->depth_peak) s->depth_peak = -s->gap;
}

/* Accept the end of the pending substep (time t) from its contact update there (in a): after redoing the
 * substep split at a touchdown or lift-off inside it; the stick/slip events; the peak force. */
int sm_accept_updated(sm_sim *s, double t, double h, int with_control, accepted *a) {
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
    const double *n = s->model->surface;
    double push = n[0] * a->wrench[0] + n[1] * a->wrench[1] + n[2] * a->wrench[2];
    if (push > s->peak) s->peak = push;
  }
  return 0;
}

static int accept(sm_sim *s, double t, double h, int with_control, accepted *a) {
  if (update(s, s->x, s->fric, with_control, t, h, a)) return SM_EVAL_FAILED;
  return sm_accept_updated(s, t, h, with_control, a);
}

/* Start a substep from the accepted s->x: its end becomes the pending state. */
int sm_begin_substep(sm_sim *s, double h, const double *x_next) {
  memcpy(s->x_start, s->x, sizeof s->x);
  s->gap_start = s->gap;
  s->pending = 1;
  if (x_next) {
    memcpy(s->x, x_next, sizeof s->x);
    return 0;
  }
  return substep(s, s->x_start, s->fric, s->wrench, h, s->x) ? SM_EVAL_FAILED : 0;
}

/* The substeps of sample k after its first (begun already), each accepted; then k + 1. */
int sm_finish_period(sm_sim *s, double t, double h, accepted *a) {
  int i, rc;
  for (i = 1; i < s->model->n_sub; ++i) {
    if ((rc = accept(s, t + i * h, h, 0, a)) || (rc = sm_begin_substep(s, h, NULL))) return rc;
  }
  s->k++;
  return 0;
}

/* Sample k's start: the state checked, the pending substep accepted (with the controller when fused). */
int sm_settle_updated(sm_sim *s, double t, double h, int fused, accepted *a) {
  int rc;
  if ((rc = sm_accept_updated(s, t, h, fused, a))) return rc;
  if (-s->gap > TOO_DEEP) {
    s->fail_t = t;
    s->fail_value = -s->gap;
    return SM_TOO_DEEP;
  }
  return 0;
}

int sm_settle(sm_sim *s, double t, double h, int fused, accepted *a) {
  int rc;
  if ((rc = sm_check_state(s, t))) return rc;
  if (update(s, s->x, s->fric, fused, t, h, a)) return SM_EVAL_FAILED;
  return sm_settle_updated(s, t, h, fused, a);
}

/* Sample k after its start is settled (a): record; at a control sample the averaged reading and, with the
 * paper's controller, its command; the first substep begun.  GO_ON, SM_DONE, SM_NEED_COMMAND or an error. */
int sm_sample_end(sm_sim *s, long long k, double t, double h, int control_sample, const accepted *a) {
  int i, rc;
  record(s, k);
  if (k == s->model->n_samples) {
    sm_run_done(s, k);
    return SM_DONE;
  }
  if (!control_sample) {
    for (i = 0; i < 6; ++i) s->sensor_sum[i] += s->reading[i];
    return (rc = sm_begin_substep(s, h, NULL)) ? rc : GO_ON;
  }
  {
    const double scale = sm_average_weight(s);
    for (i = 0; i < 6; ++i) s->average[i] = (s->sensor_sum[i] + s->reading[i]) * scale;
  }
  memset(s->sensor_sum, 0, sizeof s->sensor_sum);
  if (s->model->external) return SM_NEED_COMMAND;
  if ((rc = sm_take_command(s, t, a->cstate, a->raw))) return rc;
  return (rc = sm_begin_substep(s, h, a->x_next)) ? rc : GO_ON;
}
