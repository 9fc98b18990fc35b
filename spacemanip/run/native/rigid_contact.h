/* The rigid contact model's driver, internal to the library: what its files share.  Around derive/rigid.py's
 * generated functions (the constrained dynamics of Eqs. 3-7 in every mode, one RK4 step, the impulse of a new
 * constraint, the foot's geometry), by stage:
 *   rigid_modes.c       the foot's contact modes and complementarity (which multipliers hold, which let go);
 *   rigid_impacts.c     impacts: the impulse solve over the rim points (projected Gauss-Seidel), stop impacts;
 *   rigid_time_steps.c  the rim's time-stepping complementarity (Stewart-Trinkle / Anitescu-Potra), resting;
 *   rigid_event_step.c  the event-driven step: RK4 pieces, each impact and release located inside the step;
 *   rigid_loop.c        a sensor period as those stages, the sensor's reading, the run (sm_rigid_*).
 * Functions shared between these files are named rc_ (rigid contact); the public ones are sm_driver.h's.
 *
 * Modes of the foot (a disc of rim points):
 *   free   no contact;
 *   edge   one rim point on the surface, held (it can still pivot about it, which is how the compliance turns
 *          the foot flat) or sliding with Coulomb friction mu lambda_n against its slip;
 *   line   two rim points (a side of the rim polygon): the middle held or sliding, the rotations about a = l x n
 *          and n held, the foot free to turn about the line l;
 *   flat   the sole on the surface: the paper's constraint, contact point and orientation held (lambda_r,
 *          lambda_theta), or sliding with the normal and the rotations held.
 * A joint at an end stop adds a row q_j = its end.  Complementarity holds at every sample: a multiplier that
 * would pull lets go (settle: at the sample's start with its command, at the sign change inside a step, in a stop
 * impact's share), the foot off, a line onto its end, a sole whose centre of pressure leaves its polygon onto that
 * side, a stop.  A new contact is an impulse solve over the rim points (rim_solve: projected Gauss-Seidel, each
 * point's Coulomb cone), Poisson's restitution for a point landing alone; the mode after is the points that push.
 * A joint reaching its stop is an impact with the stop's restitution in which the contact keeps its velocity; a
 * slow one (under stop_plastic) is plastic and the stop holds the joint until its multiplier would pull.  A stuck
 * contact slides when |lambda_t| > mu lambda_n, and sticks again under STICK_SPEED or when its slip reverses.
 * Where the event-driven model has no consistent answer (Painlevé's paradox, chattering modes) the step goes in
 * time steps of the rim's complementarity (time_step, Stewart-Trinkle / Anitescu-Potra).
 *
 * One step per force-sensor sample, split at each impact inside it (located by bisection to 2^-24 of the rest of
 * the step, at most EVENTS_PER_STEP a step).  The sensor reads the mean force over its sample (an impact is an
 * impulse) and the constraint's moment.  Not generated: written by hand, compiled with generated/.
 */
#ifndef RIGID_CONTACT_H
#define RIGID_CONTACT_H

#include <math.h>
#include <string.h>

#include "sm_driver.h"

/* Rim points this near the surface (m) take part in an impact with the one that lands: a foot that lands on two
 * at once. */
#define AT_THE_SURFACE 1e-9
/* Rim points this near the surface (m) that the mode does not hold consistently: the sample rests (rests). */
#define REST_MARGIN 1e-5
/* A resting rim point touches the surface within this (m): the time steps leave one that carries no impulse in a
 * sample a few nm above it.  A resting sole is flat (the event-driven sole, its orientation held) only with every
 * rim point this near: a sole entered flat while still tilted by microns sinks as its rows' drift closes. */
#define REST_TOUCH 1e-7

typedef struct { /* the foot's geometry at a state */
  double gaps[NRIM], pos[3], R[9], twist[6];
} foot_geometry;

typedef struct { /* the rates at a state under a mode */
  double xdot[NX], wrench[6], stop_force[NSTOPS];
} rates;

typedef struct { /* every rim point's velocity rows J_i on z (3 per point) and their response M^-1 J_i^T */
  double rows[3 * NRIM * NZ], response[NZ * 3 * NRIM];
} rim_rows;

typedef struct { /* the driver's contact mode, as rc_enter_mode sets it */
  long long mode, point, other, sliding;
  double anchor[3], anchor_rotation[9], slide_direction[3];
} contact_state;

static inline double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static inline void cross3(const double *a, const double *b, double *out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

static inline void rotate(const double *R, const double *v, double *out) { /* R v, R (3x3) row-major */
  int i;
  for (i = 0; i < 3; ++i) out[i] = R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2];
}

static inline const double *rim_point(const sm_sim *s, long long i) { return s->model->rigid + RIGID_RIM + 3 * i; }

/* rigid_modes.c: the generated functions under a mode, the modes and their complementarity. */
int rc_geometry(sm_sim *s, const double *x, foot_geometry *g);
void rc_mode_vector(const sm_sim *s, double *m);
int rc_derivative(sm_sim *s, const double *x, const double *mode, rates *r);
int rc_step(sm_sim *s, const double *x, const double *mode, double h, double *out);
void rc_on_surface(const sm_sim *s, const double *p, double *anchor);
void rc_clear_contact(sm_sim *s);
void rc_enter_mode(sm_sim *s, const foot_geometry *g, long long mode, long long a, long long b);
/* What the contact's wrench w (force, then moment about the foot's origin, inertial; or an impulse) asks of the
 * mode at geometry g, by complementarity (a rim point only pushes):
 *   KEEP       every point the mode holds pushes;
 *   LET_GO     the normal force pulls: the foot leaves;
 *   ONTO_EDGE  a line whose one end pulls turns about its other (*a);
 *   ONTO_LINE  a flat sole whose centre of pressure lies outside its rim polygon turns about the polygon's side
 *              (*a, *b) the centre of pressure lies furthest beyond. */
enum { KEEP = 0, LET_GO, ONTO_EDGE, ONTO_LINE };
int rc_release_wanted(const sm_sim *s, const foot_geometry *g, const double *w, long long *a, long long *b);
int rc_release(sm_sim *s, const foot_geometry *g, int code, long long a, long long b, double t);
void rc_row_wrench(const foot_geometry *g, const double *mode, const double *lam, double *w);
int rc_stop_crossed(const sm_sim *s, const double *x, int *side);
long long rc_new_contact(const sm_sim *s, const foot_geometry *g);
int rc_contact_crossed(const sm_sim *s, const foot_geometry *g);
void rc_contact_point(const sm_sim *s, long long mode, long long point, long long other, const foot_geometry *g,
                      double *p, double *vt);
int rc_pulls(const sm_sim *s, const foot_geometry *g, const rates *r);
int rc_settle(sm_sim *s, const double *x, const foot_geometry *g, double t, rates *r, double *mode);
int rc_transition(sm_sim *s, const double *x, const foot_geometry *g, double t, rates *r, double *mode);
int rc_holds_anything(const sm_sim *s);
int rc_line_holds(const sm_sim *s, const foot_geometry *g, const double *w);
contact_state rc_keep_contact(const sm_sim *s);
void rc_restore_contact(sm_sim *s, const contact_state *c);

/* rigid_impacts.c: impulses. */
int rc_point_compliance(sm_sim *s, const double *x, const double *stuck_mode, double *W);
int rc_rim_jacobian(sm_sim *s, const double *x, rim_rows *rr);
/* The impulse solve over the rim points (velocity-level complementarity, Moreau's impact law and the
 * Stewart-Trinkle / Anitescu-Potra time step; projected Gauss-Seidel, each point's Coulomb cone, as ODE's and
 * Bullet's solvers do).  `in`: the points that take part; v0: their velocities before (3 per point, inertial);
 * lower: the least normal velocity each may have after.  Out: each point's impulse P (3 per point), the normal
 * part >= 0, the tangential within mu P_n, and complementarity: P_n > 0 only where the normal velocity after is
 * `lower`, the tangential at the cone's edge only where the point still slides (maximal dissipation).  W is the
 * Delassus operator J M^-1 J^T from rigid_rim's rows. */
void rc_rim_solve(const sm_sim *s, const rim_rows *rr, const int *in, const double *v0, const double *lower,
                  double *P);
void rc_rim_velocities(const rim_rows *rr, const double *z, double *v);
void rc_apply_rim_impulse(const rim_rows *rr, const double *P, double *x);
void rc_mode_from_impulse(sm_sim *s, const foot_geometry *g, const int *in, const double *P, const double *v,
                          double leaving);
int rc_contact_impact(sm_sim *s, double *x, long long point, double t, int plastic);
void rc_add_impulses(const sm_sim *s, const foot_geometry *g, const double *P, double *sums);
int rc_stop_impact(sm_sim *s, double *x, int joint, int side, double t);

/* rigid_time_steps.c: the rim's time steps. */
int rc_time_step(sm_sim *s, const double *x, double hp, double *out, double *sums);
int rc_rest_sample(sm_sim *s, double t, double *x, foot_geometry *g, rates *r, double *used, double *done);

/* rigid_event_step.c: the event-driven step. */
int rc_event_step(sm_sim *s, double t, double *x, double done, foot_geometry *g);

#endif
