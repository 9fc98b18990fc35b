/* The plant alone (sm_plant.h): the compliant model's steps driven by a caller's commands, one sensor period a
 * call, and the simulator table's step.  Not generated: written by hand.
 */
#include <stddef.h>
#include <string.h>

#include "compliant_steps.h"

typedef int (*work_size_fn)(casadi_int *, casadi_int *, casadi_int *, casadi_int *);

/* Work vector sizes for any of the functions used here. */
void sm_work_size(long long *n_iw, long long *n_w) {
  static const work_size_fn sizes[] = {closed_loop_substep_work,         contact_update_work,
                                       closed_loop_period_work,          closed_loop_substep_aligned_work,
                                       contact_update_aligned_work,      closed_loop_period_aligned_work,
                                       table_substep_work,               table_substep_aligned_work,
                                       rigid_step_work,                  rigid_step_aligned_work,
                                       rigid_no_stops_step_work,       rigid_no_stops_step_aligned_work,
                                       rigid_derivative_work,            rigid_derivative_aligned_work,
                                       rigid_impact_work,                rigid_impact_aligned_work,
                                       rigid_kinematics_work,            rigid_kinematics_aligned_work,
                                       rigid_rim_work,                   rigid_rim_aligned_work,
                                       paper_control_work,               paper_control_aligned_work};
  casadi_int a, r, iw, w;
  size_t i;
  *n_iw = 0;
  *n_w = 0;
  for (i = 0; i < sizeof sizes / sizeof sizes[0]; ++i) {
    sizes[i](&a, &r, &iw, &w);
    if (iw > *n_iw) *n_iw = iw;
    if (w > *n_w) *n_w = w;
  }
}

long long sm_plant_axes(void) { return SM_AXES; }

long long sm_plant_nx(void) { return NX; }

int sm_plant_start(sm_sim *s) {
  accepted a;
  int rc;
  if ((rc = sm_start(s))) return rc;
  return sm_settle(s, 0.0, s->model->h_s / (double)s->model->n_sub, 0, &a);
}

int sm_plant_step(sm_sim *s, const double *command) {
  const double h = s->model->n_sub >= 1 ? s->model->h_s / (double)s->model->n_sub : 0.0, t = (double)s->k * s->model->h_s;
  accepted a;
  int rc;
  if (!sm_setup_ok(s)) return SM_BAD_SETUP;
  if ((rc = sm_apply_command(s, command, t)) || (rc = sm_begin_substep(s, h, NULL)) || (rc = sm_finish_period(s, t, h, &a)))
    return rc;
  return sm_settle(s, (double)s->k * s->model->h_s, h, 0, &a);
}

int sm_table_step(sm_sim *s, const double *command, const double *reading) {
  const double h = s->model->n_sub >= 1 ? s->model->h_s / (double)s->model->n_sub : 0.0, t = (double)s->k * s->model->h_s;
  double x_next[NX];
  int i, rc;
  if (!sm_setup_ok(s)) return SM_BAD_SETUP;
  if ((rc = sm_apply_command(s, command, t))) return rc;
  for (i = 0; i < s->model->n_sub; ++i) {
    const double *arg[SZ_ARG] = {s->x, s->u, reading, s->model->p, &h};
    double *res[SZ_RES] = {x_next};
    if ((s->model->aligned ? table_substep_aligned : table_substep)(arg, res, s->iw, s->w, 0)) return SM_EVAL_FAILED;
    memcpy(s->x, x_next, sizeof x_next);
  }
  s->k++;
  memcpy(s->reading, reading, sizeof s->reading);
  return sm_check_state(s, (double)s->k * s->model->h_s);
}
