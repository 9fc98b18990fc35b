/* steps.c: a run's setup checked and started, the event log, the command saturated, the state checked, the paper
 * controller's sample taken, a sample's start.
 * sources: steps.c rng.c pacing.c */
#include <string.h>

#include "sm_driver.h"
#include "check.h"

enum { MAX_EVENTS = 4 };
static sm_model m;
static sm_sim s;
static double event_t[MAX_EVENTS], event_value[MAX_EVENTS];
static long long event_kind[MAX_EVENTS], event_detail[MAX_EVENTS];

static void fresh(void) {
  static const double limits[5] = {1.0, 2.0, 3.0, 4.0, 5.0};
  memset(&m, 0, sizeof m);
  memset(&s, 0, sizeof s);
  m.n_samples = 10, m.per_ctrl = 1, m.n_sub = 4, m.max_events = MAX_EVENTS, m.h_s = 1e-3;
  memcpy(m.limits, limits, sizeof limits);
  s.model = &m;
  s.event_t = event_t, s.event_kind = event_kind, s.event_detail = event_detail, s.event_value = event_value;
}

static void setup(void) {
  const double bad_h[] = {0.0, -1e-3, NAN, INFINITY};
  size_t i;
  fresh();
  CHECK(sm_setup_ok(&s) && sm_horizon_ok(&s));
  for (i = 0; i < sizeof bad_h / sizeof bad_h[0]; ++i) {
    fresh();
    m.h_s = bad_h[i];
    CHECK(!sm_setup_ok(&s) && sm_start(&s) == SM_BAD_SETUP);
  }
  fresh();
  m.n_sub = 0;
  CHECK(!sm_setup_ok(&s));
  fresh();
  m.n_samples = -1;
  CHECK(!sm_setup_ok(&s));
  fresh();
  m.max_events = -1;
  CHECK(!sm_setup_ok(&s));
  fresh();
  m.n_samples = 0;
  m.max_events = 0;
  CHECK(sm_setup_ok(&s)); /* empty is allowed */
  fresh();
  m.per_ctrl = 0;
  CHECK(sm_setup_ok(&s) && !sm_horizon_ok(&s)); /* the plant API has no control period */
}

static void start(void) {
  fresh();
  s.k = 7, s.resume = 1, s.pending = 1, s.n_events = 3, s.peak = 2.0, s.depth_peak = 1e-3;
  s.sensor_sum[2] = 1.0, s.stop_depth[0] = 1.0, s.stop_peak[NSTOPS - 1] = 1.0, s.x[0] = 0.25;
  CHECK(sm_start(&s) == 0);
  CHECK(s.k == 0 && s.resume == 0 && s.pending == 0 && s.n_events == 0 && s.peak == 0.0 && s.depth_peak == 0.0);
  CHECK(s.sensor_sum[2] == 0.0 && s.stop_depth[0] == 0.0 && s.stop_peak[NSTOPS - 1] == 0.0);
  CHECK(s.x[0] == 0.25); /* the state is the caller's */
}

static void event_log(void) {
  int i;
  fresh();
  for (i = 0; i < MAX_EVENTS; ++i) CHECK(sm_event_value(&s, 0.5 * i, EV_SLIP, i, 10.0 + i) == 0);
  CHECK(sm_event_value(&s, 9.0, EV_STICK, 9, 9.0) == SM_EVENTS_FULL);
  CHECK(s.n_events == MAX_EVENTS);
  CHECK(event_t[3] == 1.5 && event_kind[3] == EV_SLIP && event_detail[3] == 3 && event_value[3] == 13.0);
  fresh();
  s.event_value = NULL; /* optional: a plant caller may leave it out */
  CHECK(sm_event_value(&s, 1.0, EV_TOUCHDOWN, 2, 5.0) == 0 && s.n_events == 1 && event_detail[0] == 2);
}

static void command(void) {
  const double within[5] = {0.5, -2.0, 3.0, 0.0, -4.999};
  const double beyond[5] = {0.5, -3.0, 3.0, 4.0000001, -50.0}, saturated[5] = {0.5, -2.0, 3.0, 4.0, -5.0};
  double bad[5] = {0.0, 0.0, 0.0, 0.0, 0.0};
  int i;
  fresh();
  CHECK(sm_apply_command(&s, within, 0.0) == 0 && s.saturated == 0);
  for (i = 0; i < 5; ++i) CHECK(s.u[i] == within[i]);
  CHECK(sm_apply_command(&s, beyond, 0.0) == 0 && s.saturated == 1);
  for (i = 0; i < 5; ++i) CHECK(s.u[i] == saturated[i]);
  bad[3] = NAN;
  CHECK(sm_apply_command(&s, bad, 0.25) == SM_BAD_COMMAND && s.fail_t == 0.25 && isnan(s.fail_value));
  bad[3] = -INFINITY;
  CHECK(sm_apply_command(&s, bad, 0.5) == SM_BAD_COMMAND && s.fail_value == -INFINITY);
}

static void state(void) {
  fresh();
  s.x[0] = 1e6; /* a far position is not a divergence: only the rates are bounded */
  CHECK(sm_check_state(&s, 0.0) == 0);
  s.x[X_Z + NZ - 1] = -2.0 * DIVERGED_SPEED;
  CHECK(sm_check_state(&s, 0.125) == SM_DIVERGED && s.fail_t == 0.125 && s.fail_value == 2.0 * DIVERGED_SPEED);
  fresh();
  s.x[NX - 1] = NAN; /* the impulse too must be finite */
  CHECK(sm_check_state(&s, 0.0) == SM_DIVERGED && isnan(s.fail_value));
  fresh();
  s.x[X_Z] = DIVERGED_SPEED; /* at the bound, not past it */
  CHECK(sm_check_state(&s, 0.0) == 0);
}

static void controller_sample(void) {
  const double raw[5] = {0.0, 0.0, 0.0, 10.0, 0.0};
  double next[NCS] = {0};
  fresh();
  next[CS_PHASE] = 2.0;
  CHECK(sm_take_command(&s, 0.1, next, raw) == 0);
  CHECK(s.phase == 2 && s.n_events == 1 && event_kind[0] == EV_PHASE && event_detail[0] == 2 && event_t[0] == 0.1);
  CHECK(s.u[3] == 4.0 && s.saturated == 1 && s.cstate[CS_PHASE] == 2.0);
  next[CS_EXHAUSTED] = 1.0; /* the travel exhausted: logged once, when it happens */
  CHECK(sm_take_command(&s, 0.2, next, raw) == 0 && s.n_events == 2 && event_kind[1] == EV_EXHAUSTED);
  CHECK(event_detail[1] == 1);
  CHECK(sm_take_command(&s, 0.3, next, raw) == 0 && s.n_events == 2);
}

static void sample_start(void) {
  double offset[6];
  int j;
  fresh();
  for (j = 0; j < 6; ++j) m.sensor_std[j] = 0.1 * (j + 1), m.sensor_bias[j] = -0.01 * j;
  m.noise_seed = 11;
  sm_sample_start(&s, 5); /* not paced: no pacing records are touched (they are NULL) */
  sm_sensor_offset(11, 5, m.sensor_std, m.sensor_bias, offset);
  for (j = 0; j < 6; ++j) CHECK(s.sensor_sum[j] == offset[j]);
}

int main(void) {
  setup();
  start();
  event_log();
  command();
  state();
  controller_sample();
  sample_start();
  return report();
}
