/* The steps both horizon drivers share (compliant_loop.c, lanes.c and plant_api.c through compliant_steps.c;
 * rigid_loop.c directly): a run's setup checked and started, the event log, the command saturated, the state
 * checked, the paper controller's sample taken, a sample's start.  Declared in sm_driver.h.
 * Not generated: written by hand.
 */
#include <math.h>
#include <string.h>

#include "sm_driver.h"

int sm_event_value(sm_sim *s, double t, long long kind, long long detail, double value) {
  if (s->n_events >= s->model->max_events) return SM_EVENTS_FULL;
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
  return s->model->n_sub >= 1 && s->model->n_samples >= 0 && s->model->max_events >= 0 && s->model->h_s > 0.0 && isfinite(s->model->h_s);
}

int sm_horizon_ok(const sm_sim *s) { return sm_setup_ok(s) && s->model->per_ctrl >= 1; }

int sm_start(sm_sim *s) {
  if (!sm_setup_ok(s)) return SM_BAD_SETUP;
  s->k = 0;
  s->resume = 0;
  s->pending = 0;
  s->n_events = 0;
  s->peak = 0.0;
  s->depth_peak = 0.0;
  memset(s->sensor_sum, 0, sizeof s->sensor_sum);
  memset(s->stop_depth, 0, sizeof s->stop_depth);
  memset(s->stop_peak, 0, sizeof s->stop_peak);
  return 0;
}

int sm_apply_command(sm_sim *s, const double *raw, double t) {
  int i;
  s->saturated = 0;
  for (i = 0; i < 5; ++i) {
    double r = raw[i], lim = s->model->limits[i];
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

/* Sample k's start: paced in real time, the sensor's error at k added to the sum the controller averages. */
void sm_sample_start(sm_sim *s, long long k) {
  if (s->model->realtime) sm_pace(s, k);
  sm_sensor_add(s->model->noise_seed, k, s->model->sensor_std, s->model->sensor_bias, s->sensor_sum);
}
