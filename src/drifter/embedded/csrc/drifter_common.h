/* drifter: the real type and the math every part of the generated pilot uses.
 *
 * drifter_config.h (generated) defines DRIFTER_SINGLE for single precision; the functions
 * below are then the float ones, so the code reads the same in both precisions. */
#ifndef DRIFTER_COMMON_H
#define DRIFTER_COMMON_H

#include <math.h>

#include "drifter_config.h"

#ifdef DRIFTER_SINGLE
typedef float drifter_real;
#define DR(x) ((float)(x))
#define DR_SQRT sqrtf
#define DR_FABS fabsf
#define DR_EXP expf
#define DR_EXPM1 expm1f
#define DR_TANH tanhf
#define DR_LOG logf
#define DR_POW powf
#define DR_SIN sinf
#define DR_COS cosf
#define DR_FLOOR floorf
#define DR_CEIL ceilf
#define DR_FMIN fminf
#define DR_FMAX fmaxf
#define DR_COPYSIGN copysignf
#define DR_EPS 1.1920929e-07f
#else
typedef double drifter_real;
#define DR(x) ((double)(x))
#define DR_SQRT sqrt
#define DR_FABS fabs
#define DR_EXP exp
#define DR_EXPM1 expm1
#define DR_TANH tanh
#define DR_LOG log
#define DR_POW pow
#define DR_SIN sin
#define DR_COS cos
#define DR_FLOOR floor
#define DR_CEIL ceil
#define DR_FMIN fmin
#define DR_FMAX fmax
#define DR_COPYSIGN copysign
#define DR_EPS 2.220446049250313e-16
#endif

#define DR_NAN ((drifter_real)NAN)
#define DR_INF ((drifter_real)INFINITY)
#define DR_ISFINITE(x) (isfinite(x))
#define DR_ISNAN(x) (isnan(x))

#endif /* DRIFTER_COMMON_H */
