/* The compliant model's horizon driver: sm_run, a whole run (or up to a Python controller's next sample).
 *
 * Per force-sensor sample: accept the last substep's end (the contact update:
 * stick/slip state, wrench, sensor reading), record, run the controller at its
 * samples, then n_sub RK4 substeps.  With the paper's controller a control
 * sample is one call of the generated closed_loop_period (update, controller,
 * saturation and first substep); with a Python controller the driver hands the
 * averaged reading back and resumes with its command, using contact_update and
 * closed_loop_substep.  A substep in which the lowest rim point crosses the
 * surface is redone, split at the crossing located by bisection to 2^-24 of
 * the substep (compliant_steps.c).  Both paths of spacemanip.simulation.simulate()
 * run this code; lanes.c runs up to SM_LANES runs at once through the same steps.
 *
 * Not generated: it is written by hand and compiled with generated/ by
 * spacemanip/library_build.py.
 */
#include <stddef.h>

#include "compliant_steps.h"

static int control_sample_at(const sm_sim *s, long long k) { return k % s->model->per_ctrl == 0 && k < s->model->n_samples; }

/* Run samples s->k .. n_samples.  Returns SM_DONE, SM_NEED_COMMAND (external controller: the averaged
 * reading is in s->average; put the command in s->raw, set s->resume = 1 and call again) or an error. */
int sm_run(sm_sim *s) {
  const double h = s->model->n_sub >= 1 ? s->model->h_s / (double)s->model->n_sub : 0.0;
  accepted a;
  if (!sm_horizon_ok(s)) return SM_BAD_SETUP;
  for (;;) {
    const long long k = s->k;
    const double t = (double)k * s->model->h_s;
    const int control_sample = control_sample_at(s, k);
    int rc;
    if (s->interrupt) return SM_INTERRUPTED; /* checked once a sample: at most a sample's substeps late */
    if (s->resume) {
      s->resume = 0;
      if ((rc = sm_apply_command(s, s->raw, t)) || (rc = sm_begin_substep(s, h, NULL))) return rc;
    } else {
      sm_sample_start(s, k);
      if ((rc = sm_settle(s, t, h, control_sample && !s->model->external, &a))) return rc;
      if ((rc = sm_sample_end(s, k, t, h, control_sample, &a)) != GO_ON) return rc;
    }
    if ((rc = sm_finish_period(s, t, h, &a))) return rc;
  }
}
