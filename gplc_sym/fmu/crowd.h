/*
 * crowd.h - the crowd engine's model (crowd.c): the model contract of model.h, kinds cs, me and
 * controller, for thousands of agents. The law is gplc_sym/crowd.py's, computed by the same
 * CasADi-generated per-agent and per-pair functions, in the same order, so the two agree to
 * the last bit wherever the group solver does (groups.c vs groups.py).
 *
 * The entry points have CasADi's calling convention, so engine.c calls them as it calls a
 * generated model (config.h maps MODEL_EVAL and the rest to them).
 */
#ifndef GPLC_CROWD_H
#define GPLC_CROWD_H

#ifndef casadi_real
#define casadi_real double
#endif
#ifndef casadi_int
#define casadi_int long long int
#endif

int gplc_crowd_model(const casadi_real **arg, casadi_real **res, casadi_int *iw, casadi_real *w, int mem);
int gplc_crowd_model_work(casadi_int *sz_arg, casadi_int *sz_res, casadi_int *sz_iw, casadi_int *sz_w);
/* What a non-zero status of gplc_crowd_model means (the core's error message). */
const char *gplc_crowd_failure(int status);
int gplc_crowd_model_checkout(void);
void gplc_crowd_model_release(int mem);
void gplc_crowd_model_incref(void);
void gplc_crowd_model_decref(void);

#endif
