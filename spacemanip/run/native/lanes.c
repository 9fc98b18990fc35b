/* Runs over SIMD lanes: SM_LANES runs' periods, substeps and contact updates each in one call of the
 * generated *_lanes_aligned functions (derive/lanes.py; a variant's build maps them to its own, e.g. the
 * gimbal's *_lanes_aligned_axes2, in closed_loop_layout.h); every other step per run, as sm_run does it
 * (compliant_steps.c).  Not generated: written by hand.
 */
#include <stdlib.h>
#include <string.h>

#include "compliant_steps.h"

int sm_lanes(void) { return SM_LANES; }

/* Whether sm_run_lanes can take s: the paper's controller, aligned geometry, a control sample at each sensor
 * sample, no real-time pacing (else sm_run). */
static int lane_ready(const sm_sim *s) {
  return !s->model->external && s->model->aligned && s->model->per_ctrl == 1 && !s->model->realtime && !s->resume;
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

/* Run up to SM_LANES runs to their ends together; status[i] is each one's outcome as sm_run returns it (SM_DONE
 * or an error).  The runs may differ in their RK4 substeps per sample: each lane has its own substep length, and
 * a sample's substep calls go on for the most substeps of the group, a lane with fewer sitting out the calls
 * past its own (its inputs stay a state of its own, finite; its results are not read).  n_p, n_surface,
 * n_control: the lengths of p, surface and control. */
int sm_run_lanes(sm_sim **sims, int n, int n_p, int n_surface, int n_control, int *status) {
  enum { RUNNING = -1000 };
  lane_io io;
  accepted a;
  double h_sub[SM_LANES]; /* each run's substep length, once: a division not made at every sample */
  int i, l, active = 0, rc, n_sub;
  double *block, *cursor;
  size_t total;
  if (n < 1 || n > SM_LANES) return SM_EVAL_FAILED;
  for (i = 0, n_sub = 1; i < n; ++i) {
    if (!sm_horizon_ok(sims[i])) return SM_BAD_SETUP;
    if (sims[i]->model->n_sub > n_sub) n_sub = (int)sims[i]->model->n_sub;
  }
  /* every argument and result in one block, in the order they are taken below */
  total = (size_t)(NX + NFRIC + NCS + 6 + 1 + 1 + n_p + n_surface + n_control + 1 + 5 + 6) +
          (size_t)(NFRIC + 6 + 6 + 1 + 6 + NSTOPS + NCS + 5 + NX);
  /* each element's SM_LANES doubles one 64-byte cache line (the vector the lanes functions load and store
   * whole): none split across two lines */
  block = aligned_alloc(64, total * SM_LANES * sizeof(double));
  if (block == NULL) return SM_EVAL_FAILED;
  memset(block, 0, total * SM_LANES * sizeof(double));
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
    const double h = s->model->h_s / (double)s->model->n_sub;
    lane_put(io.p, l, s->model->p);
    lane_put(io.surface, l, s->model->surface);
    lane_put(io.control, l, s->model->control);
    lane_put(io.h, l, &h);
    lane_put(io.x, l, s->x);
    lane_put(io.fric, l, s->fric);
  }
  for (l = 0; l < n; ++l) {
    h_sub[l] = sims[l]->model->h_s / (double)sims[l]->model->n_sub;
    status[l] = lane_ready(sims[l]) ? RUNNING : SM_EVAL_FAILED;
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
      const double h = h_sub[l];
      double t, scale;
      if (status[l] != RUNNING) continue;
      t = (double)s->k * s->model->h_s;
      scale = sm_average_weight(s);
      if (s->interrupt) {
        LANE_STOP(SM_INTERRUPTED);
        continue;
      }
      if (s->k == s->model->n_samples) { /* the last sample, without the controller: the run ends (SM_DONE) */
        sm_sample_start(s, s->k);
        if ((rc = sm_settle(s, t, h, 0, &a)) == 0) rc = sm_sample_end(s, s->k, t, h, 0, &a);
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
      const double t = (double)s->k * s->model->h_s, h = h_sub[l];
      if (status[l] != RUNNING) continue;
      lane_scatter_update(&a, &io, l);
      lane_get(a.cstate, io.o_cstate, l);
      lane_get(a.raw, io.o_raw, l);
      lane_get(a.x_next, io.o_x, l);
      if ((rc = sm_settle_updated(s, t, h, 1, &a)) == 0) rc = sm_sample_end(s, s->k, t, h, 1, &a);
      if (rc != GO_ON) LANE_STOP(rc);
    }
    for (i = 1; i < n_sub; ++i) { /* the sample's further substeps: a contact update, then a substep */
#define IN_SUBSTEP (status[l] == RUNNING && i < sims[l]->model->n_sub) /* lane l takes part in substep i */
      for (l = 0; l < n; ++l)
        if (IN_SUBSTEP) {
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
        const double h = h_sub[l], t = (double)s->k * s->model->h_s + i * h;
        if (!IN_SUBSTEP) continue;
        lane_scatter_update(&a, &io, l);
        if ((rc = sm_accept_updated(s, t, h, 0, &a))) {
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
        if (IN_SUBSTEP) {
          double x_next[NX];
          lane_get(x_next, io.o_x, l);
          sm_begin_substep(sims[l], h_sub[l], x_next);
        }
    }
    for (l = 0; l < n; ++l)
      if (status[l] == RUNNING) sims[l]->k++;
  }
#undef IN_SUBSTEP
#undef LANE_STOP
  free(block);
  return 0;
}
