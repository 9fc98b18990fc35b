/* sm_sim's layout as the compiler laid it out, for its ctypes face's check at load (spacemanip.native).
 * Not generated: written by hand beside sm_sim.h. */
#include <stddef.h>

#include "sm_sim.h"

#define FIELD(f) {#f, offsetof(sm_sim, f), sizeof(((sm_sim *)0)->f)}

static const struct {
  const char *name;
  size_t offset, size;
} fields[] = {
    FIELD(n_samples),     FIELD(per_ctrl),    FIELD(n_sub),          FIELD(external),     FIELD(max_events),
    FIELD(aligned),       FIELD(h_s),         FIELD(p),              FIELD(surface),      FIELD(control),
    FIELD(limits),        FIELD(k),           FIELD(resume),         FIELD(saturated),    FIELD(phase),
    FIELD(n_events),      FIELD(pending),     FIELD(interrupt),      FIELD(x),            FIELD(fric),
    FIELD(cstate),        FIELD(u),           FIELD(raw),            FIELD(x_start),      FIELD(gap_start),
    FIELD(reading),       FIELD(wrench),      FIELD(sensor_sum),     FIELD(average),      FIELD(foot),
    FIELD(sensor_std),    FIELD(sensor_bias), FIELD(noise_seed),     FIELD(stop_depth),   FIELD(stop_peak),
    FIELD(gap),           FIELD(peak),        FIELD(fail_t),         FIELD(fail_value),   FIELD(depth_peak), FIELD(rec_x),
    FIELD(rec_u),         FIELD(rec_force),   FIELD(rec_fric),       FIELD(rec_foot),     FIELD(rec_flags),
    FIELD(event_t),       FIELD(event_kind),  FIELD(event_detail),   FIELD(event_value),  FIELD(rigid),
    FIELD(contact_mode),  FIELD(contact_point), FIELD(contact_other), FIELD(sliding),     FIELD(held),
    FIELD(anchor),        FIELD(anchor_rotation), FIELD(slide_direction), FIELD(slid_total), FIELD(time_steps), FIELD(resting),
    FIELD(realtime),      FIELD(rt_t0),       FIELD(rt_wake),        FIELD(rec_late),     FIELD(rec_compute),
    FIELD(iw),            FIELD(w),
};

long long sm_struct_size(void) { return (long long)sizeof(sm_sim); }

const char *sm_sim_field(long long i, long long *offset, long long *size) {
  if (i < 0 || i >= (long long)(sizeof fields / sizeof fields[0])) return NULL;
  *offset = (long long)fields[i].offset;
  *size = (long long)fields[i].size;
  return fields[i].name;
}
