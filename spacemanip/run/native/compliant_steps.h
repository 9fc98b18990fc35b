/* The compliant model's steps (compliant_steps.c), of which the compliant loop (compliant_loop.c), the lanes
 * (lanes.c) and the plant alone (plant_api.c) are made.  Internal to the library. */
#ifndef SM_COMPLIANT_STEPS_H
#define SM_COMPLIANT_STEPS_H

#include "sm_driver.h"

/* The contact update at x; with control_out, also the controller and the first substep (closed_loop_period). */
typedef struct {
  double fric[NFRIC], wrench[6], reading[6], gap, foot[6], stop_depth[NSTOPS], cstate[NCS], raw[5], x_next[NX];
} accepted;

enum { GO_ON = 100 }; /* a sample's steps: carry on (not a status) */

/* The weight of each sensor sample in the average a control sample sees (the first sample stands alone). */
double sm_average_weight(const sm_sim *s);
/* Accept the end of the pending substep (time t) from its contact update there (in a): after redoing the
 * substep split at a touchdown or lift-off inside it; the stick/slip events; the peak force. */
int sm_accept_updated(sm_sim *s, double t, double h, int with_control, accepted *a);
/* Start a substep from the accepted s->x: its end (x_next, else one RK4 substep) becomes the pending state. */
int sm_begin_substep(sm_sim *s, double h, const double *x_next);
/* The substeps of sample k after its first (begun already), each accepted; then k + 1. */
int sm_finish_period(sm_sim *s, double t, double h, accepted *a);
/* Sample k's start: the pending substep accepted (with the controller when fused), from a's update / from an
 * update computed here after the state is checked. */
int sm_settle_updated(sm_sim *s, double t, double h, int fused, accepted *a);
int sm_settle(sm_sim *s, double t, double h, int fused, accepted *a);
/* Sample k after its start is settled (a): record; at a control sample the averaged reading and, with the
 * paper's controller, its command; the first substep begun.  GO_ON, SM_DONE, SM_NEED_COMMAND or an error. */
int sm_sample_end(sm_sim *s, long long k, double t, double h, int control_sample, const accepted *a);

#endif
