/* The steps library's driver (solver/engine/points.py): runs `n_steps` steps of the step
   function from rest for each of `n` points, LB_LANES at a time through the step's lane
   copy where one was made, then the final read. The LB_* names are #defined by
   points.py before this text; LB_STEP_work and LB_FINAL_work are replaced by the
   generated functions' work-size queries. */
#include <stdlib.h>
#include <string.h>

CASADI_SYMBOL_EXPORT int loopbend_lanes(void) { return LB_LANES; }

CASADI_SYMBOL_EXPORT int loopbend_steps(const casadi_real* in, casadi_real* out, int n,
                                        int n_steps) {
  casadi_int a1, r1, i1, w1, a2, r2, i2, w2, sa, sr, si, sw;
  int flag = 0, k = 0, lanes = LB_LANES > 1 ? LB_LANES : 1;
  LB_STEP_work(&a1, &r1, &i1, &w1);
  LB_FINAL_work(&a2, &r2, &i2, &w2);
  sa = a1 > a2 ? a1 : a2; sr = r1 > r2 ? r1 : r2; si = i1 > i2 ? i1 : i2; sw = w1 > w2 ? w1 : w2;
  const casadi_real** arg = malloc(sizeof(casadi_real*) * (sa > 2 ? sa : 2));
  casadi_real** res = malloc(sizeof(casadi_real*) * (sr > 1 ? sr : 1));
  casadi_int* iw = malloc(sizeof(casadi_int) * (si > 1 ? si : 1));
  casadi_real* w = malloc(sizeof(casadi_real) * (sw > 1 ? sw : 1));
  casadi_real* z = malloc(sizeof(casadi_real) * 2 * LB_N_CARRY * lanes);
  casadi_real* qs = malloc(sizeof(casadi_real) * LB_N_IN * lanes);
  casadi_real* zk = malloc(sizeof(casadi_real) * LB_N_CARRY);
  casadi_real *a, *b, *t;
  if (!arg || !res || !iw || !w || !z || !qs || !zk) flag = -1;
#if LB_LANES > 1
  for (; k + LB_LANES <= n && !flag; k += LB_LANES) {
    for (int l = 0; l < LB_LANES; ++l)
      for (int i = 0; i < LB_N_IN; ++i) qs[i * LB_LANES + l] = in[(size_t)(k + l) * LB_N_IN + i];
    a = z; b = z + LB_N_CARRY * LB_LANES;
    memset(a, 0, sizeof(casadi_real) * LB_N_CARRY * LB_LANES);
    for (int s = 0; s < n_steps; ++s) { LB_LANE_STEP(a, qs, b); t = a; a = b; b = t; }
    for (int l = 0; l < LB_LANES && !flag; ++l) {
      for (int i = 0; i < LB_N_CARRY; ++i) zk[i] = a[i * LB_LANES + l];
      arg[0] = zk;
      arg[1] = in + (size_t)(k + l) * LB_N_IN;
      res[0] = out + (size_t)(k + l) * LB_N_OUT;
      flag = LB_FINAL(arg, res, iw, w, 0);
    }
  }
#endif
  for (; k < n && !flag; ++k) {
    const casadi_real* qk = in + (size_t)k * LB_N_IN;
    a = z; b = z + LB_N_CARRY;
    memset(a, 0, sizeof(casadi_real) * LB_N_CARRY);
    for (int s = 0; s < n_steps && !flag; ++s) {
      arg[0] = a; arg[1] = qk; res[0] = b;
      flag = LB_STEP(arg, res, iw, w, 0);
      t = a; a = b; b = t;
    }
    arg[0] = a; arg[1] = qk; res[0] = out + (size_t)k * LB_N_OUT;
    if (!flag) flag = LB_FINAL(arg, res, iw, w, 0);
  }
  free(arg); free(res); free(iw); free(w); free(z); free(qs); free(zk);
  return flag;
}
