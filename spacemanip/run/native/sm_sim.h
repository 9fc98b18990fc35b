/* A run of the drivers as a model and its data (the split of MuJoCo's mjModel/mjData, Pinocchio's Model/Data):
 *
 *   sm_model         what a run is set up with: its sizes, period, parameter vectors, limits and sensor.  The
 *                    caller fills it before the start; the drivers read it through a const pointer only.
 *   sm_sim           the run's data: where it stands (counters, state), where it writes (records, event log,
 *                    work vectors), and two parts of its own:
 *     sm_contact_mode  the rigid model's contact mode (rigid_loop.c; unused by the compliant drivers),
 *     sm_pacing        the real-time pacing (pacing.c; unused unless sm_model.realtime).
 *
 * Written by hand.  The ctypes faces (spacemanip.run.native.sim) are parsed from this header at load and checked
 * against the compiler's layout (sm_layout_field, a table emitted from this header at build), so a field is
 * added here only.  The vector sizes (NX, NFRIC, NCS, NSTOPS) are the generated code's, from
 * closed_loop_layout.h (make derive).  Keep to the forms the parser reads: one typedef struct per type, fields
 * of long long, double, casadi_int or a struct named here, pointers, and arrays sized by a number or a size. */
#ifndef SM_SIM_H
#define SM_SIM_H

#include "closed_loop_layout.h"

typedef struct {
  long long n_samples;  /* force-sensor samples of a horizon run (sm_run, sm_rigid_run) */
  long long per_ctrl;   /* sensor samples per control sample */
  long long n_sub;      /* RK4 substeps per sensor sample (compliant) */
  long long external;   /* 1: a Python controller; sm_run returns SM_NEED_COMMAND at each control sample */
  long long max_events; /* room in the event log */
  long long aligned;    /* 1: p has the paper's aligned geometry (the specialized functions) */
  long long realtime;   /* 1: each sample waits for its deadline on the wall clock (sm_pacing) */
  double h_s;           /* the sensor period, s */
  const double *p;       /* the robot's parameters, MANIFEST.json's "parameters" order */
  const double *surface; /* SURFACE_LAYOUT */
  const double *control; /* CONTROL_LAYOUT (the paper's controller) */
  const double *rigid;   /* RIGID_LAYOUT: the rigid model's constants (its runs only) */
  double limits[5];      /* the actuators' limits |τ0 (3)|, |τ1|, |f2| */
  double sensor_std[6];  /* the force sensor's white noise: std of each of [force (3), torque (3)] */
  double sensor_bias[6]; /* and its bias */
  long long noise_seed;  /* the noise is a pure function of (noise_seed, sample, component) */
} sm_model;

typedef struct {
  long long mode, point, other; /* RIGID_MODES, the rim point it holds and the other one of a line */
  long long sliding;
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
} sm_contact_mode;

typedef struct {
  double t0;   /* sample k's deadline is t0 + k h_s (CLOCK_MONOTONIC, ns) */
  double wake; /* when the current sample woke (ns) */
  double *late, *compute; /* per sample: how late it woke, and its compute time up to the next one's wake-up (s) */
} sm_pacing;

typedef struct {
  const sm_model *model;
  /* counters */
  long long k, resume, saturated, phase, n_events, pending;
  volatile long long interrupt; /* set from another thread (Ctrl-C): the run stops at the next sample */
  /* the state */
  double x[NX]; /* the end of the pending substep */
  double fric[NFRIC];
  double cstate[NCS];
  double u[5];
  double raw[5];
  double x_start[NX]; /* the pending substep's start (accepted) */
  double gap_start;   /* and the lowest rim point's gap there */
  double reading[6], wrench[6], sensor_sum[6], average[6], foot[6];
  double stop_depth[NSTOPS]; /* each joint's depth past its travel, now */
  double stop_peak[NSTOPS];  /* and the most of the run */
  double gap, peak, fail_t, fail_value;
  double depth_peak; /* the deepest the lowest rim point went below the surface at a recorded sample (compliant) */
  /* the records, one row per sample (spacemanip.run.native.RECORDS), and the event log */
  double *rec_x, *rec_u, *rec_force, *rec_fric, *rec_foot;
  long long *rec_flags;
  double *event_t;
  long long *event_kind, *event_detail;
  double *event_value;
  sm_contact_mode contact;
  sm_pacing pacing;
  casadi_int *iw; /* work vectors of the generated functions */
  double *w;
} sm_sim;

/* The compiled layout of the types above, for their faces' check at load: sizeof type (-1: no such type), and
 * field i of type's name, offset and size (NULL past the last). */
long long sm_layout_size(const char *type);
const char *sm_layout_field(const char *type, long long i, long long *offset, long long *size);

#endif
