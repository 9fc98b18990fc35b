/* The drivers' own state, sm_sim: what a run was set up with, where it stands, its records and events, the
 * rigid model's contact mode and the real-time pacing.  Owned by the run time (spacemanip/native/), written by
 * hand; its ctypes face is spacemanip.native.Sim, checked field by field against sm_sim_field at load
 * (spacemanip.native.check_struct).  The vector sizes (NX, NFRIC, NCS, NSTOPS) are the generated code's, from
 * closed_loop_layout.h (make derive).  A field added here is added to Sim and to sm_sim.c's table. */
#ifndef SM_SIM_H
#define SM_SIM_H

#include "closed_loop_layout.h"

typedef struct {
  /* set once */
  long long n_samples, per_ctrl, n_sub, external, max_events, aligned;
  double h_s;
  const double *p, *surface, *control;
  double limits[5];
  /* the run's state */
  long long k, resume, saturated, phase, n_events, pending;
  volatile long long interrupt; /* set from another thread (Ctrl-C): the run stops at the next sample */
  double x[NX];                 /* the end of the pending substep */
  double fric[NFRIC];
  double cstate[NCS];
  double u[5];
  double raw[5];
  double x_start[NX]; /* the pending substep's start (accepted) */
  double gap_start;   /* and the lowest rim point's gap there */
  double reading[6], wrench[6], sensor_sum[6], average[6], foot[6];
  double sensor_std[6];  /* the force sensor's white noise: std of each of [force (3), torque (3)] */
  double sensor_bias[6]; /* and its bias */
  long long noise_seed;  /* the noise is a pure function of (noise_seed, sample, component) */
  double stop_depth[NSTOPS]; /* each joint's depth past its travel, now */
  double stop_peak[NSTOPS];  /* and the most of the run */
  double gap, peak, fail_t, fail_value;
  double depth_peak; /* the deepest the lowest rim point went below the surface at a recorded sample (compliant) */
  /* the records, one row per sample (spacemanip.native.RECORDS), and the event log */
  double *rec_x, *rec_u, *rec_force, *rec_fric, *rec_foot;
  long long *rec_flags;
  double *event_t;
  long long *event_kind, *event_detail;
  double *event_value;
  /* The rigid model (rigid_loop.c): its constants (RIGID_LAYOUT) and the foot's contact mode. */
  const double *rigid;
  long long contact_mode, contact_point, contact_other, sliding;
  long long held[NSTOPS]; /* per joint: +1 held at its upper stop, -1 at its lower, 0 free */
  double anchor[3];
  double anchor_rotation[9];
  double slide_direction[3];
  double slid_total;
  long long time_steps; /* steps taken by the rim's time-stepping complementarity (Painlevé's paradox) */
  /* >= 1: the foot rests on rim points the event-driven modes cannot hold (rigid_loop.c's time steps), 1 + the
   * samples in a row its line would hold; -(1 + N_RIM i + j): the last impact lifted rim point i for its
   * neighbour j (rocking once each way about a side rests) */
  long long resting;
  /* Real time (pacing.c): each sample starts at its absolute deadline rt_t0 + k h_s (CLOCK_MONOTONIC, ns);
   * recorded per sample: how late it woke, and the compute time from its wake-up to the next sample's. */
  long long realtime;
  double rt_t0;
  double rt_wake;
  double *rec_late, *rec_compute;
  casadi_int *iw; /* work vectors of the generated functions */
  double *w;
} sm_sim;

/* sizeof(sm_sim), and field i's name, offset and size (NULL past the last): what the ctypes face checks. */
long long sm_struct_size(void);
const char *sm_sim_field(long long i, long long *offset, long long *size);

#endif
