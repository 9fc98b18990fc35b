/* The plant of spacemanip's closed loop as plain C: the free-floating manipulator, its compliant contact with
 * the surface, the compliance hinge and the joints' end stops, stepped one force-sensor period at a time.
 *
 * Built from generated/ (CasADi's C output: no CasADi or Python at run time) and the drivers of
 * spacemanip/run/native/ (plant_api.c and the compliant steps it is made of) by `make plant` into
 * build/plant/libspacemanip_plant.{a,so} (`make plant PRESET=flight`: build/plant-flight/, the gimbal's).
 * A library is built for one compliance variant (compliance.axes): the copy of this header beside it defines
 * SM_AXES to that variant before anything else, so that a program compiled with it has the library's sizes, and
 * sm_plant_axes() / sm_plant_nx() let it check at run time.  The structs sm_model and sm_sim are sm_sim.h's;
 * the vector layouts are generated/closed_loop_layout.h's (X_Q, X_Z, X_IMPULSE, NQ, NZ per variant) and
 * generated/MANIFEST.json's ("closed_loop", "variants"); in short:
 *
 *   state x (NX)        [q (NQ): r (3, inertial), base quaternion (w, x, y, z), θ1, d, φ (, ψ);
 *                        z (NZ): ṙ (3, inertial), ḋ, ω0 (3, base frame), θ̇1, φ̇ (, ψ̇);
 *                        the surface's impulse on the robot (3, inertial)]
 *                       NX = 22 for the paper's hinge (axes 1), 24 for the gimbal (axes 2: the roll hinge ψ)
 *   command (5)         [τ0 (3, base frame, N m), τ1 (N m), f2 (N)]; saturated at sm_model.limits
 *   reading (6)         the force sensor: force and moment on the end effector at its contact point, foot frame
 *   wrench (6)          the same, inertial
 *   p                   the robot's parameters, MANIFEST.json's "parameters" order
 *   surface             SURFACE_LAYOUT: normal (3), fall line (3), lateral (3), offset, stiffness, damping,
 *                       friction, tangential stiffness, tangential damping, sole radius
 *
 * Set in an sm_model before sm_plant_start: n_sub (RK4 substeps per period), aligned (1 when p has the paper's
 * aligned geometry, MANIFEST.json's "aligned_geometry"), h_s (the period, s), p, surface, limits and
 * max_events (room for the event log); the rest (n_samples, per_ctrl, the sensor) is the horizon driver's
 * (sm_run) and unused here.  In an sm_sim: model (pointing at it; the drivers never write through it), x,
 * fric (zeros: nothing touching), event_t/event_kind/event_detail, iw and w (work vectors of sm_work_size's
 * sizes); the records are sm_run's.  After each call, in the sm_sim: x, wrench, reading, gap (the lowest
 * rim point's height), foot (contact point, sole normal), stop_depth, k (periods done) and the events.
 *
 * Two modes:
 *   full robot        sm_plant_step: the whole plant, driven by actuator commands;
 *   simulator table   sm_table_step: the plant driven by a measured wrench instead of the contact (the
 *                     paper's Section 5): x's base pose x[X_Q .. X_Q+6] and twist (x[X_Z+Z_VX ..], x[X_Z+Z_WX ..],
 *                     3 each) are what the table must reproduce.
 * Each returns 0 or a negative SM_* code (SM_DIVERGED, SM_TOO_DEEP, SM_BAD_COMMAND, SM_EVENTS_FULL,
 * SM_EVAL_FAILED) with fail_t and fail_value set, or SM_BAD_SETUP before any step when n_sub < 1, h_s is not
 * a finite number > 0, or n_samples or max_events is negative.
 */
#ifndef SM_PLANT_H
#define SM_PLANT_H

#include "sm_sim.h"

/* The compliance variant the library was built for (compliance.axes: SM_AXES there) and its state's size NX. */
long long sm_plant_axes(void);
long long sm_plant_nx(void);

/* The largest integer and real work vectors any plant function needs (allocate iw, w of these sizes). */
void sm_work_size(long long *n_iw, long long *n_w);

/* Start at s->x: the contact update there (wrench, reading, gap); k = 0, no events. */
int sm_plant_start(sm_sim *s);

/* One period: command held (saturated), n_sub RK4 substeps, touchdowns and lift-offs located in them. */
int sm_plant_step(sm_sim *s, const double *command);

/* One period of the simulator table: command and the sensor's reading held, no contact model. */
int sm_table_step(sm_sim *s, const double *command, const double *reading);

#endif
