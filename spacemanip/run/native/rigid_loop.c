/* The rigid contact model's horizon driver: the mode logic, impacts and event location around derive/rigid.py's
 * generated functions (the constrained dynamics of Eqs. 3-7 in every mode, one RK4 step, the impulse of a new
 * constraint, the foot's geometry).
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
#include <math.h>
#include <string.h>

#include "sm_driver.h"

/* Painlevé's paradox near (sliding_ratio): under NEAR a step goes in PIECES, under STOP the step is the rim's time
 * step (time_step). */
#define PAINLEVE_NEAR 0.2
#define PAINLEVE_STOP 0.1 /* 0.01 left RK4 steps whose push grows as 1/ratio: momentum off by 1.5e-6 (25 at 60) */
#define PIECES 16
/* Over this rotary or hinge rate (rad/s) a step goes in PIECES: RK4's error in the momentum, which it does not
 * hold exactly (P is not linear in the state), was 1.4e-6 N s a step at 2.5 rad/s (1e-6 of the surface's
 * impulse the bound). */
#define FAST_RATE 1.0
/* Mode changes inside one step from which its rest goes in time steps (time_step): the modes chatter. */
#define CHATTER 3
/* A multiplier's sign change inside a step is located to 2^-RELEASE_BISECTIONS of it (1.5e-8 s at 1 kHz). */
#define RELEASE_BISECTIONS 16
/* A rim point the mode does not hold is a new contact deeper than this (m) and going in: one that an impact left
 * at the surface with its velocity leaving (its impulse zero) is not one again. */
#define CROSSING_DEPTH 0.0
/* Rim points this near the surface (m) take part in an impact with the one that lands: a foot that lands on two
 * at once. */
#define AT_THE_SURFACE 1e-9

/* Rim points this near the surface (m) that the mode does not hold consistently: the sample rests (rests). */
#define REST_MARGIN 1e-5
/* A resting rim point touches the surface within this (m): the time steps leave one that carries no impulse in a
 * sample a few nm above it (2e-9 to 2e-8 m on 15 deg at 135 deg).  A resting sole is flat (the event-driven sole,
 * its orientation held) only with every rim point this near: a sole entered flat while still tilted by microns
 * sank 3e-6 m as its rows' drift closed. */
#define REST_TOUCH 1e-7
/* Time steps a resting sample takes (each two RK4 steps and two rim solves): their error is first order.  With 4
 * the push's force over its last 2.5 s varied by 0.44 N (std) on 25 deg at 60 deg (the compliant foot's 0.07 N)
 * and 5 deg at 30 deg settled in 3.4 s instead of 0.97 s; with 8, 0.003 N and 0.90 s. */
#define REST_PIECES 8
/* Samples in a row a line its points hold (line_holds) must last before it leaves the time steps. */
#define LINE_HELD 20

static const int stop_q[NSTOPS] = STOP_COORDINATES, stop_z[NSTOPS] = STOP_RATES;

typedef struct { /* the foot's geometry at a state */
  double gaps[NRIM], pos[3], R[9], twist[6];
} foot_geometry;

typedef struct { /* the rates at a state under a mode */
  double xdot[NX], wrench[6], stop_force[NSTOPS];
} rates;

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static void cross3(const double *a, const double *b, double *out) {
  out[0] = a[1] * b[2] - a[2] * b[1];
  out[1] = a[2] * b[0] - a[0] * b[2];
  out[2] = a[0] * b[1] - a[1] * b[0];
}

static void rotate(const double *R, const double *v, double *out) { /* R v, R (3x3) row-major */
  int i;
  for (i = 0; i < 3; ++i) out[i] = R[3 * i] * v[0] + R[3 * i + 1] * v[1] + R[3 * i + 2] * v[2];
}

static const double *rim_point(const sm_sim *s, long long i) { return s->rigid + RIGID_RIM + 3 * i; }

/* The contact point of a mode in the foot's frame: the rim point of an edge, the middle of a line's two, the
 * sole's centre. */
static void mode_point(const sm_sim *s, long long mode, long long a, long long b, double *out) {
  int i;
  for (i = 0; i < 3; ++i)
    out[i] = mode == MODE_EDGE_CONTACT   ? rim_point(s, a)[i]
             : mode == MODE_LINE_CONTACT ? 0.5 * (rim_point(s, a)[i] + rim_point(s, b)[i])
                                         : 0.0;
}

/* A line contact's axes (inertial): l along it from its first rim point to its other, in the held orientation,
 * and a = l x n, about which the line's two normal forces differ (the moment the angular row a carries). */
static void line_axes(const sm_sim *s, const double *R, long long a, long long b, double *l, double *ax) {
  double d[3], norm;
  int i;
  for (i = 0; i < 3; ++i) d[i] = rim_point(s, b)[i] - rim_point(s, a)[i];
  rotate(R, d, l);
  norm = sqrt(dot3(l, l));
  for (i = 0; i < 3; ++i) l[i] /= norm;
  cross3(l, s->surface + SURFACE_NORMAL, ax);
  norm = sqrt(dot3(ax, ax));
  for (i = 0; i < 3; ++i) ax[i] /= norm;
}

static int geometry(sm_sim *s, const double *x, foot_geometry *g) {
  const double *arg[SZ_ARG] = {x, s->rigid + RIGID_RIM, s->p, s->surface};
  double *res[SZ_RES] = {g->gaps, g->pos, g->R, g->twist};
  return (s->aligned ? rigid_kinematics_aligned : rigid_kinematics)(arg, res, s->iw, s->w, 0) ? SM_EVAL_FAILED : 0;
}

/* The mode vector (RIGID_MODE_LAYOUT) of the driver's contact state and held stops. */
static void mode_vector(const sm_sim *s, double *m) {
  const double *n = s->surface + SURFACE_NORMAL, mu = s->surface[SURFACE_FRICTION];
  int i;
  memset(m, 0, NMODE * sizeof(double));
  if (s->contact_mode != MODE_FREE_CONTACT) {
    mode_point(s, s->contact_mode, s->contact_point, s->contact_other, m + MODE_POINT);
    if (s->sliding) {
      for (i = 0; i < 3; ++i) {
        m[MODE_ROWS + i] = n[i];
        m[MODE_FORCES + i] = n[i] - mu * s->slide_direction[i];
      }
      m[MODE_ACTIVE] = 1.0;
    } else {
      for (i = 0; i < 3; ++i) m[MODE_ROWS + 4 * i] = m[MODE_FORCES + 4 * i] = m[MODE_ACTIVE + i] = 1.0;
    }
    if (s->contact_mode == MODE_FLAT_CONTACT)
      for (i = 0; i < 3; ++i) m[MODE_ACTIVE + 3 + i] = m[MODE_ANGULAR + 4 * i] = 1.0;
    if (s->contact_mode == MODE_LINE_CONTACT) { /* rows a and n held (no tipping, no turning), free about l */
      double l[3], ax[3];
      line_axes(s, s->anchor_rotation, s->contact_point, s->contact_other, l, ax);
      for (i = 0; i < 3; ++i) {
        m[MODE_ANGULAR + i] = ax[i];
        m[MODE_ANGULAR + 3 + i] = n[i];
        m[MODE_ANGULAR + 6 + i] = l[i];
      }
      m[MODE_ACTIVE + 3] = m[MODE_ACTIVE + 4] = 1.0;
    }
  }
  for (i = 0; i < NSTOPS; ++i)
    if (s->held[i]) {
      m[MODE_ACTIVE + 6 + i] = 1.0;
      m[MODE_STOP_TARGET + i] = s->rigid[RIGID_TRAVEL + 2 * i + (s->held[i] > 0)];
    }
  memcpy(m + MODE_ANCHOR, s->anchor, sizeof s->anchor);
  memcpy(m + MODE_ANCHOR_ROTATION, s->anchor_rotation, sizeof s->anchor_rotation);
}

typedef int (*generated_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);

/* Whether the mode holds a joint at a stop: then the functions with the stops' rows, else those without. */
static int holds_a_stop(const double *mode) {
  int i;
  for (i = 0; i < NSTOPS; ++i)
    if (mode[MODE_ACTIVE + 6 + i] != 0.0) return 1;
  return 0;
}

static int derivative(sm_sim *s, const double *x, const double *mode, rates *r) {
  static const generated_fn fn[2][2] = {{rigid_no_stops_derivative, rigid_no_stops_derivative_aligned},
                                        {rigid_derivative, rigid_derivative_aligned}};
  const double *arg[SZ_ARG] = {x, s->u, mode, s->p};
  double *res[SZ_RES] = {r->xdot, r->wrench, r->stop_force};
  return fn[holds_a_stop(mode)][s->aligned != 0](arg, res, s->iw, s->w, 0) ? SM_EVAL_FAILED : 0;
}

static int step(sm_sim *s, const double *x, const double *mode, double h, double *out) {
  static const generated_fn fn[2][2] = {{rigid_no_stops_step, rigid_no_stops_step_aligned},
                                        {rigid_step, rigid_step_aligned}};
  const double *arg[SZ_ARG] = {x, s->u, mode, s->p, &h};
  double *res[SZ_RES] = {out};
  return fn[holds_a_stop(mode)][s->aligned != 0](arg, res, s->iw, s->w, 0) ? SM_EVAL_FAILED : 0;
}

/* W, the contact point's inverse inertia (3x3, row-major: the change of its velocity per unit impulse on it), the
 * mode's other rows keeping their velocities: the inverse of the impulses of three unit velocity changes. */
static int point_compliance(sm_sim *s, const double *x, const double *stuck_mode, double *W) {
  double target[6 + NSTOPS], keep[6 + NSTOPS], impulse[6 + NSTOPS], response[NZ * (6 + NSTOPS)];
  double velocity[6 + NSTOPS], L[9], det;
  const double *arg[SZ_ARG] = {x, stuck_mode, target, keep, s->p};
  double *res[SZ_RES] = {impulse, response, velocity};
  int i, k;
  for (i = 0; i < 6 + NSTOPS; ++i) keep[i] = i >= 3, target[i] = 0.0;
  if ((s->aligned ? rigid_impact_aligned : rigid_impact)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  for (k = 0; k < 3; ++k) {
    for (i = 0; i < 3; ++i) target[i] = velocity[i] + (i == k);
    if ((s->aligned ? rigid_impact_aligned : rigid_impact)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
    for (i = 0; i < 3; ++i) L[3 * i + k] = impulse[i];
  }
  det = L[0] * (L[4] * L[8] - L[5] * L[7]) - L[1] * (L[3] * L[8] - L[5] * L[6]) + L[2] * (L[3] * L[7] - L[4] * L[6]);
  W[0] = (L[4] * L[8] - L[5] * L[7]) / det, W[1] = (L[2] * L[7] - L[1] * L[8]) / det;
  W[2] = (L[1] * L[5] - L[2] * L[4]) / det, W[3] = (L[5] * L[6] - L[3] * L[8]) / det;
  W[4] = (L[0] * L[8] - L[2] * L[6]) / det, W[5] = (L[2] * L[3] - L[0] * L[5]) / det;
  W[6] = (L[3] * L[7] - L[4] * L[6]) / det, W[7] = (L[1] * L[6] - L[0] * L[7]) / det;
  W[8] = (L[0] * L[4] - L[1] * L[3]) / det;
  return 0;
}

/* The impulse of the rows of `mode` to `target` (rows with keep = 1 keep their velocity), applied to x's rates
 * and surface impulse; the rows' impulses out in `impulse` (a stop impact: its joint's row, the contact's and the
 * other stops' keeping their velocities). */
static int impact(sm_sim *s, double *x, const double *mode, const double *target, const double *keep,
                  double *impulse) {
  double response[NZ * (6 + NSTOPS)], velocity[6 + NSTOPS];
  const double *arg[SZ_ARG] = {x, mode, target, keep, s->p};
  double *res[SZ_RES] = {impulse, response, velocity};
  int i, j;
  if ((s->aligned ? rigid_impact_aligned : rigid_impact)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  for (i = 0; i < NZ; ++i)
    for (j = 0; j < 6 + NSTOPS; ++j) x[X_Z + i] += response[i + NZ * j] * impulse[j];
  /* The contact's impulse on the robot (T^T times the linear rows' impulses) counts in x's surface impulse. */
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) x[X_IMPULSE + i] += mode[MODE_ROWS + 3 * j + i] * impulse[j];
  return 0;
}

/* Where a contact point at p is held: its foot on the surface (p less its gap along the normal). */
static void on_surface(const sm_sim *s, const double *p, double *anchor) {
  const double *n = s->surface + SURFACE_NORMAL, gap = dot3(n, p) - s->surface[SURFACE_OFFSET];
  int i;
  for (i = 0; i < 3; ++i) anchor[i] = p[i] - gap * n[i];
}

static void clear_contact(sm_sim *s) {
  int i;
  s->contact_mode = MODE_FREE_CONTACT;
  s->contact_point = s->contact_other = -1;
  s->sliding = 0;
  memset(s->anchor, 0, sizeof s->anchor);
  memset(s->slide_direction, 0, sizeof s->slide_direction);
  memset(s->anchor_rotation, 0, sizeof s->anchor_rotation);
  for (i = 0; i < 3; ++i) s->anchor_rotation[4 * i] = 1.0;
}

/* Q R (row-major) into out, Q the rotation that turns the unit vector `from` onto the unit vector `to` (Rodrigues):
 * how a new contact's held orientation lies exactly on the surface. */
static void turn_onto(const double *R, const double *from, const double *to, double *out) {
  double axis[3], K[9], Q[9], sn;
  int i, a, b, c;
  cross3(from, to, axis);
  sn = sqrt(dot3(axis, axis));
  memcpy(out, R, 9 * sizeof(double));
  if (sn <= 1e-15) return;
  {
    const double angle = atan2(sn, dot3(from, to)), co = cos(angle), si = sin(angle);
    for (i = 0; i < 3; ++i) axis[i] /= sn;
    K[0] = 0, K[1] = -axis[2], K[2] = axis[1], K[3] = axis[2], K[4] = 0, K[5] = -axis[0];
    K[6] = -axis[1], K[7] = axis[0], K[8] = 0;
    for (a = 0; a < 3; ++a)
      for (b = 0; b < 3; ++b) Q[3 * a + b] = (a == b ? co : 0.0) + (1.0 - co) * axis[a] * axis[b] + si * K[3 * a + b];
    for (a = 0; a < 3; ++a)
      for (b = 0; b < 3; ++b) {
        double acc = 0.0;
        for (c = 0; c < 3; ++c) acc += Q[3 * a + c] * R[3 * c + b];
        out[3 * a + b] = acc;
      }
  }
}

/* Enter a contact mode at the geometry g: rim point a (edge), rim points a and b (line) or the sole (flat), held
 * where it is, projected onto the surface (the anchor; a flat sole's or a line's orientation turned to lie on it).
 * The sliding state is kept: a sliding sole that tips onto a line slides on it. */
static void enter_mode(sm_sim *s, const foot_geometry *g, long long mode, long long a, long long b) {
  const double *n = s->surface + SURFACE_NORMAL;
  double foot[3], p[3];
  const long long sliding = s->sliding;
  double slide[3];
  memcpy(slide, s->slide_direction, sizeof slide);
  clear_contact(s);
  if (mode == MODE_FREE_CONTACT) return;
  s->contact_mode = mode;
  s->contact_point = mode == MODE_FLAT_CONTACT ? -1 : a;
  s->contact_other = mode == MODE_LINE_CONTACT ? b : -1;
  s->sliding = sliding;
  memcpy(s->slide_direction, slide, sizeof slide);
  mode_point(s, mode, a, b, foot);
  rotate(g->R, foot, p);
  for (int i = 0; i < 3; ++i) p[i] += g->pos[i];
  on_surface(s, p, s->anchor);
  if (mode == MODE_FLAT_CONTACT) {
    const double sole[3] = {g->R[2], g->R[5], g->R[8]};
    turn_onto(g->R, sole, n, s->anchor_rotation);
  } else if (mode == MODE_LINE_CONTACT) {
    double d[3], l[3], in_plane[3], ln, norm;
    for (int i = 0; i < 3; ++i) d[i] = rim_point(s, b)[i] - rim_point(s, a)[i];
    rotate(g->R, d, l);
    norm = sqrt(dot3(l, l));
    ln = dot3(l, n) / norm;
    for (int i = 0; i < 3; ++i) l[i] /= norm, in_plane[i] = l[i] - ln * n[i];
    norm = sqrt(dot3(in_plane, in_plane));
    for (int i = 0; i < 3; ++i) in_plane[i] /= norm;
    turn_onto(g->R, l, in_plane, s->anchor_rotation);
  } else {
    memcpy(s->anchor_rotation, g->R, sizeof g->R);
  }
}

/* What the contact's wrench w (force, then moment about the foot's origin, inertial; or an impulse) asks of the
 * mode at geometry g, by complementarity (a rim point only pushes):
 *   KEEP       every point the mode holds pushes;
 *   LET_GO     the normal force pulls: the foot leaves;
 *   ONTO_EDGE  a line whose one end pulls turns about its other (*a);
 *   ONTO_LINE  a flat sole whose centre of pressure lies outside its rim polygon turns about the polygon's side
 *              (*a, *b) the centre of pressure lies furthest beyond. */
enum { KEEP = 0, LET_GO, ONTO_EDGE, ONTO_LINE };

static int release_wanted(const sm_sim *s, const foot_geometry *g, const double *w, long long *a, long long *b) {
  const double *n = s->surface + SURFACE_NORMAL, fn = dot3(w, n);
  int i;
  if (s->contact_mode == MODE_FREE_CONTACT) return KEEP;
  if (fn < 0.0) return LET_GO;
  if (s->contact_mode == MODE_LINE_CONTACT) {
    double rA[3], rB[3], rM[3], l[3], ax[3], m[3], rf[3], L, ma;
    rotate(g->R, rim_point(s, s->contact_point), rA);
    rotate(g->R, rim_point(s, s->contact_other), rB);
    for (i = 0; i < 3; ++i) rM[i] = 0.5 * (rA[i] + rB[i]), l[i] = rB[i] - rA[i];
    L = sqrt(dot3(l, l));
    line_axes(s, g->R, s->contact_point, s->contact_other, l, ax);
    cross3(rM, w, rf);
    for (i = 0; i < 3; ++i) m[i] = w[3 + i] - rf[i]; /* about the line's middle */
    ma = dot3(m, ax); /* = (L / 2)(f_other - f_first) */
    if (0.5 * fn - ma / L < 0.0) {
      *a = s->contact_other;
      return ONTO_EDGE;
    }
    if (0.5 * fn + ma / L < 0.0) {
      *a = s->contact_point;
      return ONTO_EDGE;
    }
  }
  if (s->contact_mode == MODE_FLAT_CONTACT) {
    /* The centre of pressure c = n x m_t / fn (m_t the moment's part along the surface); beyond a side of the
     * polygon when c . e > d, e the side's outward unit normal and d its distance from the centre. */
    const double mn = dot3(w + 3, n);
    double mt[3], nm[3], best = 0.0;
    long long k_best = -1;
    for (i = 0; i < 3; ++i) mt[i] = w[3 + i] - mn * n[i];
    cross3(n, mt, nm);
    for (long long k = 0; k < NRIM; ++k) {
      double side[3], e[3], d;
      for (i = 0; i < 3; ++i) side[i] = rim_point(s, k)[i] + rim_point(s, (k + 1) % NRIM)[i];
      rotate(g->R, side, e);
      d = 0.5 * sqrt(dot3(e, e));
      for (i = 0; i < 3; ++i) e[i] /= 2.0 * d;
      if (dot3(nm, e) - d * fn > best) best = dot3(nm, e) - d * fn, k_best = k;
    }
    if (k_best >= 0) {
      *a = k_best;
      *b = (k_best + 1) % NRIM;
      return ONTO_LINE;
    }
  }
  return KEEP;
}

/* Apply what release_wanted asked for, at time t, and log it. */
static int release(sm_sim *s, const foot_geometry *g, int code, long long a, long long b, double t) {
  const long long kind = s->contact_mode;
  if (code == LET_GO) {
    clear_contact(s);
    return sm_event_value(s, t, EV_LIFTOFF, kind, 0.0);
  }
  enter_mode(s, g, code == ONTO_LINE ? MODE_LINE_CONTACT : MODE_EDGE_CONTACT, a, b);
  return sm_event_value(s, t, EV_TIP, code == ONTO_LINE ? NRIM * (1 + a) + b : a, 0.0);
}

/* The contact rows' impulses `lam` (or multipliers) of `mode` as a wrench on the foot: force, moment about the
 * foot's origin (inertial), as rigid_derivative makes its wrench. */
static void row_wrench(const foot_geometry *g, const double *mode, const double *lam, double *w) {
  double r[3], rf[3];
  int i, j;
  for (i = 0; i < 3; ++i) {
    w[i] = w[3 + i] = 0.0;
    for (j = 0; j < 3; ++j) {
      w[i] += mode[MODE_ROWS + 3 * j + i] * lam[j];
      w[3 + i] += mode[MODE_ANGULAR + 3 * j + i] * lam[3 + j];
    }
  }
  rotate(g->R, mode + MODE_POINT, r);
  cross3(r, w, rf);
  for (i = 0; i < 3; ++i) w[3 + i] += rf[i];
}

/* The impulse solve over the rim points (velocity-level complementarity, Moreau's impact law and the
 * Stewart-Trinkle / Anitescu-Potra time step; projected Gauss-Seidel, each point's Coulomb cone, as ODE's and
 * Bullet's solvers do).  `in`: the points that take part; v0: their velocities before (3 per point, inertial);
 * lower: the least normal velocity each may have after.  Out: each point's impulse P (3 per point), the normal
 * part >= 0, the tangential within mu P_n, and complementarity: P_n > 0 only where the normal velocity after is
 * `lower`, the tangential at the cone's edge only where the point still slides (maximal dissipation).  W is the
 * Delassus operator J M^-1 J^T from rigid_rim's rows. */
#define RIM_ITERATIONS 400

typedef struct {
  double rows[3 * NRIM * NZ], response[NZ * 3 * NRIM];
} rim_rows;

/* The rim's rows at x and their response M^-1 J^T, with the joints a stop holds kept at their rates: the response
 * less its part along the held rows, M^-1 E^T (E M^-1 E^T)^-1 E M^-1 J^T (E: the held joints' rows, M^-1 E^T from
 * rigid_impact's response of a mode that holds only them).  Without it an impact with a joint at its stop moved
 * the light arm with the impulse meant for the whole robot (31 rad/s after a 5.5 N s touchdown). */
static int rim_jacobian(sm_sim *s, const double *x, rim_rows *rr) {
  const double *arg[SZ_ARG] = {x, s->rigid + RIGID_RIM, s->p};
  double *res[SZ_RES] = {rr->rows, rr->response};
  double mode[NMODE], target[6 + NSTOPS] = {0}, keep[6 + NSTOPS] = {0}, impulse[6 + NSTOPS];
  double response[NZ * (6 + NSTOPS)], velocity[6 + NSTOPS], A[NSTOPS][NSTOPS + 3 * NRIM];
  int held[NSTOPS], count = 0, i, j, k, c;
  if ((s->aligned ? rigid_rim_aligned : rigid_rim)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  for (i = 0; i < NSTOPS; ++i)
    if (s->held[i]) held[count++] = i;
  if (!count) return 0;
  {
    const double *iarg[SZ_ARG] = {x, mode, target, keep, s->p};
    double *ires[SZ_RES] = {impulse, response, velocity};
    memset(mode, 0, sizeof mode);
    for (i = 0; i < count; ++i) mode[MODE_ACTIVE + 6 + held[i]] = 1.0;
    if ((s->aligned ? rigid_impact_aligned : rigid_impact)(iarg, ires, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  }
  /* [E M^-1 E^T | E M^-1 J^T], reduced (Gauss-Jordan, E M^-1 E^T positive definite): (E M^-1 E^T)^-1 E M^-1 J^T */
  for (i = 0; i < count; ++i) {
    for (j = 0; j < count; ++j) A[i][j] = response[stop_z[held[i]] + NZ * (6 + held[j])];
    for (c = 0; c < 3 * NRIM; ++c) A[i][count + c] = rr->response[stop_z[held[i]] + NZ * c];
  }
  for (i = 0; i < count; ++i) {
    const double pivot = A[i][i];
    for (c = 0; c < count + 3 * NRIM; ++c) A[i][c] /= pivot;
    for (k = 0; k < count; ++k)
      if (k != i) {
        const double f = A[k][i];
        for (c = 0; c < count + 3 * NRIM; ++c) A[k][c] -= f * A[i][c];
      }
  }
  for (c = 0; c < 3 * NRIM; ++c)
    for (k = 0; k < NZ; ++k)
      for (i = 0; i < count; ++i) rr->response[k + NZ * c] -= response[k + NZ * (6 + held[i])] * A[i][count + c];
  return 0;
}

/* One rim point's impulse P, exactly (the local solve of the projected Gauss-Seidel, as Siconos' and Bullet's
 * per-contact solvers): W its 3x3 inverse inertia (row-major), u its velocity before (the other points' impulses
 * in), `lower` the least normal velocity after.  None if u already leaves fast enough; else sticking (after:
 * lower n) if that impulse lies in the cone; else sliding, P = P_n (n + mu d) with d opposite the slip after
 * (maximal dissipation, found by fixed point from the sticking impulse's direction).  Where no sliding impulse
 * meets the normal target, or one would leave more energy than none (n W (n + mu d) <= 0 or near it: Painlevé's
 * paradox in an impact), the frictionless one. */
static void point_solve(const double *W, const double *u, double lower, const double *n, double mu, double *P) {
  double rhs[3], inv[9], det, pn, pt[3], ptn, d[3], Wd[3];
  int i, it;
  if (dot3(u, n) >= lower) {
    P[0] = P[1] = P[2] = 0.0;
    return;
  }
  for (i = 0; i < 3; ++i) rhs[i] = lower * n[i] - u[i];
  det = W[0] * (W[4] * W[8] - W[5] * W[7]) - W[1] * (W[3] * W[8] - W[5] * W[6]) + W[2] * (W[3] * W[7] - W[4] * W[6]);
  inv[0] = (W[4] * W[8] - W[5] * W[7]) / det, inv[1] = (W[2] * W[7] - W[1] * W[8]) / det;
  inv[2] = (W[1] * W[5] - W[2] * W[4]) / det, inv[3] = (W[5] * W[6] - W[3] * W[8]) / det;
  inv[4] = (W[0] * W[8] - W[2] * W[6]) / det, inv[5] = (W[2] * W[3] - W[0] * W[5]) / det;
  inv[6] = (W[3] * W[7] - W[4] * W[6]) / det, inv[7] = (W[1] * W[6] - W[0] * W[7]) / det;
  inv[8] = (W[0] * W[4] - W[1] * W[3]) / det;
  rotate(inv, rhs, P);
  pn = dot3(P, n);
  for (i = 0; i < 3; ++i) pt[i] = P[i] - pn * n[i];
  ptn = sqrt(dot3(pt, pt));
  if (pn >= 0.0 && ptn <= mu * pn) return;
  if (ptn > 0.0)
    for (i = 0; i < 3; ++i) d[i] = pt[i] / ptn;
  else
    d[0] = d[1] = d[2] = 0.0;
  {
    int sliding = 0; /* a sliding impulse found (settled, or the last of 20) */
    double Pf[3], WP[3];
    for (it = 0; it < 20; ++it) {
      double f[3], Wf[3], after[3], an, at[3], atn, den, next[3], nn;
      for (i = 0; i < 3; ++i) f[i] = n[i] + mu * d[i];
      rotate(W, f, Wf);
      den = dot3(n, Wf);
      if (den <= 0.0) break;
      pn = (lower - dot3(u, n)) / den;
      for (i = 0; i < 3; ++i) P[i] = pn * f[i], after[i] = u[i] + pn * Wf[i];
      sliding = 1;
      an = dot3(after, n);
      for (i = 0; i < 3; ++i) at[i] = after[i] - an * n[i];
      atn = sqrt(dot3(at, at));
      if (atn <= 1e-15) break;
      for (i = 0; i < 3; ++i) next[i] = 0.5 * (d[i] - at[i] / atn); /* damped: the slip's direction settles */
      nn = sqrt(dot3(next, next));
      if (nn <= 1e-15) break;
      for (i = 0; i < 3; ++i) next[i] /= nn;
      if (fabs(next[0] - d[0]) + fabs(next[1] - d[1]) + fabs(next[2] - d[2]) < 1e-12) break;
      memcpy(d, next, sizeof d);
    }
    /* Friction only takes energy: a sliding impulse that leaves more kinetic energy than the frictionless one
     * (n W (n + mu d) near zero, Painlevé's paradox in an impact: a normal impulse without bound) gives way to
     * it.  The change of energy of an impulse P is P.u + P.W.P / 2. */
    rotate(W, n, Wd);
    pn = (lower - dot3(u, n)) / dot3(n, Wd);
    for (i = 0; i < 3; ++i) Pf[i] = pn * n[i];
    if (sliding) {
      double e_slide, e_free;
      rotate(W, P, WP);
      e_slide = dot3(P, u) + 0.5 * dot3(P, WP);
      e_free = pn * dot3(n, u) + 0.5 * pn * pn * dot3(n, Wd);
      if (e_slide <= e_free + 1e-15 * fabs(e_free)) return;
    }
    memcpy(P, Pf, sizeof Pf);
  }
}

static void rim_solve(const sm_sim *s, const rim_rows *rr, const int *in, const double *v0, const double *lower,
                      double *P) {
  const double *n = s->surface + SURFACE_NORMAL, mu = s->surface[SURFACE_FRICTION];
  static const int N3 = 3 * NRIM;
  double W[3 * NRIM][3 * NRIM], v[3 * NRIM];
  int i, j, k, a, it;
  for (a = 0; a < N3; ++a)
    for (j = 0; j < N3; ++j) {
      double acc = 0.0;
      for (k = 0; k < NZ; ++k) acc += rr->rows[a + N3 * k] * rr->response[k + NZ * j];
      W[a][j] = acc;
    }
  memset(P, 0, N3 * sizeof(double));
  memcpy(v, v0, N3 * sizeof(double));
  for (it = 0; it < RIM_ITERATIONS; ++it) {
    double change = 0.0, scale = 1e-300;
    for (i = 0; i < NRIM; ++i) {
      double Wii[9], u[3], Pi[3], dP[3];
      if (!in[i]) continue;
      for (a = 0; a < 3; ++a) {
        u[a] = v[3 * i + a];
        for (k = 0; k < 3; ++k) {
          Wii[3 * a + k] = W[3 * i + a][3 * i + k];
          u[a] -= W[3 * i + a][3 * i + k] * P[3 * i + k];
        }
      }
      point_solve(Wii, u, lower[i], n, mu, Pi);
      for (a = 0; a < 3; ++a) dP[a] = Pi[a] - P[3 * i + a], P[3 * i + a] = Pi[a];
      for (j = 0; j < N3; ++j) v[j] += W[j][3 * i] * dP[0] + W[j][3 * i + 1] * dP[1] + W[j][3 * i + 2] * dP[2];
      change += fabs(dP[0]) + fabs(dP[1]) + fabs(dP[2]);
      scale += fabs(Pi[0]) + fabs(Pi[1]) + fabs(Pi[2]);
    }
    if (change <= 1e-13 * scale) break;
  }
  /* Where the sweeps did not settle (friction coupling two points into a cycle), a point may still go in: the
   * normal impulses alone, a convex problem Gauss-Seidel always settles, bring every one to its least velocity. */
  for (it = 0; it < RIM_ITERATIONS; ++it) {
    double worst = 0.0;
    for (i = 0; i < NRIM; ++i) {
      double Wn[3], pn, vn, dpn;
      if (!in[i] || (vn = dot3(v + 3 * i, n)) >= lower[i] - 1e-12) continue;
      for (a = 0; a < 3; ++a) Wn[a] = W[3 * i + a][3 * i] * n[0] + W[3 * i + a][3 * i + 1] * n[1] + W[3 * i + a][3 * i + 2] * n[2];
      pn = dot3(P + 3 * i, n);
      dpn = (lower[i] - vn) / dot3(n, Wn);
      if (pn + dpn < 0.0) dpn = -pn;
      for (a = 0; a < 3; ++a) P[3 * i + a] += dpn * n[a];
      for (j = 0; j < N3; ++j)
        v[j] += (W[j][3 * i] * n[0] + W[j][3 * i + 1] * n[1] + W[j][3 * i + 2] * n[2]) * dpn;
      if (lower[i] - vn > worst) worst = lower[i] - vn;
    }
    if (worst <= 1e-12) break;
  }
}

/* Each rim point's velocity (3 per point, inertial) under the rates z: rows z. */
static void rim_velocities(const rim_rows *rr, const double *z, double *v) {
  int a, k;
  for (a = 0; a < 3 * NRIM; ++a) {
    v[a] = 0.0;
    for (k = 0; k < NZ; ++k) v[a] += rr->rows[a + 3 * NRIM * k] * z[k];
  }
}

/* The rim's impulses P applied to x: its rates (M^-1 J^T P) and its surface impulse (sum of P). */
static void apply_rim_impulse(const rim_rows *rr, const double *P, double *x) {
  int i, j;
  for (i = 0; i < NZ; ++i)
    for (j = 0; j < 3 * NRIM; ++j) x[X_Z + i] += rr->response[i + NZ * j] * P[j];
  for (j = 0; j < 3 * NRIM; ++j) x[X_IMPULSE + j % 3] += P[j];
}

/* The contact mode the rim's impulse P leaves (the geometry g; v: the points' velocities after): the points that
 * push (or lie under the surface) and are at rest along the normal (a bouncing point has left): none free, one an edge, two a line, three or
 * more the sole flat; sliding where the mode's point still moves along the surface. */
static void mode_from_impulse(sm_sim *s, const foot_geometry *g, const int *in, const double *P, const double *v,
                              double leaving) {
  const double *n = s->surface + SURFACE_NORMAL;
  long long held[NRIM], count = 0, i;
  double vt[3], speed, vn;
  for (i = 0; i < NRIM; ++i)
    if (in[i] && (dot3(P + 3 * i, n) > 0.0 || g->gaps[i] <= (isinf(leaving) ? REST_TOUCH : AT_THE_SURFACE)) &&
        dot3(v + 3 * i, n) < leaving)
      held[count++] = i;
  if (count >= 3 && isinf(leaving)) { /* resting: a sole flat only when it lies on the surface, else its two most loaded */
    int flat = 1;
    for (i = 0; i < NRIM; ++i) flat &= g->gaps[i] <= REST_TOUCH;
    if (!flat) {
      long long k, j;
      for (k = 0; k < 2; ++k)
        for (j = k + 1; j < count; ++j)
          if (dot3(P + 3 * held[j], n) > dot3(P + 3 * held[k], n)) {
            const long long swap = held[k];
            held[k] = held[j], held[j] = swap;
          }
      count = 2;
    }
  }
  s->sliding = 0;
  enter_mode(s, g, count == 0 ? MODE_FREE_CONTACT : count == 1 ? MODE_EDGE_CONTACT : count == 2 ? MODE_LINE_CONTACT : MODE_FLAT_CONTACT,
             count ? held[0] : -1, count > 1 ? held[1] : -1);
  if (!count) return;
  /* the mode point's velocity along the surface after the impulse: the mean of its points' (the sole's centre's
   * for a flat foot is the mean of the rim's) */
  memset(vt, 0, sizeof vt);
  {
    long long m = s->contact_mode == MODE_FLAT_CONTACT ? NRIM : count, k;
    for (k = 0; k < m; ++k) {
      const long long j = s->contact_mode == MODE_FLAT_CONTACT ? k : held[k];
      for (i = 0; i < 3; ++i) vt[i] += v[3 * j + i] / (double)m;
    }
  }
  vn = dot3(vt, n);
  for (i = 0; i < 3; ++i) vt[i] -= vn * n[i];
  speed = sqrt(dot3(vt, vt));
  if (speed > STICK_SPEED) {
    s->sliding = 1;
    for (i = 0; i < 3; ++i) s->slide_direction[i] = vt[i] / speed;
  }
}

/* A new contact at x (time t) of rim point `point`: the rim's impulse (rim_solve) over it, the points the mode
 * holds and any other at the surface (within 1e-9 m: a foot that lands on two at once), plastic; then for a point
 * that lands alone from free Poisson's restitution (none under BOUNCE_SPEED or when `plastic`).  The mode after
 * is the points that push and rest. */
static int contact_impact(sm_sim *s, double *x, long long point, double t, int plastic) {
  const double *n = s->surface + SURFACE_NORMAL;
  double v0[3 * NRIM], v[3 * NRIM], lower[NRIM] = {0}, P[3 * NRIM], total[3] = {0.0, 0.0, 0.0};
  int in[NRIM], i, rc, count = 0, bounced = 0;
  long long held_before[2];
  foot_geometry g;
  rim_rows rr;
  if ((rc = geometry(s, x, &g)) || (rc = rim_jacobian(s, x, &rr))) return rc;
  rim_velocities(&rr, x + X_Z, v0);
  for (i = 0; i < NRIM; ++i) {
    in[i] = i == point || g.gaps[i] <= AT_THE_SURFACE || s->contact_mode == MODE_FLAT_CONTACT || i == s->contact_point ||
            i == s->contact_other;
    count += in[i];
  }
  held_before[0] = s->contact_mode == MODE_EDGE_CONTACT || s->contact_mode == MODE_LINE_CONTACT ? s->contact_point : -1;
  held_before[1] = s->contact_mode == MODE_LINE_CONTACT ? s->contact_other : -1;
  rim_solve(s, &rr, in, v0, lower, P);
  if (count == 1 && s->contact_mode == MODE_FREE_CONTACT && !plastic && -dot3(v0 + 3 * point, n) > BOUNCE_SPEED) {
    /* Poisson's restitution: the restitution phase gives back e times the compression's whole impulse, so the
     * kinetic energy never grows (it changes by (e^2 - 1)/2 P.W.P, or less while sliding).  Newton's law on the
     * normal velocity with Coulomb friction can add energy (Kane's paradox): 25 deg at 60 deg, mu = 0.6 bounced
     * higher and higher (0.13, 0.23, 0.32, 0.43 N s). */
    for (i = 0; i < 3 * NRIM; ++i) P[i] *= 1.0 + s->rigid[RIGID_RESTITUTION];
  }
  apply_rim_impulse(&rr, P, x);
  rim_velocities(&rr, x + X_Z, v);
  mode_from_impulse(s, &g, in, P, v, STICK_SPEED);
  /* An impact on one rim point that lifts its neighbour the mode held, still at the surface: the foot rocks about
   * that side of its rim (a rocking block's plastic impacts, kept going by the push: 467 impacts in 25 deg at
   * 60 deg's run, one every 3.5 ms).  It rests from the next sample on (rests).  A sole that slaps down across its
   * rim (the paper's case: from rim point 4 onto 0) is no rocking on a side: it lands flat, event-driven. */
  for (i = 0; i < 2; ++i)
    if (held_before[i] >= 0 && ((held_before[i] - point + NRIM) % NRIM == 1 || (point - held_before[i] + NRIM) % NRIM == 1) &&
        held_before[i] != s->contact_point && held_before[i] != s->contact_other &&
        s->contact_mode != MODE_FLAT_CONTACT && g.gaps[held_before[i]] <= REST_MARGIN && s->resting < 1) {
      /* rocking once each way: the first impact is remembered (-(1 + NRIM lifted + landed)), the one back rests */
      s->resting = s->resting == -(1 + NRIM * point + held_before[i]) ? 1 : -(1 + NRIM * held_before[i] + point);
      break;
    }
  for (i = 0; i < 3 * NRIM; ++i) total[i % 3] += P[i];
  if (s->contact_mode == MODE_FREE_CONTACT && dot3(P + 3 * point, n) > 0.0) bounced = BOUNCED;
  return sm_event_value(s, t, s->contact_mode == MODE_FLAT_CONTACT ? EV_FLAT : EV_TOUCHDOWN,
                        s->contact_mode == MODE_LINE_CONTACT ? NRIM * (1 + s->contact_point) + s->contact_other
                                                             : point + bounced,
                        sqrt(dot3(total, total)));
}

/* The rim's impulses P (at geometry g) added to sums (none: NULL): their moment about the foot's origin (inertial,
 * sums[0..2]), then each point's impulse (3 per point). */
static void add_impulses(const sm_sim *s, const foot_geometry *g, const double *P, double *sums) {
  int i, k;
  if (!sums) return;
  for (i = 0; i < 3 * NRIM; ++i) sums[3 + i] += P[i];
  for (i = 0; i < NRIM; ++i) {
    double r[3], rP[3];
    rotate(g->R, rim_point(s, i), r);
    cross3(r, P + 3 * i, rP);
    for (k = 0; k < 3; ++k) sums[k] += rP[k];
  }
}

/* A time step of hp from x into out where the event-driven model has no consistent sliding force (Painlevé's
 * paradox: the sliding compliance n W (n - mu s) at or below PAINLEVE_STOP of n W n): the Stewart-Trinkle /
 * Anitescu-Potra step.  The rim's impulse P (rim_solve, each point's friction cone) is applied at the step's start
 * and the step then taken free of the contact (the stops held), P such that every point near the surface ends
 * on or above it, and one that would have gone into it ends at rest on it or leaving: n v >= max(0, n v_free -
 * gap_free / hp) (v_free, gap_free: after the step with no impulse; v: the Delassus prediction v_free + W P).
 * The momentum changes by the surface's impulse P exactly; the mode after is the points P holds.  sums (or NULL):
 * the impulses added (add_impulses). */
static int time_step(sm_sim *s, const double *x, double hp, double *out, double *sums) {
  const double *n = s->surface + SURFACE_NORMAL;
  double x_free[NX], xs[NX], mode[NMODE], v_free[3 * NRIM], v[3 * NRIM], lower[NRIM], P[3 * NRIM];
  foot_geometry gf, ge;
  rim_rows rr;
  int in[NRIM], i, rc;
  clear_contact(s);
  mode_vector(s, mode);
  if ((rc = step(s, x, mode, hp, x_free)) || (rc = geometry(s, x_free, &gf)) || (rc = rim_jacobian(s, x, &rr)))
    return rc;
  rim_velocities(&rr, x_free + X_Z, v_free);
  for (i = 0; i < NRIM; ++i) {
    const double vn = dot3(v_free + 3 * i, n);
    in[i] = gf.gaps[i] < TOO_DEEP;
    lower[i] = vn - gf.gaps[i] / hp;
    if (gf.gaps[i] <= 0.0 && lower[i] < 0.0) lower[i] = 0.0;
  }
  rim_solve(s, &rr, in, v_free, lower, P);
  add_impulses(s, &gf, P, sums); /* applied at x; gf's rotation is x's to O(omega hp) */
  memcpy(xs, x, sizeof xs);
  apply_rim_impulse(&rr, P, xs);
  if ((rc = step(s, xs, mode, hp, out)) || (rc = geometry(s, out, &ge)) || (rc = rim_jacobian(s, out, &rr)))
    return rc;
  rim_velocities(&rr, out + X_Z, v);
  {
    /* The points it holds end at rest, not still going in (at 6e-5 m/s, the mode's rows would then have let
     * them 1e-6 m in): a plastic impulse on them at the step's end, the same solve. */
    double P2[3 * NRIM], zero[NRIM] = {0};
    int held[NRIM], any = 0;
    for (i = 0; i < NRIM; ++i) {
      held[i] = in[i] && (dot3(P + 3 * i, n) > 0.0 || ge.gaps[i] <= AT_THE_SURFACE);
      any |= held[i] && dot3(v + 3 * i, n) < 0.0;
    }
    if (any) {
      rim_solve(s, &rr, held, v, zero, P2);
      add_impulses(s, &ge, P2, sums);
      apply_rim_impulse(&rr, P2, out);
      rim_velocities(&rr, out + X_Z, v);
      for (i = 0; i < 3 * NRIM; ++i) P[i] += P2[i];
    }
  }
  mode_from_impulse(s, &ge, in, P, v, STICK_SPEED);
  return 0;
}

/* Joint `joint` at x past its `side` end (+1 upper): the impulse that reverses its rate with the stop's
 * restitution, the contact's rows and the stops already held keeping their velocities.  The contact's share must
 * push (complementarity at the impulse level): where it would pull, the contact lets go of what pulls (the foot
 * leaves, a line turns about its end, a sole onto its side) and the impact is solved again. */
static int stop_impact(sm_sim *s, double *x, int joint, int side, double t) {
  double mode[NMODE], target[6 + NSTOPS] = {0}, keep[6 + NSTOPS], impulse[6 + NSTOPS], x0[NX], w[6];
  const double v = x[X_Z + stop_z[joint]];
  const int bounces = fabs(v) > s->rigid[RIGID_STOP_PLASTIC + joint];
  foot_geometry g;
  long long a, b;
  int i, rc, tries;
  for (i = 0; i < 6; ++i) keep[i] = 1.0;
  for (i = 6; i < 6 + NSTOPS; ++i) keep[i] = 0.0; /* a held stop's target is rest */
  if ((rc = geometry(s, x, &g))) return rc;
  memcpy(x0, x, sizeof x0);
  s->held[joint] = side;
  target[6 + joint] = bounces ? -s->rigid[RIGID_STOP_RESTITUTION + joint] * v : 0.0;
  for (tries = 0;; ++tries) {
    int code;
    mode_vector(s, mode);
    if ((rc = impact(s, x, mode, target, keep, impulse))) return rc;
    row_wrench(&g, mode, impulse, w);
    if ((code = release_wanted(s, &g, w, &a, &b)) == KEEP || tries == 3) break; /* free at the 3rd at most */
    memcpy(x, x0, sizeof x0);
    if ((rc = release(s, &g, code, a, b, t))) return rc;
  }
  if (bounces) s->held[joint] = 0;
  return sm_event_value(s, t, EV_END_STOP, 2 * joint + (side > 0) + (bounces ? BOUNCED : 0), fabs(v));
}

/* The first joint past an end of its travel that no stop holds, or -1. */
static int stop_crossed(const sm_sim *s, const double *x, int *side) {
  int j;
  for (j = 0; j < NSTOPS; ++j) {
    const double lo = s->rigid[RIGID_TRAVEL + 2 * j], hi = s->rigid[RIGID_TRAVEL + 2 * j + 1], c = x[stop_q[j]];
    if (!s->held[j] && !(lo <= c && c <= hi)) {
      *side = c > hi ? 1 : -1;
      return j;
    }
  }
  return -1;
}

/* The lowest rim point under the surface (deeper than CROSSING_DEPTH) and going into it that the mode does not
 * hold (-1 if none): any when free, another than
 * the edge's or the line's points; a flat foot holds them all. */
static long long new_contact(const sm_sim *s, const foot_geometry *g) {
  long long i, lowest = -1;
  if (s->contact_mode == MODE_FLAT_CONTACT) return -1;
  for (i = 0; i < NRIM; ++i)
    if (i != s->contact_point && i != s->contact_other && g->gaps[i] < -CROSSING_DEPTH &&
        (lowest < 0 || g->gaps[i] < g->gaps[lowest])) {
      double r[3], w_r[3];
      rotate(g->R, rim_point(s, i), r);
      cross3(g->twist + 3, r, w_r);
      if (dot3(g->twist, s->surface + SURFACE_NORMAL) + dot3(w_r, s->surface + SURFACE_NORMAL) < 0.0) lowest = i;
    }
  return lowest;
}

static int contact_crossed(const sm_sim *s, const foot_geometry *g) { return new_contact(s, g) >= 0; }

/* Whether a step of h from x ends past the crossing (a contact, or else a stop). */
static int crossed_after(sm_sim *s, const double *x, const double *mode, double h, int contact, int *crossed) {
  double y[NX];
  foot_geometry g;
  int rc, side;
  if ((rc = step(s, x, mode, h, y))) return rc;
  if (!contact) {
    *crossed = stop_crossed(s, y, &side) >= 0;
    return 0;
  }
  if ((rc = geometry(s, y, &g))) return rc;
  *crossed = contact_crossed(s, &g);
  return 0;
}

/* The fraction of a step of h from x at which the crossing first shows: bisection to 2^-BISECTIONS.  A crossing
 * already there at the first 2^-BISECTIONS of the step (a foot that tips and lands flat again at once) is
 * where bisection ends too, found in one step instead of BISECTIONS. */
static int locate(sm_sim *s, const double *x, const double *mode, double h, int contact, double *frac) {
  const double first = ldexp(1.0, -BISECTIONS);
  double lo = 0.0, hi = 1.0;
  int i, rc, crossed;
  if ((rc = crossed_after(s, x, mode, first * h, contact, &crossed))) return rc;
  if (crossed) {
    *frac = first;
    return 0;
  }
  for (i = 0; i < BISECTIONS; ++i) {
    const double mid = 0.5 * (lo + hi);
    if ((rc = crossed_after(s, x, mode, mid * h, contact, &crossed))) return rc;
    if (crossed) hi = mid; else lo = mid;
  }
  *frac = hi;
  return 0;
}

/* The contact point p of a mode (the rim point on an edge, the sole's centre) and its velocity along the surface vt. */
static void contact_point(const sm_sim *s, long long mode, long long point, long long other, const foot_geometry *g,
                          double *p, double *vt) {
  const double *n = s->surface + SURFACE_NORMAL;
  double foot[3], r[3], w_r[3], vn;
  int i;
  mode_point(s, mode, point, other, foot);
  rotate(g->R, foot, r);
  cross3(g->twist + 3, r, w_r);
  for (i = 0; i < 3; ++i) {
    p[i] = g->pos[i] + r[i];
    vt[i] = g->twist[i] + w_r[i];
  }
  vn = dot3(vt, n);
  for (i = 0; i < 3; ++i) vt[i] -= vn * n[i];
}

/* A sliding contact's normal compliance along its force, over the frictionless one: n W (n - mu s) / n W n, W the
 * point's inverse inertia (infinite when nothing slides).  Friction that leaves little of it is Painlevé's
 * paradox near: the sliding normal force grows as its inverse, and at zero no force is consistent with sliding. */
static int sliding_ratio(sm_sim *s, const double *x, double *ratio) {
  const double *n = s->surface + SURFACE_NORMAL, mu = s->surface[SURFACE_FRICTION];
  double W[9], mode[NMODE], Wn[3], along = 0.0, d_n;
  int i, rc;
  *ratio = INFINITY;
  if (!s->sliding || s->contact_mode == MODE_FREE_CONTACT) return 0;
  s->sliding = 0; /* the stuck mode: the point held on all three rows */
  mode_vector(s, mode);
  s->sliding = 1;
  if ((rc = point_compliance(s, x, mode, W))) return rc;
  rotate(W, n, Wn);
  d_n = dot3(n, Wn);
  for (i = 0; i < 3; ++i) along += s->slide_direction[i] * Wn[i]; /* s W n: W is symmetric */
  *ratio = (d_n - mu * along) / d_n;
  return 0;
}

/* Whether the rates r at geometry g (under the driver's mode) break complementarity: a held stop or a contact
 * point whose multiplier would pull. */
static int pulls(const sm_sim *s, const foot_geometry *g, const rates *r) {
  long long a, b;
  int i;
  for (i = 0; i < NSTOPS; ++i)
    if (s->held[i] && (double)s->held[i] * r->stop_force[i] > 0.0) return 1;
  return release_wanted(s, g, r->wrench, &a, &b) != KEEP;
}

/* Complementarity at x (time t, geometry g): stops and contact points whose multipliers would pull let go, one
 * at a time, each change solved again (a sole onto a line, a line onto an edge, the foot off), until every
 * multiplier held pushes.  r: the rates at x under `mode`, the mode vector the multipliers came from. */
static int settle(sm_sim *s, const double *x, const foot_geometry *g, double t, rates *r, double *mode) {
  int changes, i, rc;
  for (changes = 0;; ++changes) {
    int released = 0, code;
    long long a, b;
    mode_vector(s, mode);
    if ((rc = derivative(s, x, mode, r))) return rc;
    if (changes == 2 * NSTOPS + 4) return 0; /* each change lets go of something: at most this many */
    for (i = 0; i < NSTOPS; ++i)
      if (s->held[i] && (double)s->held[i] * r->stop_force[i] > 0.0) { /* a stop only pushes */
        if ((rc = sm_event_value(s, t, EV_END_STOP_LEFT, 2 * i + (s->held[i] > 0), 0.0))) return rc;
        s->held[i] = 0;
        released = 1;
      }
    if (released) continue;
    if ((code = release_wanted(s, g, r->wrench, &a, &b)) == KEEP) return 0;
    if ((rc = release(s, g, code, a, b, t))) return rc;
  }
}

/* After a step, at x (time t) with its geometry g: complementarity (settle), then slip or stick, from the
 * multipliers.  r: the rates at x under `mode`, the mode vector the multipliers came from. */
static int transition(sm_sim *s, const double *x, const foot_geometry *g, double t, rates *r, double *mode) {
  const double *n = s->surface + SURFACE_NORMAL, mu = s->surface[SURFACE_FRICTION];
  double f[3], ft[3], fn, p[3], vt[3], speed, ft_norm;
  int i, rc;
  if ((rc = settle(s, x, g, t, r, mode))) return rc;
  if (s->contact_mode == MODE_FREE_CONTACT) return 0;
  memcpy(f, r->wrench, sizeof f);
  fn = dot3(f, n);
  for (i = 0; i < 3; ++i) ft[i] = f[i] - fn * n[i];
  contact_point(s, s->contact_mode, s->contact_point, s->contact_other, g, p, vt);
  speed = sqrt(dot3(vt, vt));
  ft_norm = sqrt(dot3(ft, ft));
  if (!s->sliding && ft_norm > mu * fn) {
    s->sliding = 1;
    for (i = 0; i < 3; ++i) s->slide_direction[i] = speed > 1e-12 ? vt[i] / speed : -ft[i] / ft_norm;
    return sm_event_value(s, t, EV_SLIP, s->contact_mode, 0.0);
  }
  if (s->sliding) {
    if (speed < STICK_SPEED || dot3(vt, s->slide_direction) < 0.0) {
      s->sliding = 0;
      on_surface(s, p, s->anchor);
      return sm_event_value(s, t, EV_STICK, s->contact_mode, 0.0);
    }
    for (i = 0; i < 3; ++i) s->slide_direction[i] = vt[i] / speed;
  }
  return 0;
}

/* Whether a step from x to y under a contact made the surface's impulse pull: its mean normal force negative. */
static int pulled(const sm_sim *s, const double *x, const double *y) {
  double d[3];
  int i;
  if (s->contact_mode == MODE_FREE_CONTACT) return 0;
  for (i = 0; i < 3; ++i) d[i] = y[X_IMPULSE + i] - x[X_IMPULSE + i];
  return dot3(d, s->surface + SURFACE_NORMAL) < 0.0;
}

/* Whether anything is held whose multiplier could pull: a contact or a stop. */
static int holds_anything(const sm_sim *s) {
  int i;
  if (s->contact_mode != MODE_FREE_CONTACT) return 1;
  for (i = 0; i < NSTOPS; ++i)
    if (s->held[i]) return 1;
  return 0;
}

/* Whether a multiplier pulls after a step of h from x under `mode` (pulls). */
static int pulls_after(sm_sim *s, const double *x, const double *mode, double h, int *pulling) {
  double y[NX];
  foot_geometry g;
  rates r;
  int rc;
  if ((rc = step(s, x, mode, h, y)) || (rc = geometry(s, y, &g)) || (rc = derivative(s, y, mode, &r))) return rc;
  *pulling = pulls(s, &g, &r);
  return 0;
}

/* The fraction of a step of h from x (whose end pulls) at which a multiplier first pulls: bisection to
 * 2^-RELEASE_BISECTIONS of the step, so that the force a sample averages is the pushing one to that. */
static int locate_release(sm_sim *s, const double *x, const double *mode, double h, double *frac) {
  double lo = 0.0, hi = 1.0;
  int i, rc, pulling;
  for (i = 0; i < RELEASE_BISECTIONS; ++i) {
    const double mid = 0.5 * (lo + hi);
    if ((rc = pulls_after(s, x, mode, mid * h, &pulling))) return rc;
    if (pulling) hi = mid; else lo = mid;
  }
  *frac = hi;
  return 0;
}

/* Whether a sliding contact's slip has turned against its direction at geometry g (Coulomb: it stuck on the way). */
static int slip_reversed(const sm_sim *s, const foot_geometry *g) {
  double p[3], vt[3];
  if (!s->sliding || s->contact_mode == MODE_FREE_CONTACT) return 0;
  contact_point(s, s->contact_mode, s->contact_point, s->contact_other, g, p, vt);
  return dot3(vt, s->slide_direction) < 0.0;
}

/* The fraction of a step of h from x (at whose end the slip has reversed) at which it reverses: bisection to
 * 2^-RELEASE_BISECTIONS.  Sliding on across it, friction pushes the point the other way for the rest of the step
 * (RK4 across that: momentum 5e-6 N s off a step). */
static int locate_reversal(sm_sim *s, const double *x, const double *mode, double h, double *frac) {
  double lo = 0.0, hi = 1.0, y[NX];
  foot_geometry g;
  int i, rc;
  for (i = 0; i < RELEASE_BISECTIONS; ++i) {
    const double mid = 0.5 * (lo + hi);
    if ((rc = step(s, x, mode, mid * h, y)) || (rc = geometry(s, y, &g))) return rc;
    if (slip_reversed(s, &g)) hi = mid; else lo = mid;
  }
  *frac = hi;
  return 0;
}

/* Whether a line contact's wrench w (force, moment about the foot's origin) at geometry g is one its two rim points
 * can give: both normal forces push (release_wanted) and the friction it asks for lies in their cones.  The line's
 * rows hold its turning about n without bound; two points at +-L/2 give a moment m_n about n only by tangential
 * forces (m_n / L each way) beside their share of the line's tangential force, f_i / f_n of it: each within
 * mu f_i.  On 15 deg at 135 deg the line held 0.39 N m about n, twenty times what its points' friction gives
 * (mu f_n L / 2 = 0.018 N m), and the moment that came with it made one end pull (-3 N). */
static int line_holds(const sm_sim *s, const foot_geometry *g, const double *w) {
  const double *n = s->surface + SURFACE_NORMAL, mu = s->surface[SURFACE_FRICTION], fn = dot3(w, n);
  double rA[3], rB[3], rM[3], l[3], ax[3], m[3], rf[3], ft[3], L, ma, ends[2];
  long long a, b;
  int i, k;
  if (release_wanted(s, g, w, &a, &b) != KEEP) return 0;
  rotate(g->R, rim_point(s, s->contact_point), rA);
  rotate(g->R, rim_point(s, s->contact_other), rB);
  for (i = 0; i < 3; ++i) rM[i] = 0.5 * (rA[i] + rB[i]), l[i] = rB[i] - rA[i], ft[i] = w[i] - fn * n[i];
  L = sqrt(dot3(l, l));
  line_axes(s, g->R, s->contact_point, s->contact_other, l, ax);
  cross3(rM, w, rf);
  for (i = 0; i < 3; ++i) m[i] = w[3 + i] - rf[i];
  ma = dot3(m, ax);
  ends[0] = 0.5 * fn - ma / L, ends[1] = 0.5 * fn + ma / L;
  for (k = 0; k < 2; ++k)
    if (sqrt(dot3(ft, ft)) * ends[k] / fn + fabs(dot3(m, n)) / L > mu * ends[k]) return 0;
  return 1;
}

typedef struct { /* the driver's contact mode, as enter_mode sets it */
  long long mode, point, other, sliding;
  double anchor[3], anchor_rotation[9], slide_direction[3];
} contact_state;

static contact_state keep_contact(const sm_sim *s) {
  contact_state c;
  c.mode = s->contact_mode, c.point = s->contact_point, c.other = s->contact_other, c.sliding = s->sliding;
  memcpy(c.anchor, s->anchor, sizeof c.anchor);
  memcpy(c.anchor_rotation, s->anchor_rotation, sizeof c.anchor_rotation);
  memcpy(c.slide_direction, s->slide_direction, sizeof c.slide_direction);
  return c;
}

static void restore_contact(sm_sim *s, const contact_state *c) {
  s->contact_mode = c->mode, s->contact_point = c->point, s->contact_other = c->other, s->sliding = c->sliding;
  memcpy(s->anchor, c->anchor, sizeof c->anchor);
  memcpy(s->anchor_rotation, c->anchor_rotation, sizeof c->anchor_rotation);
  memcpy(s->slide_direction, c->slide_direction, sizeof c->slide_direction);
}

/* Whether the sample from x (geometry g) goes in time steps of the rim's complementarity (resting): two or more
 * rim points within REST_MARGIN of the surface that the event-driven modes cannot hold, an edge (or nothing)
 * with another point at the surface, or a line its points cannot hold (line_holds).  There the event-driven model
 * chattered: on 15 deg at 135 deg an impact on one rim point lifted the other (the plastic impulse's answer, a
 * rocking block's), the line that formed let go at the next sample, 9,930 events in a run, while the compliant
 * foot rests on the two.  Persistent multi-point contact is what time stepping is for (Moreau-Jean: the contacts
 * near the surface in every step's complementarity problem, as ODE, Bullet, MuJoCo and Drake solve it); the
 * event-driven modes keep what they hold exactly (a flat sole, a line that holds, an edge alone, flight). */
static int rests(sm_sim *s, const double *x, const foot_geometry *g, int *rest, int *line_held) {
  int i, near = 0, rc;
  *rest = 0;
  *line_held = 0;
  if (s->contact_mode == MODE_FLAT_CONTACT) return 0;
  for (i = 0; i < NSTOPS; ++i)
    if (s->held[i]) return 0; /* a stop's multiplier and impacts: the event-driven steps */
  for (i = 0; i < NRIM; ++i) near += g->gaps[i] <= REST_MARGIN;
  if (near < 2) return 0;
  if (s->contact_mode == MODE_LINE_CONTACT) {
    double mode[NMODE];
    rates r;
    mode_vector(s, mode);
    if ((rc = derivative(s, x, mode, &r))) return rc;
    if (line_holds(s, g, r.wrench)) {
      *line_held = 1;
      return 0;
    }
  }
  *rest = 1;
  return 0;
}

/* One sensor period from s->x under s->u, split at each impact in it; then the transition at its end.
 * g: the geometry at the end; r: the rates there under the mode vector `used`. */
static int advance(sm_sim *s, double t, foot_geometry *g, rates *r, double *used) {
  const double h = s->h_s;
  double x[NX], trial[NX], mode[NMODE], start_p[3], start_vt[3], done = 0.0;
  int was_sliding, rc, side, joint;
  memcpy(x, s->x, sizeof x);
  {
    /* Resting (rests): the sample in time steps, the mode after each the points its impulse holds; no events but
     * the foot's leaving.  A joint that reaches its stop hands the rest of the sample to the event-driven steps. */
    foot_geometry g0;
    int rest = 0;
    if (s->resting >= 1) {
      /* A line its points can hold takes the foot back after LINE_HELD samples in a row (hysteresis: a line that
       * holds for a sample between two rocking impacts let go again at once, 274 events instead of 85 on 15 deg
       * at 135 deg); anything else that the event-driven modes hold, at once. */
      int line_held;
      if ((rc = geometry(s, x, &g0)) || (rc = rests(s, x, &g0, &rest, &line_held))) return rc;
      s->resting = rest ? 1 : line_held && s->resting < LINE_HELD ? s->resting + 1 : 0;
    }
    if (s->resting >= 1) {
      const long long before = s->contact_mode, before_point = s->contact_point, before_other = s->contact_other;
      double sums[3 + 3 * NRIM] = {0.0}, impulse0[3], p0[3], vt0[3];
      int k;
      memcpy(impulse0, x + X_IMPULSE, sizeof impulse0);
      contact_point(s, s->contact_mode, s->contact_point, s->contact_other, &g0, p0, vt0);
      for (k = 0; k < REST_PIECES; ++k) {
        const contact_state kept = keep_contact(s);
        if ((rc = time_step(s, x, h / REST_PIECES, trial, sums))) return rc;
        if (stop_crossed(s, trial, &side) >= 0) { /* the piece not taken: nor its mode */
          restore_contact(s, &kept);
          break;
        }
        ++s->time_steps;
        memcpy(x, trial, sizeof x);
      }
      done = (double)k / REST_PIECES;
      if (k == REST_PIECES) {
        int i, all[NRIM];
        double v[3 * NRIM];
        rim_rows rr;
        memcpy(s->x, x, sizeof x);
        if ((rc = geometry(s, s->x, g)) || (rc = rim_jacobian(s, s->x, &rr))) return rc;
        /* the mode: the points that pushed over the sample (a resting point's impulse comes and goes between the
         * pieces, at a few nm from the surface) */
        rim_velocities(&rr, s->x + X_Z, v);
        {
          /* the points that pushed or lie at the surface end the sample at rest on it or leaving (a plastic
           * impulse on them, the same solve): the mode that follows holds them from there without drift */
          double P2[3 * NRIM], zero[NRIM] = {0};
          int any = 0;
          for (i = 0; i < NRIM; ++i) {
            all[i] = dot3(sums + 3 + 3 * i, s->surface + SURFACE_NORMAL) > 0.0 || g->gaps[i] <= AT_THE_SURFACE;
            any |= all[i] && dot3(v + 3 * i, s->surface + SURFACE_NORMAL) < 0.0;
          }
          if (any) {
            rim_solve(s, &rr, all, v, zero, P2);
            add_impulses(s, g, P2, sums);
            apply_rim_impulse(&rr, P2, s->x);
            rim_velocities(&rr, s->x + X_Z, v);
          }
        }
        for (i = 0; i < NRIM; ++i) all[i] = 1;
        mode_from_impulse(s, g, all, sums + 3, v, INFINITY);
        if (s->contact_mode != MODE_FREE_CONTACT && s->contact_mode == before && s->contact_point == before_point &&
            s->contact_other == before_other && s->sliding) { /* the path its contact point slid, as below */
          double p[3], vt[3], d[3], dn;
          contact_point(s, s->contact_mode, s->contact_point, s->contact_other, g, p, vt);
          for (i = 0; i < 3; ++i) d[i] = p[i] - p0[i];
          dn = dot3(d, s->surface + SURFACE_NORMAL);
          for (i = 0; i < 3; ++i) d[i] -= dn * s->surface[SURFACE_NORMAL + i];
          s->slid_total += sqrt(dot3(d, d));
        }
        /* the reading: the sample's mean force and moment, from the time steps' impulses */
        mode_vector(s, used);
        memset(r, 0, sizeof *r);
        for (i = 0; i < 3; ++i) r->wrench[i] = (s->x[X_IMPULSE + i] - impulse0[i]) / h, r->wrench[3 + i] = sums[i] / h;
        if (before != MODE_FREE_CONTACT && s->contact_mode == MODE_FREE_CONTACT)
          return sm_event_value(s, t + h, EV_LIFTOFF, before, 0.0);
        return 0;
      }
    }
  }
  if (holds_anything(s)) { /* the new command may make a multiplier pull: complementarity before the step */
    foot_geometry g0;
    rates r0;
    if ((rc = geometry(s, x, &g0)) || (rc = settle(s, x, &g0, t, &r0, mode))) return rc;
  }
  was_sliding = s->sliding && s->contact_mode != MODE_FREE_CONTACT;
  if (was_sliding) { /* where the sliding point starts, for the path it slides */
    foot_geometry g0;
    if ((rc = geometry(s, x, &g0))) return rc;
    contact_point(s, s->contact_mode, s->contact_point, s->contact_other, &g0, start_p, start_vt);
  }
  {
    const long long start_mode = s->contact_mode, start_point = s->contact_point, start_other = s->contact_other;
    int impacts = 0, pieces = 0, finish = 0, stiff = 0, chattered = 0;
    for (;;) {
      const double rest = (1.0 - done) * h;
      double piece = rest, frac_contact = 2.0, frac_stop = 2.0, frac_release = 2.0, frac, t_event, ratio;
      mode_vector(s, mode);
      /* Near Painlevé's paradox (a sliding contact's ratio near or below zero) the sliding normal force grows as
       * the ratio's inverse: under PAINLEVE_NEAR pieces of the step follow it (whole RK4 steps across it blew the
       * rates up to 400 rad/s); under PAINLEVE_STOP (or below zero) the event-driven model has no answer. */
      if ((rc = sliding_ratio(s, x, &ratio))) return rc;
      if (ratio < PAINLEVE_STOP || impacts >= CHATTER || stiff) {
        chattered |= impacts >= CHATTER;
        /* At or past the paradox (no consistent sliding force, or one growing without bound), or where the modes
         * chatter (a point that lands at no impulse and lets go at once: the acceleration-level problem has no
         * consistent mode): the rest of the step is time steps of the rim's complementarity (time_step), which
         * have an answer there. */
        if (pieces < 4 * PIECES && rest > 1.5 * h / PIECES) piece = h / PIECES; /* its error O(piece^2) */
        if ((rc = time_step(s, x, piece, trial, NULL)) || (rc = geometry(s, trial, g))) return rc;
        ++s->time_steps;
        if (piece == rest) break;
        memcpy(x, trial, sizeof x);
        done += piece / h;
        ++pieces;
        continue;
      }
      if ((ratio < PAINLEVE_NEAR || fabs(x[X_Z + Z_THETA1_DOT]) > FAST_RATE || fabs(x[X_Z + Z_PHI_DOT]) > FAST_RATE) && pieces < 4 * PIECES &&
          rest > 1.5 * h / PIECES)
        piece = h / PIECES;
      if ((rc = step(s, x, mode, piece, trial)) || (rc = geometry(s, trial, g))) return rc;
      if (pulled(s, x, trial)) { /* RK4 across a push this stiff is no answer (a jam developing): time steps are */
        stiff = 1;
        continue;
      }
      if (contact_crossed(s, g) && (rc = locate(s, x, mode, piece, 1, &frac_contact))) return rc;
      if (stop_crossed(s, trial, &side) >= 0 && (rc = locate(s, x, mode, piece, 0, &frac_stop))) return rc;
      if (frac_contact > 1.0 && frac_stop > 1.0 && holds_anything(s)) {
        rates rt;
        if ((rc = derivative(s, trial, mode, &rt))) return rc;
        if (pulls(s, g, &rt) && (rc = locate_release(s, x, mode, piece, &frac_release))) return rc;
      }
      if (frac_contact > 1.0 && frac_stop > 1.0 && frac_release > 1.0 && slip_reversed(s, g)) {
        /* the slip stops inside the piece: stick there (the rest of the step stuck, or sliding again when the
         * friction cone cannot hold it: the transition at the step's end) */
        double frac_stick;
        foot_geometry ge;
        double p[3], vt[3];
        if ((rc = locate_reversal(s, x, mode, piece, &frac_stick))) return rc;
        if ((rc = step(s, x, mode, frac_stick * piece, trial)) || (rc = geometry(s, trial, &ge))) return rc;
        memcpy(x, trial, sizeof x);
        done += frac_stick * piece / h;
        s->sliding = 0;
        contact_point(s, s->contact_mode, s->contact_point, s->contact_other, &ge, p, vt);
        on_surface(s, p, s->anchor);
        if ((rc = sm_event_value(s, t + done * h, EV_STICK, s->contact_mode, 0.0))) return rc;
        if (++impacts == EVENTS_PER_STEP || done >= 1.0) {
          finish = 1;
          break;
        }
        continue;
      }
      if (frac_release <= 1.0) { /* a multiplier turns to pull inside the piece: let go there */
        foot_geometry ge;
        rates re;
        if ((rc = step(s, x, mode, frac_release * piece, trial)) || (rc = geometry(s, trial, &ge))) return rc;
        memcpy(x, trial, sizeof x);
        done += frac_release * piece / h;
        if ((rc = settle(s, x, &ge, t + done * h, &re, mode))) return rc;
        if (++impacts == EVENTS_PER_STEP || done >= 1.0) {
          finish = 1;
          break;
        }
        continue;
      }
      if (frac_contact > 1.0 && frac_stop > 1.0) {
        if (piece == rest) break; /* the step's end: trial, g its geometry */
        memcpy(x, trial, sizeof x);
        done += piece / h;
        ++pieces;
        continue;
      }
      frac = frac_contact <= frac_stop ? frac_contact : frac_stop; /* a tie: the contact first */
      if ((rc = step(s, x, mode, frac * piece, trial))) return rc;
      memcpy(x, trial, sizeof x);
      t_event = t + done * h + frac * piece;
      if (frac_contact <= frac_stop) {
        foot_geometry ge;
        long long lowest;
        if ((rc = geometry(s, x, &ge))) return rc;
        lowest = new_contact(s, &ge);
        /* The step's last impact is plastic: a foot that bounces again and again inside one step is pressed
         * onto the surface (bounces without end in finite time, as a ball dropped with e < 1), and what follows
         * the last impact is integrated in its mode, not into the surface. */
        rc = lowest < 0 ? 0 : contact_impact(s, x, lowest, t_event, impacts + 1 == EVENTS_PER_STEP);
      } else {
        joint = stop_crossed(s, x, &side);
        rc = stop_impact(s, x, joint, side, t_event);
      }
      if (rc) return rc;
      done += frac * piece / h;
      if (++impacts == EVENTS_PER_STEP || done >= 1.0) {
        finish = 1;
        break;
      }
    }
    /* the step's end after an impact: what remains of it (g its geometry) */
    if (finish) {
      if (done < 1.0) {
        mode_vector(s, mode);
        if ((rc = step(s, x, mode, (1.0 - done) * h, trial))) return rc; /* into trial: no aliased arguments */
        while (pulled(s, x, trial) && done < 1.0) { /* as above: the rest in time steps */
          const double piece = (1.0 - done) * h > 1.5 * h / PIECES ? h / PIECES : (1.0 - done) * h;
          if ((rc = time_step(s, x, piece, trial, NULL))) return rc;
          ++s->time_steps;
          memcpy(x, trial, sizeof x);
          done += piece / h;
        }
      } else {
        memcpy(trial, x, sizeof x);
      }
      if ((rc = geometry(s, trial, g))) return rc;
    }
    memcpy(s->x, trial, sizeof trial);
    /* Modes that chattered rest from the next sample on, as long as the foot rests (rests): hysteresis, so that
     * the event-driven modes do not take it up again at the next sample and chatter as before. */
    if (chattered) s->resting = 1;
    if (was_sliding) { /* the path the contact point slid, along the surface, in the mode the step began in */
      double p[3], vt[3], d[3], dn;
      int i;
      contact_point(s, start_mode, start_point, start_other, g, p, vt);
      for (i = 0; i < 3; ++i) d[i] = p[i] - start_p[i];
      dn = dot3(d, s->surface + SURFACE_NORMAL);
      for (i = 0; i < 3; ++i) d[i] -= dn * s->surface[SURFACE_NORMAL + i];
      s->slid_total += sqrt(dot3(d, d));
    }
  }
  return transition(s, s->x, g, t + h, r, used);
}

/* After a period at s->x: the sensor's reading (mean force over the period, the constraint's moment), the peak
 * push, the checks.  r: the rates at s->x under the mode now; impulse_before: x's surface impulse at its start. */
static int sense(sm_sim *s, const foot_geometry *g, const rates *r, const double *impulse_before, double t) {
  double force[3], lowest = g->gaps[0];
  int i, rc;
  const double push = dot3(s->surface + SURFACE_NORMAL, r->wrench);
  if (push > s->peak) s->peak = push;
  if ((rc = sm_check_state(s, t))) return rc;
  for (i = 1; i < NRIM; ++i) lowest = g->gaps[i] < lowest ? g->gaps[i] : lowest;
  if (-lowest > TOO_DEEP) {
    s->fail_t = t;
    s->fail_value = -lowest;
    return SM_TOO_DEEP;
  }
  s->gap = lowest;
  for (i = 0; i < 3; ++i) force[i] = (s->x[X_IMPULSE + i] - impulse_before[i]) / s->h_s;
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
  mode_vector(s, now);
  if (memcmp(used, now, sizeof now) && (rc = derivative(s, s->x, now, &r))) return rc; /* the mode changed */
  return sense(s, &g, &r, impulse_before, t + s->h_s);
}

static void record(sm_sim *s, long long k) {
  const long long touching = s->contact_mode == MODE_FLAT_CONTACT   ? NRIM
                             : s->contact_mode == MODE_LINE_CONTACT ? 2
                                                                    : s->contact_mode == MODE_EDGE_CONTACT;
  memcpy(s->rec_x + NX * k, s->x, sizeof s->x);
  memcpy(s->rec_u + 5 * k, s->u, sizeof s->u);
  memcpy(s->rec_force + 3 * k, s->wrench, 3 * sizeof(double));
  memcpy(s->rec_foot + 6 * k, s->foot, sizeof s->foot);
  s->rec_fric[3 * k] = (double)touching;
  s->rec_fric[3 * k + 1] = touching && s->sliding;
  s->rec_fric[3 * k + 2] = s->slid_total;
  s->rec_flags[2 * k] = s->saturated;
  s->rec_flags[2 * k + 1] = s->phase;
}

int sm_rigid_start(sm_sim *s) {
  double mode[NMODE], impulse_now[3];
  foot_geometry g;
  rates r;
  int rc;
  if ((rc = sm_start(s))) return rc;
  s->slid_total = 0.0;
  s->time_steps = 0;
  s->resting = 0;
  memset(s->held, 0, sizeof s->held);
  clear_contact(s);
  mode_vector(s, mode);
  if ((rc = geometry(s, s->x, &g)) || (rc = derivative(s, s->x, mode, &r))) return rc;
  memcpy(impulse_now, s->x + X_IMPULSE, sizeof impulse_now); /* the reading's mean force is 0 before the first period */
  return sense(s, &g, &r, impulse_now, 0.0);
}

int sm_rigid_step(sm_sim *s, const double *command) {
  const double t = (double)s->k * s->h_s;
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
    const double t = (double)k * s->h_s;
    int i, rc;
    if (s->interrupt) return SM_INTERRUPTED;
    if (s->resume) {
      s->resume = 0;
      if ((rc = sm_apply_command(s, s->raw, t))) return rc;
    } else {
      sm_sample_start(s, k); /* paced (real time) before the sample is recorded, as sm_run does */
      record(s, k);
      if (k == s->n_samples) {
        sm_run_done(s, k);
        return SM_DONE;
      }
      for (i = 0; i < 6; ++i) s->sensor_sum[i] += s->reading[i];
      if (k % s->per_ctrl == 0) {
        const double count = k == 0 ? 1.0 : (double)s->per_ctrl;
        static const double loop[4] = {0.0, 0.0, 0.0, 0.0};
        double cstate[NCS], raw[5];
        for (i = 0; i < 6; ++i) s->average[i] = s->sensor_sum[i] / count;
        memset(s->sensor_sum, 0, sizeof s->sensor_sum);
        if (s->external) return SM_NEED_COMMAND;
        {
          const double *arg[SZ_ARG] = {s->cstate, &t, s->x, s->x + X_Z, s->average, s->control, s->p, loop};
          double *res[SZ_RES] = {cstate, raw};
          if ((s->aligned ? paper_control_aligned : paper_control)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
        }
        if ((rc = sm_take_command(s, t, cstate, raw))) return rc;
      }
    }
    if ((rc = period(s, t))) return rc;
    s->k++;
  }
}
