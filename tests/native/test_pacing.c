/* pacing.c: each sample wakes at its absolute deadline t0 + k h_s, and its lateness and compute time are kept.
 * Lower bounds only (a loaded machine wakes later, never earlier): no timing is asserted from above.
 * sources: pacing.c */
#include <string.h>
#include <time.h>

#include "pacing.h"
#include "check.h"

static double now_ns(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return 1e9 * (double)t.tv_sec + (double)t.tv_nsec;
}

static void busy(double seconds) {
  const double until = now_ns() + 1e9 * seconds;
  while (now_ns() < until) {
  }
}

int main(void) {
  enum { N = 8 };
  static sm_model m;
  static sm_sim s;
  double late[N], compute[N], woke[N], start;
  int k;
  memset(late, 0xff, sizeof late); /* NaN: a sample not recorded stays NaN */
  memset(compute, 0xff, sizeof compute);
  m.h_s = 2e-3;
  m.realtime = 1;
  s.model = &m;
  s.pacing.late = late;
  s.pacing.compute = compute;
  start = now_ns();
  for (k = 0; k < N; ++k) {
    sm_pace(&s, k);
    woke[k] = now_ns();
    if (k == 3) busy(5e-3); /* sample 3 overruns its period by 3 ms: samples 4 and 5 start late */
  }
  sm_run_done(&s, N - 1);

  CHECK(s.pacing.t0 >= start && s.pacing.t0 <= woke[0]); /* the clock starts at the first sample */
  for (k = 0; k < N; ++k) {
    const double deadline = s.pacing.t0 + 1e9 * k * m.h_s;
    CHECK(woke[k] >= deadline);                                    /* never before its deadline */
    CHECK(late[k] >= 0.0 && late[k] <= 1e-9 * (woke[k] - deadline)); /* and late by what it says */
    CHECK(compute[k] >= 0.0);                                      /* every sample's compute time, the last too */
  }
  CHECK(compute[3] >= 5e-3);             /* the overrun is the sample's compute time */
  CHECK(late[4] >= 5e-3 - 2e-3 - 1e-9);  /* deadlines are absolute: sample 4 starts 3 ms behind at least */
  CHECK(woke[N - 1] - woke[0] >= 1e9 * (N - 1) * m.h_s);

  /* not paced: sm_run_done leaves the records alone */
  m.realtime = 0;
  compute[N - 1] = -1.0;
  sm_run_done(&s, N - 1);
  CHECK(compute[N - 1] == -1.0);
  return report();
}
