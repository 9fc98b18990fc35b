/* The rigid contact model's horizon driver (rigid_contact.h describes the model): a sensor period as its stages,
 * the force sensor's reading, the records, and the run (sm_driver.h's sm_rigid_*). */
#include "rigid_contact.h"

/* One sensor period from s->x under s->u, as named stages: a resting foot's time steps, complementarity under
 * the new command, the event-driven step, and the modes at the period's end.  g: the geometry at the end; r: the
 * rates there under the mode vector `used`. */
static int advance(sm_sim *s, double t, foot_geometry *g, rates *r, double *used) {
  double x[NX], mode[NMODE], done = 0.0;
  int rc;
  memcpy(x, s->x, sizeof x);
  if ((rc = rc_rest_sample(s, t, x, g, r, used, &done)) || done >= 1.0) return rc;
  if (rc_holds_anything(s)) { /* the new command may make a multiplier pull: complementarity before the step */
    foot_geometry g0;
    rates r0;
    if ((rc = rc_geometry(s, x, &g0)) || (rc = rc_settle(s, x, &g0, t, &r0, mode))) return rc;
  }
  if ((rc = rc_event_step(s, t, x, done, g))) return rc;
  return rc_transition(s, s->x, g, t + s->model->h_s, r, used);
}

/* After a period at s->x: the sensor's reading (mean force over the period, the constraint's moment), the peak
 * push, the checks.  r: the rates at s->x under the mode now; impulse_before: x's surface impulse at its start. */
static int sense(sm_sim *s, const foot_geometry *g, const rates *r, const double *impulse_before, double t) {
  double force[3], lowest = g->gaps[0];
  int i, rc;
  const double push = dot3(s->model->surface + SURFACE_NORMAL, r->wrench);
  if (push > s->peak) s->peak = push;
  if ((rc = sm_check_state(s, t))) return rc;
  for (i = 1; i < NRIM; ++i) lowest = g->gaps[i] < lowest ? g->gaps[i] : lowest;
  if (-lowest > TOO_DEEP) {
    s->fail_t = t;
    s->fail_value = -lowest;
    return SM_TOO_DEEP;
  }
  s->gap = lowest;
  for (i = 0; i < 3; ++i) force[i] = (s->x[X_IMPULSE + i] - impulse_before[i]) / s->model->h_s;
  for (i = 0; i < 3; ++i) { /* R^T: the foot frame */
    s->reading[i] = g->R[i] * force[0] + g->R[3 + i] * force[1] + g->R[6 + i] * force[2];
    s->reading[3 + i] = g->R[i] * r->wrench[3] + g->R[3 + i] * r->wrench[4] + g->R[6 + i] * r->wrench[5];
    s->wrench[i] = force[i];
    s->wrench[3 + i] = r->wrench[3 + i];
    s->foot[i] = g->pos[i];
    s->foot[3 + i] = g->R[3 * i + 2]; /* the sole's normal */
  }
  return 0;
}

/* One period from s->x under the command held: advance, the rates under the mode that follows, the reading. */
static int period(sm_sim *s, double t) {
  double impulse_before[3], used[NMODE], now[NMODE];
  foot_geometry g;
  rates r;
  int rc;
  memcpy(impulse_before, s->x + X_IMPULSE, sizeof impulse_before);
  if ((rc = advance(s, t, &g, &r, used))) return rc;
  rc_mode_vector(s, now);
  if (memcmp(used, now, sizeof now) && (rc = rc_derivative(s, s->x, now, &r))) return rc; /* the mode changed */
  return sense(s, &g, &r, impulse_before, t + s->model->h_s);
}

static void record(sm_sim *s, long long k) {
  const long long touching = s->contact.mode == MODE_FLAT_CONTACT   ? NRIM
                             : s->contact.mode == MODE_LINE_CONTACT ? 2
                                                                    : s->contact.mode == MODE_EDGE_CONTACT;
  memcpy(s->rec_x + NX * k, s->x, sizeof s->x);
  memcpy(s->rec_u + 5 * k, s->u, sizeof s->u);
  memcpy(s->rec_force + 3 * k, s->wrench, 3 * sizeof(double));
  memcpy(s->rec_foot + 6 * k, s->foot, sizeof s->foot);
  s->rec_fric[3 * k] = (double)touching;
  s->rec_fric[3 * k + 1] = touching && s->contact.sliding;
  s->rec_fric[3 * k + 2] = s->contact.slid_total;
  s->rec_flags[2 * k] = s->saturated;
  s->rec_flags[2 * k + 1] = s->phase;
}

int sm_rigid_start(sm_sim *s) {
  double mode[NMODE], impulse_now[3];
  foot_geometry g;
  rates r;
  int rc;
  if ((rc = sm_start(s))) return rc;
  s->contact.slid_total = 0.0;
  s->contact.time_steps = 0;
  s->contact.resting = 0;
  memset(s->contact.held, 0, sizeof s->contact.held);
  rc_clear_contact(s);
  rc_mode_vector(s, mode);
  if ((rc = rc_geometry(s, s->x, &g)) || (rc = rc_derivative(s, s->x, mode, &r))) return rc;
  memcpy(impulse_now, s->x + X_IMPULSE, sizeof impulse_now); /* the reading's mean force is 0 before the first period */
  return sense(s, &g, &r, impulse_now, 0.0);
}

int sm_rigid_step(sm_sim *s, const double *command) {
  const double t = (double)s->k * s->model->h_s;
  int rc;
  if (!sm_setup_ok(s)) return SM_BAD_SETUP;
  if ((rc = sm_apply_command(s, command, t)) || (rc = period(s, t))) return rc;
  s->k++;
  return 0;
}

/* Samples s->k .. n_samples, as sm_run: the controller at its samples (the generated paper_control, or the caller's:
 * SM_NEED_COMMAND with the averaged reading in s->average; put the command in s->raw, set resume, call again). */
int sm_rigid_run(sm_sim *s) {
  if (!sm_horizon_ok(s)) return SM_BAD_SETUP; /* k % per_ctrl below */
  for (;;) {
    const long long k = s->k;
    const double t = (double)k * s->model->h_s;
    int i, rc;
    if (s->interrupt) return SM_INTERRUPTED;
    if (s->resume) {
      s->resume = 0;
      if ((rc = sm_apply_command(s, s->raw, t))) return rc;
    } else {
      sm_sample_start(s, k); /* paced (real time) before the sample is recorded, as sm_run does */
      record(s, k);
      if (k == s->model->n_samples) {
        sm_run_done(s, k);
        return SM_DONE;
      }
      for (i = 0; i < 6; ++i) s->sensor_sum[i] += s->reading[i];
      if (k % s->model->per_ctrl == 0) {
        const double count = k == 0 ? 1.0 : (double)s->model->per_ctrl;
        static const double loop[4] = {0.0, 0.0, 0.0, 0.0};
        double cstate[NCS], raw[5];
        for (i = 0; i < 6; ++i) s->average[i] = s->sensor_sum[i] / count;
        memset(s->sensor_sum, 0, sizeof s->sensor_sum);
        if (s->model->external) return SM_NEED_COMMAND;
        {
          const double *arg[SZ_ARG] = {s->cstate, &t, s->x, s->x + X_Z, s->average, s->model->control, s->model->p, loop};
          double *res[SZ_RES] = {cstate, raw};
          if ((s->model->aligned ? paper_control_aligned : paper_control)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
        }
        if ((rc = sm_take_command(s, t, cstate, raw))) return rc;
      }
    }
    if ((rc = period(s, t))) return rc;
    s->k++;
  }
}

