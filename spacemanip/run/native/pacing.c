/* Real-time pacing of a horizon run (spacemanip hil): each sample starts at its absolute deadline, and its
 * lateness and compute time are recorded (sm_sim's realtime, rt_t0, rt_wake, rec_late, rec_compute).
 * Not generated: written by hand.
 */
#include <errno.h>
#include <time.h>
#ifdef __linux__
#include <sys/prctl.h>
#endif

#include "pacing.h"

static double monotonic_ns(void) {
  struct timespec now;
  clock_gettime(CLOCK_MONOTONIC, &now);
  return 1e9 * (double)now.tv_sec + (double)now.tv_nsec;
}

/* Real time: close the last sample's compute time, sleep to sample k's absolute deadline, record the lateness. */
void sm_pace(sm_sim *s, long long k) {
  double deadline, now = monotonic_ns();
  struct timespec at;
  if (s->pacing.t0 == 0.0) {
    s->pacing.t0 = now;
#ifdef __linux__
    prctl(PR_SET_TIMERSLACK, 1UL); /* wake at the deadline, not up to 50 µs after it (the default slack) */
#endif
  }
  if (k > 0) s->pacing.compute[k - 1] = 1e-9 * (now - s->pacing.wake);
  deadline = s->pacing.t0 + 1e9 * (double)k * s->model->h_s;
  at.tv_sec = (time_t)(deadline / 1e9);
  at.tv_nsec = (long)(deadline - 1e9 * (double)at.tv_sec);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &at, NULL) == EINTR) {
  }
  s->pacing.wake = monotonic_ns();
  s->pacing.late[k] = 1e-9 * (s->pacing.wake - deadline);
}

void sm_run_done(sm_sim *s, long long k) {
  if (s->model->realtime) s->pacing.compute[k] = 1e-9 * (monotonic_ns() - s->pacing.wake);
}
