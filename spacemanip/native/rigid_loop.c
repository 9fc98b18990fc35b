/* The rigid contact model's horizon driver: the mode logic, impacts and event location around derive/rigid.py's
 * generated functions (the constrained dynamics of Eqs. 3-7 in every mode, one RK4 step, the impulse of a new
 * constraint, the foot's geometry).
 *
 * Modes of the foot (a disc of rim points):
 *   free   no contact;
 *   edge   one rim point on the surface, held (it can still pivot about it, which is how the compliance turns
 *          the foot flat) or sliding with Coulomb friction mu lambda_n against its slip;
 *   flat   the sole on the surface: the paper's constraint, contact point and orientation held (lambda_r,
 *          lambda_theta), or sliding with the normal and the rotations held.
 * A joint at an end stop adds a row q_j = its end.  A new contact is an impact: restitution on the normal (plastic
 * under BOUNCE_SPEED), plastic along the surface within the friction cone.  A joint reaching its stop is an impact
 * with the stop's restitution in which the contact keeps its velocity; a slow one (under stop_plastic) is plastic
 * and the stop holds the joint until its multiplier would pull.  Contact is left when the normal multiplier would
 * pull; a flat foot tips onto its edge when the moment it must carry exceeds lambda_n * radius; a stuck contact
 * slides when |lambda_t| > mu lambda_n, and sticks again under STICK_SPEED or when its slip reverses.
 *
 * One step per force-sensor sample, split at each impact inside it (located by bisection to 2^-24 of the rest of
 * the step, at most EVENTS_PER_STEP a step).  The sensor reads the mean force over its sample (an impact is an
 * impulse) and the constraint's moment.  Not generated: written by hand, compiled with generated/.
 */
#include <math.h>
#include <string.h>

#include "sm_driver.h"

/* Painlevé's paradox near (sliding_ratio): under NEAR a step goes in PIECES, under STOP (and above zero) the run
 * stops. */
#define PAINLEVE_NEAR 0.2
#define PAINLEVE_STOP 0.01
#define PIECES 16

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
    if (s->contact_mode == MODE_EDGE_CONTACT)
      memcpy(m + MODE_POINT, rim_point(s, s->contact_point), 3 * sizeof(double));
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
      for (i = 3; i < 6; ++i) m[MODE_ACTIVE + i] = 1.0;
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
  double target[6 + NSTOPS], keep[6 + NSTOPS], impulse[6 + NSTOPS], response[9 * (6 + NSTOPS)];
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

/* The impulse of the rows of `mode` to `target` (rows with keep = 1 keep their velocity), in the friction cone
 * when `cone` (an edge impact), applied to x's rates and surface impulse; the rows' impulses out in `impulse`. */
static int impact(sm_sim *s, double *x, const double *mode, const double *target, const double *keep, int cone,
                  double *impulse) {
  double response[9 * (6 + NSTOPS)], velocity[6 + NSTOPS];
  const double *arg[SZ_ARG] = {x, mode, target, keep, s->p};
  double *res[SZ_RES] = {impulse, response, velocity};
  int i, j, rc;
  if ((s->aligned ? rigid_impact_aligned : rigid_impact)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  if (cone) { /* outside the cone the point slides during the impact: mu ln along the sticking impulse's own way */
    const double *n = s->surface + SURFACE_NORMAL, mu = s->surface[SURFACE_FRICTION];
    const double ln = dot3(impulse, n);
    double lt[3], norm, d[3], W[9], Wd[3], sliding_ln;
    for (i = 0; i < 3; ++i) lt[i] = impulse[i] - ln * n[i];
    norm = sqrt(dot3(lt, lt));
    if (norm > mu * ln && !holds_a_stop(mode)) {
      /* The normal impulse still meets the normal target: n W (n + mu t) ln = n (target - v), W the point's
       * inverse inertia.  (The sticking impulse merely capped would leave the point moving into the surface.)
       * With a joint held at a stop its row shares the impulse: then the capped one, as before. */
      for (i = 0; i < 3; ++i) d[i] = n[i] + mu * lt[i] / norm;
      if ((rc = point_compliance(s, x, mode, W))) return rc;
      rotate(W, d, Wd);
      sliding_ln = (dot3(n, target) - dot3(n, velocity)) / dot3(n, Wd);
      for (i = 0; i < 3; ++i) impulse[i] = sliding_ln * d[i];
    } else if (norm > mu * ln) {
      for (i = 0; i < 3; ++i) impulse[i] = ln * n[i] + lt[i] * (mu * ln / norm);
    }
  }
  for (i = 0; i < 9; ++i)
    for (j = 0; j < 6 + NSTOPS; ++j) x[10 + i] += response[i + 9 * j] * impulse[j];
  /* The contact's impulse on the robot (T^T times the linear rows' impulses) counts in x's surface impulse. */
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) x[19 + i] += mode[MODE_ROWS + 3 * j + i] * impulse[j];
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
  s->contact_point = -1;
  s->sliding = 0;
  memset(s->anchor, 0, sizeof s->anchor);
  memset(s->slide_direction, 0, sizeof s->slide_direction);
  memset(s->anchor_rotation, 0, sizeof s->anchor_rotation);
  for (i = 0; i < 3; ++i) s->anchor_rotation[4 * i] = 1.0;
}

/* A new contact at x (time t): rim point `point` on the surface (edge) or the sole (flat); `plastic`: no bounce,
 * whatever the speed. */
static int contact_impact(sm_sim *s, double *x, int flat, long long point, double t, int plastic) {
  const double *n = s->surface + SURFACE_NORMAL;
  double mode[NMODE], target[6 + NSTOPS] = {0}, keep[6 + NSTOPS] = {0}, impulse[6 + NSTOPS], e = 0.0;
  foot_geometry g;
  int i, rc;
  if ((rc = geometry(s, x, &g))) return rc;
  clear_contact(s);
  s->contact_mode = flat ? MODE_FLAT_CONTACT : MODE_EDGE_CONTACT;
  s->contact_point = flat ? -1 : point;
  if (!flat) {
    double r[3], w_r[3], v[3], vn;
    rotate(g.R, rim_point(s, point), r);
    cross3(g.twist + 3, r, w_r);
    for (i = 0; i < 3; ++i) v[i] = g.twist[i] + w_r[i];
    vn = dot3(v, n);
    e = -vn > BOUNCE_SPEED && !plastic ? s->rigid[RIGID_RESTITUTION] : 0.0;
    for (i = 0; i < 3; ++i) target[i] = -e * vn * n[i];
  }
  mode_vector(s, mode);
  if ((rc = impact(s, x, mode, target, keep, !flat, impulse))) return rc;
  if (!flat) {
    double p[3];
    rotate(g.R, rim_point(s, point), p);
    for (i = 0; i < 3; ++i) p[i] += g.pos[i];
    on_surface(s, p, s->anchor);
    if ((rc = sm_event_value(s, t, EV_TOUCHDOWN, point + (e > 0.0 ? BOUNCED : 0), sqrt(dot3(impulse, impulse)))))
      return rc;
    if (e > 0.0) clear_contact(s); /* it bounces */
    return 0;
  }
  {
    /* Hold the sole exactly on the surface: the orientation at the impact turned by its tilt (Rodrigues). */
    const double sole[3] = {g.R[2], g.R[5], g.R[8]};
    double axis[3], sn, K[9], Q[9];
    int a, b, c;
    on_surface(s, g.pos, s->anchor);
    cross3(sole, n, axis);
    sn = sqrt(dot3(axis, axis));
    memcpy(s->anchor_rotation, g.R, sizeof g.R);
    if (sn > 1e-15) {
      const double angle = atan2(sn, dot3(sole, n)), co = cos(angle), si = sin(angle);
      for (i = 0; i < 3; ++i) axis[i] /= sn;
      K[0] = 0, K[1] = -axis[2], K[2] = axis[1], K[3] = axis[2], K[4] = 0, K[5] = -axis[0];
      K[6] = -axis[1], K[7] = axis[0], K[8] = 0;
      for (a = 0; a < 3; ++a)
        for (b = 0; b < 3; ++b) Q[3 * a + b] = (a == b ? co : 0.0) + (1.0 - co) * axis[a] * axis[b] + si * K[3 * a + b];
      for (a = 0; a < 3; ++a)
        for (b = 0; b < 3; ++b) {
          double acc = 0.0;
          for (c = 0; c < 3; ++c) acc += Q[3 * a + c] * g.R[3 * c + b];
          s->anchor_rotation[3 * a + b] = acc;
        }
    }
  }
  return sm_event_value(s, t, EV_FLAT, 0, sqrt(dot3(impulse, impulse)));
}

/* Joint `joint` at x past its `side` end (+1 upper): the impulse that reverses its rate with the stop's
 * restitution, the contact's rows and the stops already held keeping their velocities. */
static int stop_impact(sm_sim *s, double *x, int joint, int side, double t) {
  double mode[NMODE], target[6 + NSTOPS] = {0}, keep[6 + NSTOPS], impulse[6 + NSTOPS];
  const double v = x[10 + stop_z[joint]];
  const int bounces = fabs(v) > s->rigid[RIGID_STOP_PLASTIC + joint];
  int i, rc;
  for (i = 0; i < 6; ++i) keep[i] = 1.0;
  for (i = 6; i < 6 + NSTOPS; ++i) keep[i] = 0.0; /* a held stop's target is rest */
  s->held[joint] = side;
  mode_vector(s, mode);
  target[6 + joint] = bounces ? -s->rigid[RIGID_STOP_RESTITUTION + joint] * v : 0.0;
  if ((rc = impact(s, x, mode, target, keep, 0, impulse))) return rc;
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

/* Whether the geometry g shows a new contact for the current mode: any rim point under the surface when free,
 * another than the one on it on an edge; a flat foot makes none. */
static int contact_crossed(const sm_sim *s, const foot_geometry *g) {
  int i;
  if (s->contact_mode == MODE_FLAT_CONTACT) return 0;
  for (i = 0; i < NRIM; ++i)
    if (i != s->contact_point && g->gaps[i] < 0.0) return 1;
  return 0;
}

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
static void contact_point(const sm_sim *s, long long mode, long long point, const foot_geometry *g, double *p,
                          double *vt) {
  const double *n = s->surface + SURFACE_NORMAL;
  double r[3] = {0.0, 0.0, 0.0}, w_r[3], vn;
  int i;
  if (mode == MODE_EDGE_CONTACT) rotate(g->R, rim_point(s, point), r);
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

/* After a step, at x (time t) with its geometry g: stops let go, lift-off, tip, slip or stick, from the
 * multipliers.  r: the rates at x under `mode`, the mode vector the multipliers came from. */
static int transition(sm_sim *s, const double *x, const foot_geometry *g, double t, rates *r, double *mode) {
  const double *n = s->surface + SURFACE_NORMAL, mu = s->surface[SURFACE_FRICTION];
  double f[3], ft[3], fn, p[3], vt[3], speed, ft_norm;
  long long kind = (long long)s->contact_mode;
  int i, rc, released = 0;
  mode_vector(s, mode);
  if ((rc = derivative(s, x, mode, r))) return rc;
  for (i = 0; i < NSTOPS; ++i)
    if (s->held[i] && (double)s->held[i] * r->stop_force[i] > 0.0) { /* a stop only pushes */
      if ((rc = sm_event_value(s, t, EV_END_STOP_LEFT, 2 * i + (s->held[i] > 0), 0.0))) return rc;
      s->held[i] = 0;
      released = 1;
    }
  if (released) {
    mode_vector(s, mode);
    if ((rc = derivative(s, x, mode, r))) return rc;
  }
  if (s->contact_mode == MODE_FREE_CONTACT) return 0;
  memcpy(f, r->wrench, sizeof f);
  fn = dot3(f, n);
  for (i = 0; i < 3; ++i) ft[i] = f[i] - fn * n[i];
  if (fn < 0.0) {
    clear_contact(s);
    return sm_event_value(s, t, EV_LIFTOFF, kind, 0.0);
  }
  contact_point(s, s->contact_mode, s->contact_point, g, p, vt);
  if (s->contact_mode == MODE_FLAT_CONTACT) {
    const double *m = r->wrench + 3, mn = dot3(m, n), *rim0 = rim_point(s, 0);
    double tilt[3], towards[3];
    for (i = 0; i < 3; ++i) tilt[i] = m[i] - mn * n[i];
    if (sqrt(dot3(tilt, tilt)) > sqrt(dot3(rim0, rim0)) * fn) {
      double best = -INFINITY, w[3];
      long long j = 0;
      cross3(n, tilt, towards);
      for (i = 0; i < NRIM; ++i) {
        rotate(g->R, rim_point(s, i), w);
        if (dot3(w, towards) > best) best = dot3(w, towards), j = i;
      }
      rotate(g->R, rim_point(s, j), w);
      for (i = 0; i < 3; ++i) w[i] += g->pos[i];
      clear_contact(s);
      s->contact_mode = MODE_EDGE_CONTACT;
      s->contact_point = j;
      on_surface(s, w, s->anchor);
      return sm_event_value(s, t, EV_TIP, j, 0.0);
    }
  }
  speed = sqrt(dot3(vt, vt));
  ft_norm = sqrt(dot3(ft, ft));
  if (!s->sliding && ft_norm > mu * fn) {
    s->sliding = 1;
    for (i = 0; i < 3; ++i) s->slide_direction[i] = speed > 1e-12 ? vt[i] / speed : -ft[i] / ft_norm;
    return sm_event_value(s, t, EV_SLIP, kind, 0.0);
  }
  if (s->sliding) {
    if (speed < STICK_SPEED || dot3(vt, s->slide_direction) < 0.0) {
      s->sliding = 0;
      on_surface(s, p, s->anchor);
      return sm_event_value(s, t, EV_STICK, kind, 0.0);
    }
    for (i = 0; i < 3; ++i) s->slide_direction[i] = vt[i] / speed;
  }
  return 0;
}

/* One sensor period from s->x under s->u, split at each impact in it; then the transition at its end.
 * g: the geometry at the end; r: the rates there under the mode vector `used`. */
static int advance(sm_sim *s, double t, foot_geometry *g, rates *r, double *used) {
  const double h = s->h_s;
  double x[NX], trial[NX], mode[NMODE], start_p[3], start_vt[3], done = 0.0;
  const int was_sliding = s->sliding && s->contact_mode != MODE_FREE_CONTACT;
  int rc, side, joint;
  memcpy(x, s->x, sizeof x);
  if (was_sliding) { /* where the sliding point starts, for the path it slides */
    foot_geometry g0;
    if ((rc = geometry(s, x, &g0))) return rc;
    contact_point(s, s->contact_mode, s->contact_point, &g0, start_p, start_vt);
  }
  {
    const long long start_mode = s->contact_mode, start_point = s->contact_point;
    int impacts = 0, pieces = 0, finish = 0;
    for (;;) {
      const double rest = (1.0 - done) * h;
      double piece = rest, frac_contact = 2.0, frac_stop = 2.0, frac, t_event, ratio;
      mode_vector(s, mode);
      /* Near Painlevé's paradox (a sliding contact's ratio near or below zero) the sliding normal force grows as
       * the ratio's inverse: under PAINLEVE_NEAR pieces of the step follow it (whole RK4 steps across it blew the
       * rates up to 400 rad/s); under PAINLEVE_STOP it is a jam; below zero the contact lets go. */
      if ((rc = sliding_ratio(s, x, &ratio))) return rc;
      if (ratio < 0.0) {
        /* No sliding force is consistent with the point staying on the surface: either the push would feed
         * itself (it sank the point ever faster) or it would pull.  The point leaves; should it come straight
         * back, that is an impact (an impulse), how a rigid jam resolves. */
        const long long kind = s->contact_mode;
        clear_contact(s);
        if ((rc = sm_event_value(s, t + done * h, EV_LIFTOFF, kind, 0.0))) return rc;
        continue;
      }
      if (ratio < PAINLEVE_STOP) {
        /* A jam: the push grows without bound.  Stopping the point would take an impulse outside the friction
         * cone in every case measured, so the rigid model has no answer here (the compliant contact has one). */
        s->fail_t = t + done * h;
        s->fail_value = ratio;
        return SM_PAINLEVE;
      }
      if (ratio < PAINLEVE_NEAR && pieces < 4 * PIECES && rest > 1.5 * h / PIECES) piece = h / PIECES;
      if ((rc = step(s, x, mode, piece, trial)) || (rc = geometry(s, trial, g))) return rc;
      if (contact_crossed(s, g) && (rc = locate(s, x, mode, piece, 1, &frac_contact))) return rc;
      if (stop_crossed(s, trial, &side) >= 0 && (rc = locate(s, x, mode, piece, 0, &frac_stop))) return rc;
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
        long long lowest = 0;
        int i;
        if ((rc = geometry(s, x, &ge))) return rc;
        for (i = 1; i < NRIM; ++i)
          if (ge.gaps[i] < ge.gaps[lowest]) lowest = i;
        /* The step's last impact is plastic: a foot that bounces again and again inside one step is pressed
         * onto the surface (bounces without end in finite time, as a ball dropped with e < 1), and what follows
         * the last impact is integrated in its mode, not into the surface. */
        rc = contact_impact(s, x, s->contact_mode != MODE_FREE_CONTACT, lowest, t_event,
                            impacts + 1 == EVENTS_PER_STEP);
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
      } else {
        memcpy(trial, x, sizeof x);
      }
      if ((rc = geometry(s, trial, g))) return rc;
    }
    memcpy(s->x, trial, sizeof trial);
    if (was_sliding) { /* the path the contact point slid, along the surface, in the mode the step began in */
      double p[3], vt[3], d[3], dn;
      int i;
      contact_point(s, start_mode, start_point, g, p, vt);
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
  for (i = 0; i < 3; ++i) force[i] = (s->x[19 + i] - impulse_before[i]) / s->h_s;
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
  memcpy(impulse_before, s->x + 19, sizeof impulse_before);
  if ((rc = advance(s, t, &g, &r, used))) return rc;
  mode_vector(s, now);
  if (memcmp(used, now, sizeof now) && (rc = derivative(s, s->x, now, &r))) return rc; /* the mode changed */
  return sense(s, &g, &r, impulse_before, t + s->h_s);
}

static void record(sm_sim *s, long long k) {
  const long long touching = s->contact_mode == MODE_FLAT_CONTACT ? NRIM : s->contact_mode == MODE_EDGE_CONTACT;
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
  memset(s->held, 0, sizeof s->held);
  clear_contact(s);
  mode_vector(s, mode);
  if ((rc = geometry(s, s->x, &g)) || (rc = derivative(s, s->x, mode, &r))) return rc;
  memcpy(impulse_now, s->x + 19, sizeof impulse_now); /* the reading's mean force is 0 before the first period */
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
          const double *arg[SZ_ARG] = {s->cstate, &t, s->x, s->x + 10, s->average, s->control, s->p, loop};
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
