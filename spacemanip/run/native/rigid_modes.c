/* The rigid contact's modes (rigid_contact.h): the generated functions evaluated under a mode, the mode vector
 * they take (RIGID_MODE_LAYOUT), entering a mode where the foot lies, and complementarity: which multipliers a
 * wrench asks to let go (release_wanted), letting go of them (settle), slip and stick (transition). */
#include "rigid_contact.h"

/* A rim point the mode does not hold is a new contact deeper than this (m) and going in: one that an impact left
 * at the surface with its velocity leaving (its impulse zero) is not one again. */
#define CROSSING_DEPTH 0.0

static const int stop_q[NSTOPS] = STOP_COORDINATES;

typedef int (*generated_fn)(const casadi_real **, casadi_real **, casadi_int *, casadi_real *, int);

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
  cross3(l, s->model->surface + SURFACE_NORMAL, ax);
  norm = sqrt(dot3(ax, ax));
  for (i = 0; i < 3; ++i) ax[i] /= norm;
}

int rc_geometry(sm_sim *s, const double *x, foot_geometry *g) {
  const double *arg[SZ_ARG] = {x, s->model->rigid + RIGID_RIM, s->model->p, s->model->surface};
  double *res[SZ_RES] = {g->gaps, g->pos, g->R, g->twist};
  return (s->model->aligned ? rigid_kinematics_aligned : rigid_kinematics)(arg, res, s->iw, s->w, 0) ? SM_EVAL_FAILED : 0;
}

/* The mode vector (RIGID_MODE_LAYOUT) of the driver's contact state and held stops. */
void rc_mode_vector(const sm_sim *s, double *m) {
  const double *n = s->model->surface + SURFACE_NORMAL, mu = s->model->surface[SURFACE_FRICTION];
  int i;
  memset(m, 0, NMODE * sizeof(double));
  if (s->contact.mode != MODE_FREE_CONTACT) {
    mode_point(s, s->contact.mode, s->contact.point, s->contact.other, m + MODE_POINT);
    if (s->contact.sliding) {
      for (i = 0; i < 3; ++i) {
        m[MODE_ROWS + i] = n[i];
        m[MODE_FORCES + i] = n[i] - mu * s->contact.slide_direction[i];
      }
      m[MODE_ACTIVE] = 1.0;
    } else {
      for (i = 0; i < 3; ++i) m[MODE_ROWS + 4 * i] = m[MODE_FORCES + 4 * i] = m[MODE_ACTIVE + i] = 1.0;
    }
    if (s->contact.mode == MODE_FLAT_CONTACT)
      for (i = 0; i < 3; ++i) m[MODE_ACTIVE + 3 + i] = m[MODE_ANGULAR + 4 * i] = 1.0;
    if (s->contact.mode == MODE_LINE_CONTACT) { /* rows a and n held (no tipping, no turning), free about l */
      double l[3], ax[3];
      line_axes(s, s->contact.anchor_rotation, s->contact.point, s->contact.other, l, ax);
      for (i = 0; i < 3; ++i) {
        m[MODE_ANGULAR + i] = ax[i];
        m[MODE_ANGULAR + 3 + i] = n[i];
        m[MODE_ANGULAR + 6 + i] = l[i];
      }
      m[MODE_ACTIVE + 3] = m[MODE_ACTIVE + 4] = 1.0;
    }
  }
  for (i = 0; i < NSTOPS; ++i)
    if (s->contact.held[i]) {
      m[MODE_ACTIVE + 6 + i] = 1.0;
      m[MODE_STOP_TARGET + i] = s->model->rigid[RIGID_TRAVEL + 2 * i + (s->contact.held[i] > 0)];
    }
  memcpy(m + MODE_ANCHOR, s->contact.anchor, sizeof s->contact.anchor);
  memcpy(m + MODE_ANCHOR_ROTATION, s->contact.anchor_rotation, sizeof s->contact.anchor_rotation);
}

/* Whether the mode holds a joint at a stop: then the functions with the stops' rows, else those without. */
static int holds_a_stop(const double *mode) {
  int i;
  for (i = 0; i < NSTOPS; ++i)
    if (mode[MODE_ACTIVE + 6 + i] != 0.0) return 1;
  return 0;
}

int rc_derivative(sm_sim *s, const double *x, const double *mode, rates *r) {
  static const generated_fn fn[2][2] = {{rigid_no_stops_derivative, rigid_no_stops_derivative_aligned},
                                        {rigid_derivative, rigid_derivative_aligned}};
  const double *arg[SZ_ARG] = {x, s->u, mode, s->model->p};
  double *res[SZ_RES] = {r->xdot, r->wrench, r->stop_force};
  return fn[holds_a_stop(mode)][s->model->aligned != 0](arg, res, s->iw, s->w, 0) ? SM_EVAL_FAILED : 0;
}

int rc_step(sm_sim *s, const double *x, const double *mode, double h, double *out) {
  static const generated_fn fn[2][2] = {{rigid_no_stops_step, rigid_no_stops_step_aligned},
                                        {rigid_step, rigid_step_aligned}};
  const double *arg[SZ_ARG] = {x, s->u, mode, s->model->p, &h};
  double *res[SZ_RES] = {out};
  return fn[holds_a_stop(mode)][s->model->aligned != 0](arg, res, s->iw, s->w, 0) ? SM_EVAL_FAILED : 0;
}

/* Where a contact point at p is held: its foot on the surface (p less its gap along the normal). */
void rc_on_surface(const sm_sim *s, const double *p, double *anchor) {
  const double *n = s->model->surface + SURFACE_NORMAL, gap = dot3(n, p) - s->model->surface[SURFACE_OFFSET];
  int i;
  for (i = 0; i < 3; ++i) anchor[i] = p[i] - gap * n[i];
}

void rc_clear_contact(sm_sim *s) {
  int i;
  s->contact.mode = MODE_FREE_CONTACT;
  s->contact.point = s->contact.other = -1;
  s->contact.sliding = 0;
  memset(s->contact.anchor, 0, sizeof s->contact.anchor);
  memset(s->contact.slide_direction, 0, sizeof s->contact.slide_direction);
  memset(s->contact.anchor_rotation, 0, sizeof s->contact.anchor_rotation);
  for (i = 0; i < 3; ++i) s->contact.anchor_rotation[4 * i] = 1.0;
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
void rc_enter_mode(sm_sim *s, const foot_geometry *g, long long mode, long long a, long long b) {
  const double *n = s->model->surface + SURFACE_NORMAL;
  double foot[3], p[3];
  const long long sliding = s->contact.sliding;
  double slide[3];
  memcpy(slide, s->contact.slide_direction, sizeof slide);
  rc_clear_contact(s);
  if (mode == MODE_FREE_CONTACT) return;
  s->contact.mode = mode;
  s->contact.point = mode == MODE_FLAT_CONTACT ? -1 : a;
  s->contact.other = mode == MODE_LINE_CONTACT ? b : -1;
  s->contact.sliding = sliding;
  memcpy(s->contact.slide_direction, slide, sizeof slide);
  mode_point(s, mode, a, b, foot);
  rotate(g->R, foot, p);
  for (int i = 0; i < 3; ++i) p[i] += g->pos[i];
  rc_on_surface(s, p, s->contact.anchor);
  if (mode == MODE_FLAT_CONTACT) {
    const double sole[3] = {g->R[2], g->R[5], g->R[8]};
    turn_onto(g->R, sole, n, s->contact.anchor_rotation);
  } else if (mode == MODE_LINE_CONTACT) {
    double d[3], l[3], in_plane[3], ln, norm;
    for (int i = 0; i < 3; ++i) d[i] = rim_point(s, b)[i] - rim_point(s, a)[i];
    rotate(g->R, d, l);
    norm = sqrt(dot3(l, l));
    ln = dot3(l, n) / norm;
    for (int i = 0; i < 3; ++i) l[i] /= norm, in_plane[i] = l[i] - ln * n[i];
    norm = sqrt(dot3(in_plane, in_plane));
    for (int i = 0; i < 3; ++i) in_plane[i] /= norm;
    turn_onto(g->R, l, in_plane, s->contact.anchor_rotation);
  } else {
    memcpy(s->contact.anchor_rotation, g->R, sizeof g->R);
  }
}

int rc_release_wanted(const sm_sim *s, const foot_geometry *g, const double *w, long long *a, long long *b) {
  const double *n = s->model->surface + SURFACE_NORMAL, fn = dot3(w, n);
  int i;
  if (s->contact.mode == MODE_FREE_CONTACT) return KEEP;
  if (fn < 0.0) return LET_GO;
  if (s->contact.mode == MODE_LINE_CONTACT) {
    double rA[3], rB[3], rM[3], l[3], ax[3], m[3], rf[3], L, ma;
    rotate(g->R, rim_point(s, s->contact.point), rA);
    rotate(g->R, rim_point(s, s->contact.other), rB);
    for (i = 0; i < 3; ++i) rM[i] = 0.5 * (rA[i] + rB[i]), l[i] = rB[i] - rA[i];
    L = sqrt(dot3(l, l));
    line_axes(s, g->R, s->contact.point, s->contact.other, l, ax);
    cross3(rM, w, rf);
    for (i = 0; i < 3; ++i) m[i] = w[3 + i] - rf[i]; /* about the line's middle */
    ma = dot3(m, ax); /* = (L / 2)(f_other - f_first) */
    if (0.5 * fn - ma / L < 0.0) {
      *a = s->contact.other;
      return ONTO_EDGE;
    }
    if (0.5 * fn + ma / L < 0.0) {
      *a = s->contact.point;
      return ONTO_EDGE;
    }
  }
  if (s->contact.mode == MODE_FLAT_CONTACT) {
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
int rc_release(sm_sim *s, const foot_geometry *g, int code, long long a, long long b, double t) {
  const long long kind = s->contact.mode;
  if (code == LET_GO) {
    rc_clear_contact(s);
    return sm_event_value(s, t, EV_LIFTOFF, kind, 0.0);
  }
  rc_enter_mode(s, g, code == ONTO_LINE ? MODE_LINE_CONTACT : MODE_EDGE_CONTACT, a, b);
  return sm_event_value(s, t, EV_TIP, code == ONTO_LINE ? NRIM * (1 + a) + b : a, 0.0);
}

/* The contact rows' impulses `lam` (or multipliers) of `mode` as a wrench on the foot: force, moment about the
 * foot's origin (inertial), as rigid_derivative makes its wrench. */
void rc_row_wrench(const foot_geometry *g, const double *mode, const double *lam, double *w) {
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

/* The first joint past an end of its travel that no stop holds, or -1. */
int rc_stop_crossed(const sm_sim *s, const double *x, int *side) {
  int j;
  for (j = 0; j < NSTOPS; ++j) {
    const double lo = s->model->rigid[RIGID_TRAVEL + 2 * j], hi = s->model->rigid[RIGID_TRAVEL + 2 * j + 1], c = x[stop_q[j]];
    if (!s->contact.held[j] && !(lo <= c && c <= hi)) {
      *side = c > hi ? 1 : -1;
      return j;
    }
  }
  return -1;
}

/* The lowest rim point under the surface (deeper than CROSSING_DEPTH) and going into it that the mode does not
 * hold (-1 if none): any when free, another than
 * the edge's or the line's points; a flat foot holds them all. */
long long rc_new_contact(const sm_sim *s, const foot_geometry *g) {
  long long i, lowest = -1;
  if (s->contact.mode == MODE_FLAT_CONTACT) return -1;
  for (i = 0; i < NRIM; ++i)
    if (i != s->contact.point && i != s->contact.other && g->gaps[i] < -CROSSING_DEPTH &&
        (lowest < 0 || g->gaps[i] < g->gaps[lowest])) {
      double r[3], w_r[3];
      rotate(g->R, rim_point(s, i), r);
      cross3(g->twist + 3, r, w_r);
      if (dot3(g->twist, s->model->surface + SURFACE_NORMAL) + dot3(w_r, s->model->surface + SURFACE_NORMAL) < 0.0) lowest = i;
    }
  return lowest;
}

int rc_contact_crossed(const sm_sim *s, const foot_geometry *g) { return rc_new_contact(s, g) >= 0; }

/* The contact point p of a mode (the rim point on an edge, the sole's centre) and its velocity along the surface vt. */
void rc_contact_point(const sm_sim *s, long long mode, long long point, long long other, const foot_geometry *g,
                          double *p, double *vt) {
  const double *n = s->model->surface + SURFACE_NORMAL;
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

/* Whether the rates r at geometry g (under the driver's mode) break complementarity: a held stop or a contact
 * point whose multiplier would pull. */
int rc_pulls(const sm_sim *s, const foot_geometry *g, const rates *r) {
  long long a, b;
  int i;
  for (i = 0; i < NSTOPS; ++i)
    if (s->contact.held[i] && (double)s->contact.held[i] * r->stop_force[i] > 0.0) return 1;
  return rc_release_wanted(s, g, r->wrench, &a, &b) != KEEP;
}

/* Complementarity at x (time t, geometry g): stops and contact points whose multipliers would pull let go, one
 * at a time, each change solved again (a sole onto a line, a line onto an edge, the foot off), until every
 * multiplier held pushes.  r: the rates at x under `mode`, the mode vector the multipliers came from. */
int rc_settle(sm_sim *s, const double *x, const foot_geometry *g, double t, rates *r, double *mode) {
  int changes, i, rc;
  for (changes = 0;; ++changes) {
    int released = 0, code;
    long long a, b;
    rc_mode_vector(s, mode);
    if ((rc = rc_derivative(s, x, mode, r))) return rc;
    if (changes == 2 * NSTOPS + 4) return 0; /* each change lets go of something: at most this many */
    for (i = 0; i < NSTOPS; ++i)
      if (s->contact.held[i] && (double)s->contact.held[i] * r->stop_force[i] > 0.0) { /* a stop only pushes */
        if ((rc = sm_event_value(s, t, EV_END_STOP_LEFT, 2 * i + (s->contact.held[i] > 0), 0.0))) return rc;
        s->contact.held[i] = 0;
        released = 1;
      }
    if (released) continue;
    if ((code = rc_release_wanted(s, g, r->wrench, &a, &b)) == KEEP) return 0;
    if ((rc = rc_release(s, g, code, a, b, t))) return rc;
  }
}

/* After a step, at x (time t) with its geometry g: complementarity (settle), then slip or stick, from the
 * multipliers.  r: the rates at x under `mode`, the mode vector the multipliers came from. */
int rc_transition(sm_sim *s, const double *x, const foot_geometry *g, double t, rates *r, double *mode) {
  const double *n = s->model->surface + SURFACE_NORMAL, mu = s->model->surface[SURFACE_FRICTION];
  double f[3], ft[3], fn, p[3], vt[3], speed, ft_norm;
  int i, rc;
  if ((rc = rc_settle(s, x, g, t, r, mode))) return rc;
  if (s->contact.mode == MODE_FREE_CONTACT) return 0;
  memcpy(f, r->wrench, sizeof f);
  fn = dot3(f, n);
  for (i = 0; i < 3; ++i) ft[i] = f[i] - fn * n[i];
  rc_contact_point(s, s->contact.mode, s->contact.point, s->contact.other, g, p, vt);
  speed = sqrt(dot3(vt, vt));
  ft_norm = sqrt(dot3(ft, ft));
  if (!s->contact.sliding && ft_norm > mu * fn) {
    s->contact.sliding = 1;
    for (i = 0; i < 3; ++i) s->contact.slide_direction[i] = speed > 1e-12 ? vt[i] / speed : -ft[i] / ft_norm;
    return sm_event_value(s, t, EV_SLIP, s->contact.mode, 0.0);
  }
  if (s->contact.sliding) {
    if (speed < STICK_SPEED || dot3(vt, s->contact.slide_direction) < 0.0) {
      s->contact.sliding = 0;
      rc_on_surface(s, p, s->contact.anchor);
      return sm_event_value(s, t, EV_STICK, s->contact.mode, 0.0);
    }
    for (i = 0; i < 3; ++i) s->contact.slide_direction[i] = vt[i] / speed;
  }
  return 0;
}

/* Whether anything is held whose multiplier could pull: a contact or a stop. */
int rc_holds_anything(const sm_sim *s) {
  int i;
  if (s->contact.mode != MODE_FREE_CONTACT) return 1;
  for (i = 0; i < NSTOPS; ++i)
    if (s->contact.held[i]) return 1;
  return 0;
}

/* Whether a line contact's wrench w (force, moment about the foot's origin) at geometry g is one its two rim points
 * can give: both normal forces push (release_wanted) and the friction it asks for lies in their cones.  The line's
 * rows hold its turning about n without bound; two points at +-L/2 give a moment m_n about n only by tangential
 * forces (m_n / L each way) beside their share of the line's tangential force, f_i / f_n of it: each within
 * mu f_i.  Unchecked, the line's rows hold a moment about n many times what its points' friction gives
 * (mu f_n L / 2), and the moment that comes with it makes one end pull. */
int rc_line_holds(const sm_sim *s, const foot_geometry *g, const double *w) {
  const double *n = s->model->surface + SURFACE_NORMAL, mu = s->model->surface[SURFACE_FRICTION], fn = dot3(w, n);
  double rA[3], rB[3], rM[3], l[3], ax[3], m[3], rf[3], ft[3], L, ma, ends[2];
  long long a, b;
  int i, k;
  if (rc_release_wanted(s, g, w, &a, &b) != KEEP) return 0;
  rotate(g->R, rim_point(s, s->contact.point), rA);
  rotate(g->R, rim_point(s, s->contact.other), rB);
  for (i = 0; i < 3; ++i) rM[i] = 0.5 * (rA[i] + rB[i]), l[i] = rB[i] - rA[i], ft[i] = w[i] - fn * n[i];
  L = sqrt(dot3(l, l));
  line_axes(s, g->R, s->contact.point, s->contact.other, l, ax);
  cross3(rM, w, rf);
  for (i = 0; i < 3; ++i) m[i] = w[3 + i] - rf[i];
  ma = dot3(m, ax);
  ends[0] = 0.5 * fn - ma / L, ends[1] = 0.5 * fn + ma / L;
  for (k = 0; k < 2; ++k)
    if (sqrt(dot3(ft, ft)) * ends[k] / fn + fabs(dot3(m, n)) / L > mu * ends[k]) return 0;
  return 1;
}

contact_state rc_keep_contact(const sm_sim *s) {
  contact_state c;
  c.mode = s->contact.mode, c.point = s->contact.point, c.other = s->contact.other, c.sliding = s->contact.sliding;
  memcpy(c.anchor, s->contact.anchor, sizeof c.anchor);
  memcpy(c.anchor_rotation, s->contact.anchor_rotation, sizeof c.anchor_rotation);
  memcpy(c.slide_direction, s->contact.slide_direction, sizeof c.slide_direction);
  return c;
}

void rc_restore_contact(sm_sim *s, const contact_state *c) {
  s->contact.mode = c->mode, s->contact.point = c->point, s->contact.other = c->other, s->contact.sliding = c->sliding;
  memcpy(s->contact.anchor, c->anchor, sizeof c->anchor);
  memcpy(s->contact.anchor_rotation, c->anchor_rotation, sizeof c->anchor_rotation);
  memcpy(s->contact.slide_direction, c->slide_direction, sizeof c->slide_direction);
}
