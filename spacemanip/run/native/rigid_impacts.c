/* The rigid contact's impacts (rigid_contact.h): the impulse of a mode's rows, the impulse solve over the rim
 * points (projected Gauss-Seidel, each point's Coulomb cone), a new contact's impact and a joint's stop impact. */
#include "rigid_contact.h"

/* Sweeps of the projected Gauss-Seidel at most. */
#define RIM_ITERATIONS 400

static const int stop_z[NSTOPS] = STOP_RATES;

/* W, the contact point's inverse inertia (3x3, row-major: the change of its velocity per unit impulse on it), the
 * mode's other rows keeping their velocities: the inverse of the impulses of three unit velocity changes. */
int rc_point_compliance(sm_sim *s, const double *x, const double *stuck_mode, double *W) {
  double target[6 + NSTOPS], keep[6 + NSTOPS], impulse[6 + NSTOPS], response[NZ * (6 + NSTOPS)];
  double velocity[6 + NSTOPS], L[9], det;
  const double *arg[SZ_ARG] = {x, stuck_mode, target, keep, s->model->p};
  double *res[SZ_RES] = {impulse, response, velocity};
  int i, k;
  for (i = 0; i < 6 + NSTOPS; ++i) keep[i] = i >= 3, target[i] = 0.0;
  if ((s->model->aligned ? rigid_impact_aligned : rigid_impact)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  for (k = 0; k < 3; ++k) {
    for (i = 0; i < 3; ++i) target[i] = velocity[i] + (i == k);
    if ((s->model->aligned ? rigid_impact_aligned : rigid_impact)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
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
  const double *arg[SZ_ARG] = {x, mode, target, keep, s->model->p};
  double *res[SZ_RES] = {impulse, response, velocity};
  int i, j;
  if ((s->model->aligned ? rigid_impact_aligned : rigid_impact)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  for (i = 0; i < NZ; ++i)
    for (j = 0; j < 6 + NSTOPS; ++j) x[X_Z + i] += response[i + NZ * j] * impulse[j];
  /* The contact's impulse on the robot (T^T times the linear rows' impulses) counts in x's surface impulse. */
  for (i = 0; i < 3; ++i)
    for (j = 0; j < 3; ++j) x[X_IMPULSE + i] += mode[MODE_ROWS + 3 * j + i] * impulse[j];
  return 0;
}

/* The rim's rows at x and their response M^-1 J^T, with the joints a stop holds kept at their rates: the response
 * less its part along the held rows, M^-1 E^T (E M^-1 E^T)^-1 E M^-1 J^T (E: the held joints' rows, M^-1 E^T from
 * rigid_impact's response of a mode that holds only them).  Without it an impact with a joint at its stop would
 * move the light arm with the impulse meant for the whole robot, and spin it. */
int rc_rim_jacobian(sm_sim *s, const double *x, rim_rows *rr) {
  const double *arg[SZ_ARG] = {x, s->model->rigid + RIGID_RIM, s->model->p};
  double *res[SZ_RES] = {rr->rows, rr->response};
  double mode[NMODE], target[6 + NSTOPS] = {0}, keep[6 + NSTOPS] = {0}, impulse[6 + NSTOPS];
  double response[NZ * (6 + NSTOPS)], velocity[6 + NSTOPS], A[NSTOPS][NSTOPS + 3 * NRIM];
  int held[NSTOPS], count = 0, i, j, k, c;
  if ((s->model->aligned ? rigid_rim_aligned : rigid_rim)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
  for (i = 0; i < NSTOPS; ++i)
    if (s->contact.held[i]) held[count++] = i;
  if (!count) return 0;
  {
    const double *iarg[SZ_ARG] = {x, mode, target, keep, s->model->p};
    double *ires[SZ_RES] = {impulse, response, velocity};
    memset(mode, 0, sizeof mode);
    for (i = 0; i < count; ++i) mode[MODE_ACTIVE + 6 + held[i]] = 1.0;
    if ((s->model->aligned ? rigid_impact_aligned : rigid_impact)(iarg, ires, s->iw, s->w, 0)) return SM_EVAL_FAILED;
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

void rc_rim_solve(const sm_sim *s, const rim_rows *rr, const int *in, const double *v0, const double *lower,
                      double *P) {
  const double *n = s->model->surface + SURFACE_NORMAL, mu = s->model->surface[SURFACE_FRICTION];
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
void rc_rim_velocities(const rim_rows *rr, const double *z, double *v) {
  int a, k;
  for (a = 0; a < 3 * NRIM; ++a) {
    v[a] = 0.0;
    for (k = 0; k < NZ; ++k) v[a] += rr->rows[a + 3 * NRIM * k] * z[k];
  }
}

/* The rim's impulses P applied to x: its rates (M^-1 J^T P) and its surface impulse (sum of P). */
void rc_apply_rim_impulse(const rim_rows *rr, const double *P, double *x) {
  int i, j;
  for (i = 0; i < NZ; ++i)
    for (j = 0; j < 3 * NRIM; ++j) x[X_Z + i] += rr->response[i + NZ * j] * P[j];
  for (j = 0; j < 3 * NRIM; ++j) x[X_IMPULSE + j % 3] += P[j];
}

/* The contact mode the rim's impulse P leaves (the geometry g; v: the points' velocities after): the points that
 * push (or lie under the surface) and are at rest along the normal (a bouncing point has left): none free, one an edge, two a line, three or
 * more the sole flat; sliding where the mode's point still moves along the surface. */
void rc_mode_from_impulse(sm_sim *s, const foot_geometry *g, const int *in, const double *P, const double *v,
                              double leaving) {
  const double *n = s->model->surface + SURFACE_NORMAL;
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
  s->contact.sliding = 0;
  rc_enter_mode(s, g, count == 0 ? MODE_FREE_CONTACT : count == 1 ? MODE_EDGE_CONTACT : count == 2 ? MODE_LINE_CONTACT : MODE_FLAT_CONTACT,
             count ? held[0] : -1, count > 1 ? held[1] : -1);
  if (!count) return;
  /* the mode point's velocity along the surface after the impulse: the mean of its points' (the sole's centre's
   * for a flat foot is the mean of the rim's) */
  memset(vt, 0, sizeof vt);
  {
    long long m = s->contact.mode == MODE_FLAT_CONTACT ? NRIM : count, k;
    for (k = 0; k < m; ++k) {
      const long long j = s->contact.mode == MODE_FLAT_CONTACT ? k : held[k];
      for (i = 0; i < 3; ++i) vt[i] += v[3 * j + i] / (double)m;
    }
  }
  vn = dot3(vt, n);
  for (i = 0; i < 3; ++i) vt[i] -= vn * n[i];
  speed = sqrt(dot3(vt, vt));
  if (speed > STICK_SPEED) {
    s->contact.sliding = 1;
    for (i = 0; i < 3; ++i) s->contact.slide_direction[i] = vt[i] / speed;
  }
}

/* A new contact at x (time t) of rim point `point`: the rim's impulse (rim_solve) over it, the points the mode
 * holds and any other at the surface (within 1e-9 m: a foot that lands on two at once), plastic; then for a point
 * that lands alone from free Poisson's restitution (none under BOUNCE_SPEED or when `plastic`).  The mode after
 * is the points that push and rest. */
int rc_contact_impact(sm_sim *s, double *x, long long point, double t, int plastic) {
  const double *n = s->model->surface + SURFACE_NORMAL;
  double v0[3 * NRIM], v[3 * NRIM], lower[NRIM] = {0}, P[3 * NRIM], total[3] = {0.0, 0.0, 0.0};
  int in[NRIM], i, rc, count = 0, bounced = 0;
  long long held_before[2];
  foot_geometry g;
  rim_rows rr;
  if ((rc = rc_geometry(s, x, &g)) || (rc = rc_rim_jacobian(s, x, &rr))) return rc;
  rc_rim_velocities(&rr, x + X_Z, v0);
  for (i = 0; i < NRIM; ++i) {
    in[i] = i == point || g.gaps[i] <= AT_THE_SURFACE || s->contact.mode == MODE_FLAT_CONTACT || i == s->contact.point ||
            i == s->contact.other;
    count += in[i];
  }
  held_before[0] = s->contact.mode == MODE_EDGE_CONTACT || s->contact.mode == MODE_LINE_CONTACT ? s->contact.point : -1;
  held_before[1] = s->contact.mode == MODE_LINE_CONTACT ? s->contact.other : -1;
  rc_rim_solve(s, &rr, in, v0, lower, P);
  if (count == 1 && s->contact.mode == MODE_FREE_CONTACT && !plastic && -dot3(v0 + 3 * point, n) > BOUNCE_SPEED) {
    /* Poisson's restitution: the restitution phase gives back e times the compression's whole impulse, so the
     * kinetic energy never grows (it changes by (e^2 - 1)/2 P.W.P, or less while sliding).  Newton's law on the
     * normal velocity with Coulomb friction can add energy (Kane's paradox): a sliding foot bounces higher and
     * higher. */
    for (i = 0; i < 3 * NRIM; ++i) P[i] *= 1.0 + s->model->rigid[RIGID_RESTITUTION];
  }
  rc_apply_rim_impulse(&rr, P, x);
  rc_rim_velocities(&rr, x + X_Z, v);
  rc_mode_from_impulse(s, &g, in, P, v, STICK_SPEED);
  /* An impact on one rim point that lifts its neighbour the mode held, still at the surface: the foot rocks about
   * that side of its rim (a rocking block's plastic impacts, kept going by the push, one every few
   * milliseconds).  It rests from the next sample on (rests).  A sole that slaps down across its
   * rim (the paper's case: from rim point 4 onto 0) is no rocking on a side: it lands flat, event-driven. */
  for (i = 0; i < 2; ++i)
    if (held_before[i] >= 0 && ((held_before[i] - point + NRIM) % NRIM == 1 || (point - held_before[i] + NRIM) % NRIM == 1) &&
        held_before[i] != s->contact.point && held_before[i] != s->contact.other &&
        s->contact.mode != MODE_FLAT_CONTACT && g.gaps[held_before[i]] <= REST_MARGIN && s->contact.resting < 1) {
      /* rocking once each way: the first impact is remembered (-(1 + NRIM lifted + landed)), the one back rests */
      s->contact.resting = s->contact.resting == -(1 + NRIM * point + held_before[i]) ? 1 : -(1 + NRIM * held_before[i] + point);
      break;
    }
  for (i = 0; i < 3 * NRIM; ++i) total[i % 3] += P[i];
  if (s->contact.mode == MODE_FREE_CONTACT && dot3(P + 3 * point, n) > 0.0) bounced = BOUNCED;
  return sm_event_value(s, t, s->contact.mode == MODE_FLAT_CONTACT ? EV_FLAT : EV_TOUCHDOWN,
                        s->contact.mode == MODE_LINE_CONTACT ? NRIM * (1 + s->contact.point) + s->contact.other
                                                             : point + bounced,
                        sqrt(dot3(total, total)));
}

/* The rim's impulses P (at geometry g) added to sums (none: NULL): their moment about the foot's origin (inertial,
 * sums[0..2]), then each point's impulse (3 per point). */
void rc_add_impulses(const sm_sim *s, const foot_geometry *g, const double *P, double *sums) {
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

/* Joint `joint` at x past its `side` end (+1 upper): the impulse that reverses its rate with the stop's
 * restitution, the contact's rows and the stops already held keeping their velocities.  The contact's share must
 * push (complementarity at the impulse level): where it would pull, the contact lets go of what pulls (the foot
 * leaves, a line turns about its end, a sole onto its side) and the impact is solved again. */
int rc_stop_impact(sm_sim *s, double *x, int joint, int side, double t) {
  double mode[NMODE], target[6 + NSTOPS] = {0}, keep[6 + NSTOPS], impulse[6 + NSTOPS], x0[NX], w[6];
  const double v = x[X_Z + stop_z[joint]];
  const int bounces = fabs(v) > s->model->rigid[RIGID_STOP_PLASTIC + joint];
  foot_geometry g;
  long long a, b;
  int i, rc, tries;
  for (i = 0; i < 6; ++i) keep[i] = 1.0;
  for (i = 6; i < 6 + NSTOPS; ++i) keep[i] = 0.0; /* a held stop's target is rest */
  if ((rc = rc_geometry(s, x, &g))) return rc;
  memcpy(x0, x, sizeof x0);
  s->contact.held[joint] = side;
  target[6 + joint] = bounces ? -s->model->rigid[RIGID_STOP_RESTITUTION + joint] * v : 0.0;
  for (tries = 0;; ++tries) {
    int code;
    rc_mode_vector(s, mode);
    if ((rc = impact(s, x, mode, target, keep, impulse))) return rc;
    rc_row_wrench(&g, mode, impulse, w);
    if ((code = rc_release_wanted(s, &g, w, &a, &b)) == KEEP || tries == 3) break; /* free at the 3rd at most */
    memcpy(x, x0, sizeof x0);
    if ((rc = rc_release(s, &g, code, a, b, t))) return rc;
  }
  if (bounces) s->contact.held[joint] = 0;
  return sm_event_value(s, t, EV_END_STOP, 2 * joint + (side > 0) + (bounces ? BOUNCED : 0), fabs(v));
}
