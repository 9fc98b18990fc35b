/* Written by derive/layouts.py (make derive): the closed-loop driver's layouts. Do not edit. */
#ifndef CLOSED_LOOP_LAYOUT_H
#define CLOSED_LOOP_LAYOUT_H
#include "spacemanip_model.h"

#define NX 22
#define NRIM 8
#define NFRIC 40
#define TOUCHING 16
#define SLIPPING 24
#define SLID 32
#define NCS 12
#define CS_PHASE 0
#define CS_EXHAUSTED 11
#define NSTOPS 3
#define BISECTIONS 24
#define NMODE 54
#define MODE_POINT 0
#define MODE_ROWS 3
#define MODE_FORCES 12
#define MODE_ACTIVE 21
#define MODE_ANCHOR 30
#define MODE_ANCHOR_ROTATION 33
#define MODE_STOP_TARGET 42
#define MODE_ANGULAR 45
#define RIGID_RIM 0
#define RIGID_RESTITUTION 24
#define RIGID_TRAVEL 25
#define RIGID_STOP_RESTITUTION 31
#define RIGID_STOP_PLASTIC 34
#define SURFACE_NORMAL 0
#define SURFACE_FALL_LINE 3
#define SURFACE_LATERAL 6
#define SURFACE_OFFSET 9
#define SURFACE_STIFFNESS 10
#define SURFACE_DAMPING 11
#define SURFACE_FRICTION 12
#define SURFACE_TANGENTIAL_STIFFNESS 13
#define SURFACE_TANGENTIAL_DAMPING 14
#define SURFACE_RADIUS 15
#define STOP_COORDINATES {7, 8, 9}
#define STOP_RATES {7, 3, 8}
#define STICK_SPEED 1e-06
#define BOUNCE_SPEED 0.005
#define EVENTS_PER_STEP 8
#define BOUNCED 256
#define SZ_ARG 38
#define SZ_RES 15
#define DIVERGED_SPEED 1000.0
#define TOO_DEEP 0.05

enum { SM_DONE = 0, SM_NEED_COMMAND = 1, SM_DIVERGED = -1, SM_TOO_DEEP = -2, SM_BAD_COMMAND = -3, SM_EVENTS_FULL = -4, SM_EVAL_FAILED = -5, SM_INTERRUPTED = -6, SM_PAINLEVE = -7, SM_BAD_SETUP = -8 };
enum { MODE_FREE_CONTACT = 0, MODE_EDGE_CONTACT = 1, MODE_FLAT_CONTACT = 2, MODE_LINE_CONTACT = 3 };
enum { EV_TOUCHDOWN = 0, EV_LIFTOFF = 1, EV_SLIP = 2, EV_STICK = 3, EV_PHASE = 4, EV_END_STOP = 5, EV_END_STOP_LEFT = 6, EV_EXHAUSTED = 7, EV_FLAT = 8, EV_TIP = 9 };

typedef struct {
  long long n_samples;
  long long per_ctrl;
  long long n_sub;
  long long external;
  long long max_events;
  long long aligned;
  double h_s;
  const double * p;
  const double * surface;
  const double * control;
  double limits[5];
  long long k;
  long long resume;
  long long saturated;
  long long phase;
  long long n_events;
  long long pending;
  volatile long long interrupt;
  double x[22];
  double fric[40];
  double cstate[12];
  double u[5];
  double raw[5];
  double x_start[22];
  double gap_start;
  double reading[6];
  double wrench[6];
  double sensor_sum[6];
  double average[6];
  double foot[6];
  double sensor_std[6];
  double sensor_bias[6];
  long long noise_seed;
  double stop_depth[3];
  double stop_peak[3];
  double gap;
  double peak;
  double fail_t;
  double fail_value;
  double * rec_x;
  double * rec_u;
  double * rec_force;
  double * rec_fric;
  double * rec_foot;
  long long * rec_flags;
  double * event_t;
  long long * event_kind;
  long long * event_detail;
  double * event_value;
  const double * rigid;
  long long contact_mode;
  long long contact_point;
  long long contact_other;
  long long sliding;
  long long held[3];
  double anchor[3];
  double anchor_rotation[9];
  double slide_direction[3];
  double slid_total;
  long long time_steps;
  long long resting;
  long long realtime;
  double rt_t0;
  double rt_wake;
  double * rec_late;
  double * rec_compute;
  casadi_int * iw;
  double * w;
} sm_sim;

#define SM_LANES 8 /* runs per call of the period over lanes (derive/lanes.py) */
int closed_loop_period_lanes_aligned(const double **arg, double **res);
int closed_loop_substep_lanes_aligned(const double **arg, double **res);
int contact_update_lanes_aligned(const double **arg, double **res);

#endif
