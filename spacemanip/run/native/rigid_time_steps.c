/* The rigid contact's time steps (rigid_contact.h): a Stewart-Trinkle / Anitescu-Potra step of the rim's
 * complementarity where the event-driven model has no consistent answer, and the samples a resting foot takes
 * in them. */
#include "rigid_contact.h"

/* Time steps a resting sample takes (each two RK4 steps and two rim solves): their error is first order, so too
 * few leave the resting push's force ragged and its settling slow; 8 settle it as the compliant foot does
 * (CHANGELOG.md, 0.2.0, measurements behind choices in the C core). */
#define REST_PIECES 8
/* Samples in a row a line its points hold (line_holds) must last before it leaves the time steps. */
#define LINE_HELD 20

/* A time step of hp from x into out where the event-driven model has no consistent sliding force (Painlevé's
 * paradox: the sliding compliance n W (n - mu s) at or below PAINLEVE_STOP of n W n): the Stewart-Trinkle /
 * Anitescu-Potra step.  The rim's impulse P (rim_solve, each point's friction cone) is applied at the step's start
 * and the step then taken free of the contact (the stops held), P such that every point near the surface ends
 * on or above it, and one that would have gone into it ends at rest on it or leaving: n v >= max(0, n v_free -
 * gap_free / hp) (v_free, gap_free: after the step with no impulse; v: the Delassus prediction v_free + W P).
 * The momentum changes by the surface's impulse P exactly; the mode after is the points P holds.  sums (or NULL):
 * the impulses added (add_impulses). */
int rc_time_step(sm_sim *s, const double *x, double hp, double *out, double *sums) {
  const double *n = s->model->surface + SURFACE_NORMAL;
  double x_free[NX], xs[NX], mode[NMODE], v_free[3 * NRIM], v[3 * NRIM], lower[NRIM], P[3 * NRIM];
  foot_geometry gf, ge;
  rim_rows rr;
  int in[NRIM], i, rc;
  rc_clear_contact(s);
  rc_mode_vector(s, mode);
  if ((rc = rc_step(s, x, mode, hp, x_free)) || (rc = rc_geometry(s, x_free, &gf)) || (rc = rc_rim_jacobian(s, x, &rr)))
    return rc;
  rc_rim_velocities(&rr, x_free + X_Z, v_free);
  for (i = 0; i < NRIM; ++i) {
    const double vn = dot3(v_free + 3 * i, n);
    in[i] = gf.gaps[i] < TOO_DEEP;
    lower[i] = vn - gf.gaps[i] / hp;
    if (gf.gaps[i] <= 0.0 && lower[i] < 0.0) lower[i] = 0.0;
  }
  rc_rim_solve(s, &rr, in, v_free, lower, P);
  rc_add_impulses(s, &gf, P, sums); /* applied at x; gf's rotation is x's to O(omega hp) */
  memcpy(xs, x, sizeof xs);
  rc_apply_rim_impulse(&rr, P, xs);
  if ((rc = rc_step(s, xs, mode, hp, out)) || (rc = rc_geometry(s, out, &ge)) || (rc = rc_rim_jacobian(s, out, &rr)))
    return rc;
  rc_rim_velocities(&rr, out + X_Z, v);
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
      rc_rim_solve(s, &rr, held, v, zero, P2);
      rc_add_impulses(s, &ge, P2, sums);
      rc_apply_rim_impulse(&rr, P2, out);
      rc_rim_velocities(&rr, out + X_Z, v);
      for (i = 0; i < 3 * NRIM; ++i) P[i] += P2[i];
    }
  }
  rc_mode_from_impulse(s, &ge, in, P, v, STICK_SPEED);
  return 0;
}

/* Whether the sample from x (geometry g) goes in time steps of the rim's complementarity (resting): two or more
 * rim points within REST_MARGIN of the surface that the event-driven modes cannot hold, an edge (or nothing)
 * with another point at the surface, or a line its points cannot hold (line_holds).  There the event-driven model
 * chatters: an impact on one rim point lifts the other (the plastic impulse's answer, a rocking block's) and the
 * line that forms lets go at the next sample, while the compliant foot rests on the two (CHANGELOG.md, 0.2.0,
 * measurements behind choices in the C core).  Persistent multi-point contact is what time stepping is for
 * (Moreau-Jean: the contacts near the surface in every step's complementarity problem, as ODE, Bullet, MuJoCo and
 * Drake solve it); the event-driven modes keep what they hold exactly (a flat sole, a line that holds, an edge
 * alone, flight). */
static int rests(sm_sim *s, const double *x, const foot_geometry *g, int *rest, int *line_held) {
  int i, near = 0, rc;
  *rest = 0;
  *line_held = 0;
  if (s->contact.mode == MODE_FLAT_CONTACT) return 0;
  for (i = 0; i < NSTOPS; ++i)
    if (s->contact.held[i]) return 0; /* a stop's multiplier and impacts: the event-driven steps */
  for (i = 0; i < NRIM; ++i) near += g->gaps[i] <= REST_MARGIN;
  if (near < 2) return 0;
  if (s->contact.mode == MODE_LINE_CONTACT) {
    double mode[NMODE];
    rates r;
    rc_mode_vector(s, mode);
    if ((rc = rc_derivative(s, x, mode, &r))) return rc;
    if (rc_line_holds(s, g, r.wrench)) {
      *line_held = 1;
      return 0;
    }
  }
  *rest = 1;
  return 0;
}

/* A resting sample (advance's first stage), from x: while the foot rests (rests), the sample in REST_PIECES time
 * steps, the mode after each the points its impulse holds; no events but the foot's leaving.  *done: the share of
 * the sample taken; a whole one (*done = 1) leaves s->x, g (its geometry), r (the sample's mean force and moment)
 * and `used` (the mode vector) as advance does.  A joint that reaches its stop hands the rest of the sample, from
 * x, to the event-driven step. */
int rc_rest_sample(sm_sim *s, double t, double *x, foot_geometry *g, rates *r, double *used, double *done) {
  const double h = s->model->h_s;
  double trial[NX];
  int rc, side;
  foot_geometry g0;
  int rest = 0;
  if (s->contact.resting >= 1) {
    /* A line its points can hold takes the foot back after LINE_HELD samples in a row (hysteresis: a line that
     * holds for a sample between two rocking impacts lets go again at once, and the modes chatter); anything
     * else that the event-driven modes hold, at once. */
    int line_held;
    if ((rc = rc_geometry(s, x, &g0)) || (rc = rests(s, x, &g0, &rest, &line_held))) return rc;
    s->contact.resting = rest ? 1 : line_held && s->contact.resting < LINE_HELD ? s->contact.resting + 1 : 0;
  }
  if (s->contact.resting >= 1) {
    const long long before = s->contact.mode, before_point = s->contact.point, before_other = s->contact.other;
    double sums[3 + 3 * NRIM] = {0.0}, impulse0[3], p0[3], vt0[3];
    int k;
    memcpy(impulse0, x + X_IMPULSE, sizeof impulse0);
    rc_contact_point(s, s->contact.mode, s->contact.point, s->contact.other, &g0, p0, vt0);
    for (k = 0; k < REST_PIECES; ++k) {
      const contact_state kept = rc_keep_contact(s);
      if ((rc = rc_time_step(s, x, h / REST_PIECES, trial, sums))) return rc;
      if (rc_stop_crossed(s, trial, &side) >= 0) { /* the piece not taken: nor its mode */
        rc_restore_contact(s, &kept);
        break;
      }
      ++s->contact.time_steps;
      memcpy(x, trial, sizeof trial);
    }
    *done = (double)k / REST_PIECES;
    if (k == REST_PIECES) {
      int i, all[NRIM];
      double v[3 * NRIM];
      rim_rows rr;
      memcpy(s->x, x, sizeof trial);
      if ((rc = rc_geometry(s, s->x, g)) || (rc = rc_rim_jacobian(s, s->x, &rr))) return rc;
      /* the mode: the points that pushed over the sample (a resting point's impulse comes and goes between the
       * pieces, at a few nm from the surface) */
      rc_rim_velocities(&rr, s->x + X_Z, v);
      {
        /* the points that pushed or touch the surface (REST_TOUCH: those the mode that follows may hold) end the
         * sample at rest on it or leaving (a plastic impulse on them, the same solve): the mode holds them from
         * there without drift.  A sole that turned flat still rolling onto points within REST_TOUCH but not at
         * the surface (the gimbal's roll hinge turns it freely) would be held flat with its rows' velocity not
         * zero, and the rows' drift stabilization would overshoot into the surface. */
        double P2[3 * NRIM], zero[NRIM] = {0};
        int any = 0;
        for (i = 0; i < NRIM; ++i) {
          all[i] = dot3(sums + 3 + 3 * i, s->model->surface + SURFACE_NORMAL) > 0.0 || g->gaps[i] <= REST_TOUCH;
          any |= all[i] && dot3(v + 3 * i, s->model->surface + SURFACE_NORMAL) < 0.0;
        }
        if (any) {
          rc_rim_solve(s, &rr, all, v, zero, P2);
          rc_add_impulses(s, g, P2, sums);
          rc_apply_rim_impulse(&rr, P2, s->x);
          rc_rim_velocities(&rr, s->x + X_Z, v);
        }
      }
      for (i = 0; i < NRIM; ++i) all[i] = 1;
      rc_mode_from_impulse(s, g, all, sums + 3, v, INFINITY);
      if (s->contact.mode != MODE_FREE_CONTACT && s->contact.mode == before && s->contact.point == before_point &&
          s->contact.other == before_other && s->contact.sliding) { /* the path its contact point slid, as below */
        double p[3], vt[3], d[3], dn;
        rc_contact_point(s, s->contact.mode, s->contact.point, s->contact.other, g, p, vt);
        for (i = 0; i < 3; ++i) d[i] = p[i] - p0[i];
        dn = dot3(d, s->model->surface + SURFACE_NORMAL);
        for (i = 0; i < 3; ++i) d[i] -= dn * s->model->surface[SURFACE_NORMAL + i];
        s->contact.slid_total += sqrt(dot3(d, d));
      }
      /* the reading: the sample's mean force and moment, from the time steps' impulses */
      rc_mode_vector(s, used);
      memset(r, 0, sizeof *r);
      for (i = 0; i < 3; ++i) r->wrench[i] = (s->x[X_IMPULSE + i] - impulse0[i]) / h, r->wrench[3 + i] = sums[i] / h;
      if (before != MODE_FREE_CONTACT && s->contact.mode == MODE_FREE_CONTACT)
        return sm_event_value(s, t + h, EV_LIFTOFF, before, 0.0);
      return 0;
    }
  }
  return 0;
}
