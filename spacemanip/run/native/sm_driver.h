/* The steps the horizon drivers share (steps.c; used by compliant_steps.c and rigid_loop.c), with the random
 * numbers (rng.h) and the pacing (pacing.h) they use.  Internal to the library: the plant's public API is
 * sm_plant.h. */
#ifndef SM_DRIVER_H
#define SM_DRIVER_H

#include "pacing.h"
#include "rng.h"
#include "sm_plant.h"

/* Whether the plant's counts and period are usable (n_sub >= 1; n_samples, max_events >= 0; h_s > 0), and a
 * horizon run's besides (per_ctrl >= 1). */
int sm_setup_ok(const sm_sim *s);
int sm_horizon_ok(const sm_sim *s);
/* A run's start: no sample done, no event, sums and peaks zero; SM_BAD_SETUP when !sm_setup_ok. */
int sm_start(sm_sim *s);
/* Log an event (its value: a rigid impact's impulse or a stop impact's speed); SM_EVENTS_FULL when full. */
int sm_event_value(sm_sim *s, double t, long long kind, long long detail, double value);
/* Saturate a controller's raw command into s->u (s->saturated); SM_BAD_COMMAND when not finite. */
int sm_apply_command(sm_sim *s, const double *raw, double t);
/* The paper controller's sample: its next state (an exhausted travel and a new phase logged) and its raw command
 * applied. */
int sm_take_command(sm_sim *s, double t, const double *cstate, const double *raw);
/* SM_DIVERGED when s->x is not finite or its rates exceed DIVERGED_SPEED. */
int sm_check_state(sm_sim *s, double t);
/* Sample k's start: paced in real time, the sensor's error at k added to s->sensor_sum. */
void sm_sample_start(sm_sim *s, long long k);

/* The rigid model's run, as sm_run: SM_DONE, SM_NEED_COMMAND (external controller) or an error. */
int sm_rigid_run(sm_sim *s);
/* The rigid plant alone: start at s->x (no contact, no stop held), then one sensor period per command. */
int sm_rigid_start(sm_sim *s);
int sm_rigid_step(sm_sim *s, const double *command);

#endif
