/* The rigid contact's event-driven step (rigid_contact.h): the rest of a sensor period in RK4 pieces under the
 * mode, each impact, stop, release and slip reversal located inside it and handled there, time steps where the
 * event-driven model has no answer (Painlevé's paradox, chattering modes). */
#include "rigid_contact.h"

/* Painlevé's paradox near (sliding_ratio): under NEAR a step goes in PIECES, under STOP the step is the rim's time
 * step (time_step). */
#define PAINLEVE_NEAR 0.2
#define PAINLEVE_STOP 0.1 /* lower, RK4 steps take a push that grows as 1/ratio and lose the momentum */
#define PIECES 16
/* Over this rotary or hinge rate (rad/s) a step goes in PIECES: RK4 does not hold the momentum exactly (P is not
 * linear in the state), and a fast turn's error in a step passes its bound, 1e-6 of the surface's impulse. */
#define FAST_RATE 1.0
/* Mode changes inside one step from which its rest goes in time steps (time_step): the modes chatter. */
#define CHATTER 3
/* A multiplier's sign change inside a step is located to 2^-RELEASE_BISECTIONS of it (1.5e-8 s at 1 kHz). */
#define RELEASE_BISECTIONS 16

/* Whether the rotary joint or a compliance hinge (the gimbal's roll hinge too) turns faster than FAST_RATE at x. */
static int turns_fast(const double *x) {
  int fast = fabs(x[X_Z + Z_THETA1_DOT]) > FAST_RATE || fabs(x[X_Z + Z_PHI_DOT]) > FAST_RATE;
#ifdef Z_PSI_DOT
  fast = fast || fabs(x[X_Z + Z_PSI_DOT]) > FAST_RATE;
#endif
  return fast;
}

/* Whether a step of h from x ends past the crossing (a contact, or else a stop). */
static int crossed_after(sm_sim *s, const double *x, const double *mode, double h, int contact, int *crossed) {
  double y[NX];
  foot_geometry g;
  int rc, side;
  if ((rc = rc_step(s, x, mode, h, y))) return rc;
  if (!contact) {
    *crossed = rc_stop_crossed(s, y, &side) >= 0;
    return 0;
  }
  if ((rc = rc_geometry(s, y, &g))) return rc;
  *crossed = rc_contact_crossed(s, &g);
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

/* A sliding contact's normal compliance along its force, over the frictionless one: n W (n - mu s) / n W n, W the
 * point's inverse inertia (infinite when nothing slides).  Friction that leaves little of it is Painlevé's
 * paradox near: the sliding normal force grows as its inverse, and at zero no force is consistent with sliding. */
static int sliding_ratio(sm_sim *s, const double *x, double *ratio) {
  const double *n = s->model->surface + SURFACE_NORMAL, mu = s->model->surface[SURFACE_FRICTION];
  double W[9], mode[NMODE], Wn[3], along = 0.0, d_n;
  int i, rc;
  *ratio = INFINITY;
  if (!s->contact.sliding || s->contact.mode == MODE_FREE_CONTACT) return 0;
  s->contact.sliding = 0; /* the stuck mode: the point held on all three rows */
  rc_mode_vector(s, mode);
  s->contact.sliding = 1;
  if ((rc = rc_point_compliance(s, x, mode, W))) return rc;
  rotate(W, n, Wn);
  d_n = dot3(n, Wn);
  for (i = 0; i < 3; ++i) along += s->contact.slide_direction[i] * Wn[i]; /* s W n: W is symmetric */
  *ratio = (d_n - mu * along) / d_n;
  return 0;
}

/* Whether a step from x to y under a contact made the surface's impulse pull: its mean normal force negative. */
static int pulled(const sm_sim *s, const double *x, const double *y) {
  double d[3];
  int i;
  if (s->contact.mode == MODE_FREE_CONTACT) return 0;
  for (i = 0; i < 3; ++i) d[i] = y[X_IMPULSE + i] - x[X_IMPULSE + i];
  return dot3(d, s->model->surface + SURFACE_NORMAL) < 0.0;
}

/* Whether a multiplier pulls after a step of h from x under `mode` (pulls). */
static int pulls_after(sm_sim *s, const double *x, const double *mode, double h, int *pulling) {
  double y[NX];
  foot_geometry g;
  rates r;
  int rc;
  if ((rc = rc_step(s, x, mode, h, y)) || (rc = rc_geometry(s, y, &g)) || (rc = rc_derivative(s, y, mode, &r))) return rc;
  *pulling = rc_pulls(s, &g, &r);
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
  if (!s->contact.sliding || s->contact.mode == MODE_FREE_CONTACT) return 0;
  rc_contact_point(s, s->contact.mode, s->contact.point, s->contact.other, g, p, vt);
  return dot3(vt, s->contact.slide_direction) < 0.0;
}

/* The fraction of a step of h from x (at whose end the slip has reversed) at which it reverses: bisection to
 * 2^-RELEASE_BISECTIONS.  Sliding on across it, friction pushes the point the other way for the rest of the step
 * (RK4 across that jump loses the momentum's balance). */
static int locate_reversal(sm_sim *s, const double *x, const double *mode, double h, double *frac) {
  double lo = 0.0, hi = 1.0, y[NX];
  foot_geometry g;
  int i, rc;
  for (i = 0; i < RELEASE_BISECTIONS; ++i) {
    const double mid = 0.5 * (lo + hi);
    if ((rc = rc_step(s, x, mode, mid * h, y)) || (rc = rc_geometry(s, y, &g))) return rc;
    if (slip_reversed(s, &g)) hi = mid; else lo = mid;
  }
  *frac = hi;
  return 0;
}

/* The event-driven step (advance's third stage): from x, `done` of the sensor period already taken, to its end,
 * split at each impact in it.  Leaves s->x at the period's end and g its geometry. */
int rc_event_step(sm_sim *s, double t, double *x, double done, foot_geometry *g) {
  const double h = s->model->h_s;
  double trial[NX], mode[NMODE], start_p[3], start_vt[3];
  int was_sliding, rc, side, joint;
  was_sliding = s->contact.sliding && s->contact.mode != MODE_FREE_CONTACT;
  if (was_sliding) { /* where the sliding point starts, for the path it slides */
    foot_geometry g0;
    if ((rc = rc_geometry(s, x, &g0))) return rc;
    rc_contact_point(s, s->contact.mode, s->contact.point, s->contact.other, &g0, start_p, start_vt);
  }
  {
    const long long start_mode = s->contact.mode, start_point = s->contact.point, start_other = s->contact.other;
    int impacts = 0, pieces = 0, finish = 0, stiff = 0, chattered = 0;
    for (;;) {
      const double rest = (1.0 - done) * h;
      double piece = rest, frac_contact = 2.0, frac_stop = 2.0, frac_release = 2.0, frac, t_event, ratio;
      rc_mode_vector(s, mode);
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
        if ((rc = rc_time_step(s, x, piece, trial, NULL)) || (rc = rc_geometry(s, trial, g))) return rc;
        ++s->contact.time_steps;
        if (piece == rest) break;
        memcpy(x, trial, sizeof trial);
        done += piece / h;
        ++pieces;
        continue;
      }
      if ((ratio < PAINLEVE_NEAR || turns_fast(x)) && pieces < 4 * PIECES && rest > 1.5 * h / PIECES)
        piece = h / PIECES;
      if ((rc = rc_step(s, x, mode, piece, trial)) || (rc = rc_geometry(s, trial, g))) return rc;
      if (pulled(s, x, trial)) { /* RK4 across a push this stiff is no answer (a jam developing): time steps are */
        stiff = 1;
        continue;
      }
      if (rc_contact_crossed(s, g) && (rc = locate(s, x, mode, piece, 1, &frac_contact))) return rc;
      if (rc_stop_crossed(s, trial, &side) >= 0 && (rc = locate(s, x, mode, piece, 0, &frac_stop))) return rc;
      if (frac_contact > 1.0 && frac_stop > 1.0 && rc_holds_anything(s)) {
        rates rt;
        if ((rc = rc_derivative(s, trial, mode, &rt))) return rc;
        if (rc_pulls(s, g, &rt) && (rc = locate_release(s, x, mode, piece, &frac_release))) return rc;
      }
      if (frac_contact > 1.0 && frac_stop > 1.0 && frac_release > 1.0 && slip_reversed(s, g)) {
        /* the slip stops inside the piece: stick there (the rest of the step stuck, or sliding again when the
         * friction cone cannot hold it: the transition at the step's end) */
        double frac_stick;
        foot_geometry ge;
        double p[3], vt[3];
        if ((rc = locate_reversal(s, x, mode, piece, &frac_stick))) return rc;
        if ((rc = rc_step(s, x, mode, frac_stick * piece, trial)) || (rc = rc_geometry(s, trial, &ge))) return rc;
        memcpy(x, trial, sizeof trial);
        done += frac_stick * piece / h;
        s->contact.sliding = 0;
        rc_contact_point(s, s->contact.mode, s->contact.point, s->contact.other, &ge, p, vt);
        rc_on_surface(s, p, s->contact.anchor);
        if ((rc = sm_event_value(s, t + done * h, EV_STICK, s->contact.mode, 0.0))) return rc;
        if (++impacts == EVENTS_PER_STEP || done >= 1.0) {
          finish = 1;
          break;
        }
        continue;
      }
      if (frac_release <= 1.0) { /* a multiplier turns to pull inside the piece: let go there */
        foot_geometry ge;
        rates re;
        if ((rc = rc_step(s, x, mode, frac_release * piece, trial)) || (rc = rc_geometry(s, trial, &ge))) return rc;
        memcpy(x, trial, sizeof trial);
        done += frac_release * piece / h;
        if ((rc = rc_settle(s, x, &ge, t + done * h, &re, mode))) return rc;
        if (++impacts == EVENTS_PER_STEP || done >= 1.0) {
          finish = 1;
          break;
        }
        continue;
      }
      if (frac_contact > 1.0 && frac_stop > 1.0) {
        if (piece == rest) break; /* the step's end: trial, g its geometry */
        memcpy(x, trial, sizeof trial);
        done += piece / h;
        ++pieces;
        continue;
      }
      frac = frac_contact <= frac_stop ? frac_contact : frac_stop; /* a tie: the contact first */
      if ((rc = rc_step(s, x, mode, frac * piece, trial))) return rc;
      memcpy(x, trial, sizeof trial);
      t_event = t + done * h + frac * piece;
      if (frac_contact <= frac_stop) {
        foot_geometry ge;
        long long lowest;
        if ((rc = rc_geometry(s, x, &ge))) return rc;
        lowest = rc_new_contact(s, &ge);
        /* The step's last impact is plastic: a foot that bounces again and again inside one step is pressed
         * onto the surface (bounces without end in finite time, as a ball dropped with e < 1), and what follows
         * the last impact is integrated in its mode, not into the surface. */
        rc = lowest < 0 ? 0 : rc_contact_impact(s, x, lowest, t_event, impacts + 1 == EVENTS_PER_STEP);
      } else {
        joint = rc_stop_crossed(s, x, &side);
        rc = rc_stop_impact(s, x, joint, side, t_event);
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
        rc_mode_vector(s, mode);
        if ((rc = rc_step(s, x, mode, (1.0 - done) * h, trial))) return rc; /* into trial: no aliased arguments */
        while (pulled(s, x, trial) && done < 1.0) { /* as above: the rest in time steps */
          const double piece = (1.0 - done) * h > 1.5 * h / PIECES ? h / PIECES : (1.0 - done) * h;
          if ((rc = rc_time_step(s, x, piece, trial, NULL))) return rc;
          ++s->contact.time_steps;
          memcpy(x, trial, sizeof trial);
          done += piece / h;
        }
      } else {
        memcpy(trial, x, sizeof trial);
      }
      if ((rc = rc_geometry(s, trial, g))) return rc;
    }
    memcpy(s->x, trial, sizeof trial);
    /* Modes that chattered rest from the next sample on, as long as the foot rests (rests): hysteresis, so that
     * the event-driven modes do not take it up again at the next sample and chatter as before. */
    if (chattered) s->contact.resting = 1;
    if (was_sliding) { /* the path the contact point slid, along the surface, in the mode the step began in */
      double p[3], vt[3], d[3], dn;
      int i;
      rc_contact_point(s, start_mode, start_point, start_other, g, p, vt);
      for (i = 0; i < 3; ++i) d[i] = p[i] - start_p[i];
      dn = dot3(d, s->model->surface + SURFACE_NORMAL);
      for (i = 0; i < 3; ++i) d[i] -= dn * s->model->surface[SURFACE_NORMAL + i];
      s->contact.slid_total += sqrt(dot3(d, d));
    }
  }
  return 0;
}
