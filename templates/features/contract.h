/* Lint stand-in for a generated NAME_features.c around the fixed fragments in templates/features/.
 * Never copied into generated code: each fragment includes it so that it compiles on its own,
 *   cc -std=c99 -pedantic -Wall -Wextra -Werror -Wconversion -Wdouble-promotion -c FRAGMENT.c
 * (add -DLINT_F64 for the double flavour; tests/test_fixed_c.py does both with gcc and clang).
 *
 * The placeholders are those of templates/runtime/contract.h, replaced identifier by identifier
 * when templates/features.{c,h}.j2 include a fragment (emit/env.py fixed_c):
 *   tk_x, TK_X     the extractor's --features-name prefix (tk alone: the name)
 *   a _fp part     the points' precision, f32 or f64 (the fragment is emitted once per precision)
 *   fp_real        float / double (fp_bits: the unsigned integer of its width); REAL_X a constant of
 *                  that precision (REAL_ZERO 0.0f / 0.0, the eigen-solver's and features.py's thresholds);
 *                  fp_sqrt, fp_fabs, fp_log, fp_cbrt: libm's double functions, or for float32 sqrtf,
 *                  fabsf and the extractor's own log and cbrt (features/f32/math.c, no libm);
 *                  fp_widen(v): v as a double (float32: exactly, by its bits, features/f32/math.c)
 *   GEN_X          the grid's and the feature set's values (emit/features.py _generation_tokens):
 *                  GEN_X a C integer, GEN_X_U the same with the u suffix, GEN_X_F64 a double
 * Here they stand for a 64 x 128 grid, 29 features, 4 fields a point and a 256-point self-test.
 */
#ifndef TK_FEATURES_CONTRACT_H
#define TK_FEATURES_CONTRACT_H

#include <math.h>
#include <stddef.h>
#include <stdint.h>

/* a fragment's static functions are called by the generated code around it, absent here */
#pragma GCC diagnostic ignored "-Wunused-function"

#ifdef LINT_F64
typedef double fp_real;
typedef uint64_t fp_bits;
#define REAL_ZERO 0.0
#define REAL_ONE 1.0
#define REAL_EXP_SHIFT 52
#define REAL_EXP_FIELD 0x7ffu
#define REAL_EXP_BIAS 1023
#define REAL_JACOBI_TINY 1e-33
#define REAL_THETA_BIG 1e8
#define REAL_EIG_FLOOR 1e-16
#define REAL_LOG_EPS 0.0001
#define REAL_DISP_EPS 1e-06
#define REAL_RHO_VAR_EPS 1e-06
#define REAL_CHANNEL_VAR_EPS 1e-12
#define fp_sqrt sqrt
#define fp_fabs fabs
#define fp_log log
#define fp_cbrt cbrt
#define fp_widen(v) (double)(v)
#else
typedef float fp_real;
typedef uint32_t fp_bits;
#define REAL_ZERO 0.0f
#define REAL_ONE 1.0f
#define REAL_EXP_SHIFT 23
#define REAL_EXP_FIELD 0xffu
#define REAL_EXP_BIAS 127
#define REAL_JACOBI_TINY 3e-16f
#define REAL_THETA_BIG 1e4f
#define REAL_EIG_FLOOR 1e-16f
#define REAL_LOG_EPS 0.0001f
#define REAL_DISP_EPS 1e-06f
#define REAL_RHO_VAR_EPS 1e-06f
#define REAL_CHANNEL_VAR_EPS 1e-12f
#define fp_sqrt sqrtf
#define fp_fabs fabsf
#define fp_log tk_feat_log_f32
#define fp_cbrt tk_feat_cbrt_f32
#define fp_widen tk_feat_widen
#endif

#define GEN_RINGS_U 64u
#define GEN_LAST_RING_U 63u
#define GEN_SECTORS_U 128u
#define GEN_CELLS_U 8192u
#define GEN_STARTS_U 8193u
#define GEN_DIM 29
#define GEN_DIM_U 29u
#define GEN_DIM_AND_LOGITS_U 31u
#define GEN_STRIDE 4
#define GEN_STRIDE_U 4u
#define GEN_INV_DR 1.7297297297297298
#define GEN_INV_DR_F32 1.7297298f
#define GEN_R_MIN_F32 3.0f
#define GEN_R_LO2_F32 8.999966f
#define GEN_R_HI2_F32 1600.0061f
#define GEN_RINGS_I 64
#define GEN_RING_TOL_F32 1.2e-4f
#define GEN_SECTOR_TOL_F32 1.2e-6f
#define GEN_SECTOR_BINS_U 64u
#define GEN_SUM_BLOCK_U 64u
#define GEN_INV_DTHETA 20.371832715762604
#define GEN_RING_MARGIN_LO 4.547473508864641e-13
#define GEN_RING_MARGIN_HI 0.9999999999995453
#define GEN_SECTOR_MARGIN_LO 4.076185532556067e-09
#define GEN_SECTOR_MARGIN_HI 0.9999999959238145
#define GEN_PI 3.141592653589793
#define GEN_HALF_PI 1.5707963267948966
#define GEN_ST_POINTS 256
#define GEN_ST_POINTS_U 256u
#define GEN_ST_POINTS_F64 256.0
#define GEN_ST_CELLS 6
#define GEN_ST_CELLS_U 6u
#define GEN_ST_MAX_COUNT 32
#define GEN_HAS_DOMAIN 1

/* from the generated NAME_features.h */
#define TK_FEATURES_RESTRICT restrict
#define TK_FEATURES_MIN_POINTS 4u
#define TK_FEATURES_MAX_POINTS 4294967294u
#define TK_FEATURES_CHUNK 64u
#define TK_FEATURES_OOD_UNKNOWN 1
#define TK_FEATURES_WORKSPACE_BYTES(n_points) \
    ((((size_t)GEN_STARTS_U * 4u) + (size_t)(n_points) * 6u + 7u) & ~(size_t)7u)
#define TK_FEATURES_CLASSIFY_WORKSPACE_BYTES(n_points) \
    (TK_FEATURES_WORKSPACE_BYTES(n_points) + (size_t)TK_FEATURES_CHUNK * 256u)
#include "codes.h"
#include "scan_stats.h"
typedef int (*tk_features_model_f32_fn)(const float *x, float *logits, size_t n);
typedef int (*tk_features_model_f64_fn)(const double *x, double *logits, size_t n);
void tk_features_normalize_f64(double *x, size_t n);
void tk_features_normalize_f32(float *x, size_t n);

/* from the top of the generated NAME_features.c */
#define TK_FEATURES_NONFINITE 65535u
#define TK_FEATURES_OUTSIDE   65534u
#define TK_FEATURES_JACOBI_SWEEPS 16
typedef uint16_t tk_feat_cell_t;

#endif
