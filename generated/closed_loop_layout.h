/* Written by derive/layouts.py (make derive): the closed-loop driver's layouts. Do not edit. */
#ifndef CLOSED_LOOP_LAYOUT_H
#define CLOSED_LOOP_LAYOUT_H
#include "spacemanip_model.h"

/* The compliance's variant the drivers are compiled for (compliance.axes): 1 unless the build says. */
#ifndef SM_AXES
#define SM_AXES 1
#endif
#if SM_AXES == 1
#define NX 22
#define X_Q 0
#define X_Z 10
#define X_IMPULSE 19
#define NQ 10
#define NZ 9
#define Z_VX 0
#define Z_VY 1
#define Z_VZ 2
#define Z_D_DOT 3
#define Z_WX 4
#define Z_WY 5
#define Z_WZ 6
#define Z_THETA1_DOT 7
#define Z_PHI_DOT 8
#define NSTOPS 3
#define STOP_COORDINATES {7, 8, 9}
#define STOP_RATES {7, 3, 8}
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
#elif SM_AXES == 2
#define NX 24
#define X_Q 0
#define X_Z 11
#define X_IMPULSE 21
#define NQ 11
#define NZ 10
#define Z_VX 0
#define Z_VY 1
#define Z_VZ 2
#define Z_D_DOT 3
#define Z_WX 4
#define Z_WY 5
#define Z_WZ 6
#define Z_THETA1_DOT 7
#define Z_PHI_DOT 8
#define Z_PSI_DOT 9
#define NSTOPS 4
#define STOP_COORDINATES {7, 8, 9, 10}
#define STOP_RATES {7, 3, 8, 9}
#define NMODE 56
#define MODE_POINT 0
#define MODE_ROWS 3
#define MODE_FORCES 12
#define MODE_ACTIVE 21
#define MODE_ANCHOR 31
#define MODE_ANCHOR_ROTATION 34
#define MODE_STOP_TARGET 43
#define MODE_ANGULAR 47
#define RIGID_RIM 0
#define RIGID_RESTITUTION 24
#define RIGID_TRAVEL 25
#define RIGID_STOP_RESTITUTION 33
#define RIGID_STOP_PLASTIC 37
#define paper_control paper_control_axes2
#define paper_control_work paper_control_axes2_work
#define closed_loop_derivative closed_loop_derivative_axes2
#define closed_loop_derivative_work closed_loop_derivative_axes2_work
#define closed_loop_substep closed_loop_substep_axes2
#define closed_loop_substep_work closed_loop_substep_axes2_work
#define contact_update contact_update_axes2
#define contact_update_work contact_update_axes2_work
#define closed_loop_period closed_loop_period_axes2
#define closed_loop_period_work closed_loop_period_axes2_work
#define table_substep table_substep_axes2
#define table_substep_work table_substep_axes2_work
#define rigid_derivative rigid_derivative_axes2
#define rigid_derivative_work rigid_derivative_axes2_work
#define rigid_no_stops_derivative rigid_no_stops_derivative_axes2
#define rigid_no_stops_derivative_work rigid_no_stops_derivative_axes2_work
#define rigid_step rigid_step_axes2
#define rigid_step_work rigid_step_axes2_work
#define rigid_no_stops_step rigid_no_stops_step_axes2
#define rigid_no_stops_step_work rigid_no_stops_step_axes2_work
#define rigid_impact rigid_impact_axes2
#define rigid_impact_work rigid_impact_axes2_work
#define rigid_kinematics rigid_kinematics_axes2
#define rigid_kinematics_work rigid_kinematics_axes2_work
#define rigid_rim rigid_rim_axes2
#define rigid_rim_work rigid_rim_axes2_work
#define paper_control_aligned paper_control_aligned_axes2
#define paper_control_aligned_work paper_control_aligned_axes2_work
#define closed_loop_derivative_aligned closed_loop_derivative_aligned_axes2
#define closed_loop_derivative_aligned_work closed_loop_derivative_aligned_axes2_work
#define closed_loop_substep_aligned closed_loop_substep_aligned_axes2
#define closed_loop_substep_aligned_work closed_loop_substep_aligned_axes2_work
#define contact_update_aligned contact_update_aligned_axes2
#define contact_update_aligned_work contact_update_aligned_axes2_work
#define closed_loop_period_aligned closed_loop_period_aligned_axes2
#define closed_loop_period_aligned_work closed_loop_period_aligned_axes2_work
#define table_substep_aligned table_substep_aligned_axes2
#define table_substep_aligned_work table_substep_aligned_axes2_work
#define rigid_derivative_aligned rigid_derivative_aligned_axes2
#define rigid_derivative_aligned_work rigid_derivative_aligned_axes2_work
#define rigid_no_stops_derivative_aligned rigid_no_stops_derivative_aligned_axes2
#define rigid_no_stops_derivative_aligned_work rigid_no_stops_derivative_aligned_axes2_work
#define rigid_step_aligned rigid_step_aligned_axes2
#define rigid_step_aligned_work rigid_step_aligned_axes2_work
#define rigid_no_stops_step_aligned rigid_no_stops_step_aligned_axes2
#define rigid_no_stops_step_aligned_work rigid_no_stops_step_aligned_axes2_work
#define rigid_impact_aligned rigid_impact_aligned_axes2
#define rigid_impact_aligned_work rigid_impact_aligned_axes2_work
#define rigid_kinematics_aligned rigid_kinematics_aligned_axes2
#define rigid_kinematics_aligned_work rigid_kinematics_aligned_axes2_work
#define rigid_rim_aligned rigid_rim_aligned_axes2
#define rigid_rim_aligned_work rigid_rim_aligned_axes2_work
#define closed_loop_period_lanes_aligned closed_loop_period_lanes_aligned_axes2
#define closed_loop_period_lanes_aligned_work closed_loop_period_lanes_aligned_axes2_work
#define closed_loop_substep_lanes_aligned closed_loop_substep_lanes_aligned_axes2
#define closed_loop_substep_lanes_aligned_work closed_loop_substep_lanes_aligned_axes2_work
#define contact_update_lanes_aligned contact_update_lanes_aligned_axes2
#define contact_update_lanes_aligned_work contact_update_lanes_aligned_axes2_work
#else
#error "SM_AXES: the model has no such compliance variant"
#endif
#define NRIM 8
#define NFRIC 40
#define TOUCHING 16
#define SLIPPING 24
#define SLID 32
#define NCS 12
#define CS_PHASE 0
#define CS_EXHAUSTED 11
#define BISECTIONS 24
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

#define SM_LANES 8 /* runs per call of the period over lanes (derive/lanes.py) */
int closed_loop_period_lanes_aligned(const double **arg, double **res);
int closed_loop_substep_lanes_aligned(const double **arg, double **res);
int contact_update_lanes_aligned(const double **arg, double **res);
int closed_loop_period_lanes_aligned_axes2(const double **arg, double **res);
int closed_loop_substep_lanes_aligned_axes2(const double **arg, double **res);
int contact_update_lanes_aligned_axes2(const double **arg, double **res);

#endif
