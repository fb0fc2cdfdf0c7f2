/* The C expression of every feature column, in terms of the locals of the generated
 * tk_feat_cell_fp, in either precision (features.py is the reference, docs/c-features.md; fp_log,
 * fp_cbrt, fp_sqrt, fp_fabs and tk_feat_angle_fp are libm's and acos(nz) in float64, the
 * extractor's own single-precision functions in float32):
 *   l1 <= l2 <= l3  eigenvalues of the cell's covariance (floored), tot = l1 + l2 + l3,
 *   e1, e2, e3      l / tot, (nx, ny, nz) the normal (nz >= 0), gof the mean |point-to-plane|,
 *   czz, cz         z variance and mean, zmin/zmax and hmin/hmax the extrema, nd the point
 *                   count, ring the cell's ring;
 * a channel statistic (rem_*, refl_*) reads slot K of the per-channel arrays cmin, cmax, cmean,
 * cvar and ccov (covariance with the planar range rho; var_rho, rho_ok: its variance is usable).
 *
 * emit/features.py reads these definitions (one a line, "#define TK_FEATURE_<column> <expr>" and
 * "#define TK_CHANNEL_<stat>(K) <expr>") and expands each one at generation time as the
 * preprocessor would: K becomes the channel's slot and the placeholders of contract.h their
 * values; the generated file holds the expanded expressions, never these macros.  The columns
 * defined here are the ones the C extractor can emit.
 */
#ifndef TK_FEATURES_FORMULAS_H
#define TK_FEATURES_FORMULAS_H
#include "contract.h"

#define TK_FEATURE_linearity (l3 - l2) / l3
#define TK_FEATURE_planarity (l2 - l1) / l3
#define TK_FEATURE_sphericity l1 / l3
#define TK_FEATURE_omnivariance fp_cbrt(e1 * e2 * e3)
#define TK_FEATURE_anisotropy (l3 - l1) / l3
#define TK_FEATURE_eigenentropy -((e1 * fp_log(e1) + e2 * fp_log(e2)) + e3 * fp_log(e3))
#define TK_FEATURE_curvature l1 / tot
#define TK_FEATURE_linearity_ref (l1 - l2) / l1
#define TK_FEATURE_planarity_ref (l2 - l3) / l1
#define TK_FEATURE_sphericity_ref l3 / l1
#define TK_FEATURE_omnivariance_ref fp_cbrt(l1 * l2 * l3)
#define TK_FEATURE_anisotropy_ref (l1 - l3) / l1
#define TK_FEATURE_eigenentropy_ref -((l1 * fp_log(l1) + l2 * fp_log(l2)) + l3 * fp_log(l3))
#define TK_FEATURE_curvature_ref l3 / tot
#define TK_FEATURE_sum_of_eigenvalues tot
#define TK_FEATURE_angle tk_feat_angle_fp(nx, ny, nz)
#define TK_FEATURE_goodness_of_fit gof
#define TK_FEATURE_roughness czz
#define TK_FEATURE_nvx nx
#define TK_FEATURE_nvy ny
#define TK_FEATURE_nvz nz
#define TK_FEATURE_unevenness REAL_ONE / nd
#define TK_FEATURE_surface_density nd / tk_feat_ring_area_fp[ring]
#define TK_FEATURE_z_diff hmax - hmin
#define TK_FEATURE_z_ave cz
#define TK_FEATURE_z_var czz
#define TK_FEATURE_z_std fp_sqrt(czz)
#define TK_FEATURE_z_min zmin
#define TK_FEATURE_z_max zmax

#define TK_CHANNEL_min(K) cmin[K]
#define TK_CHANNEL_max(K) cmax[K]
#define TK_CHANNEL_mean(K) cmean[K]
#define TK_CHANNEL_var(K) cvar[K]
#define TK_CHANNEL_disp(K) fp_sqrt(cvar[K]) / (fp_fabs(cmean[K]) + REAL_DISP_EPS)
#define TK_CHANNEL_rad_slope(K) (rho_ok ? ccov[K] / var_rho : REAL_ZERO)
#define TK_CHANNEL_rad_corr(K) tk_feat_clip1_fp((rho_ok && cvar[K] >= REAL_CHANNEL_VAR_EPS) ? ccov[K] / fp_sqrt(cvar[K] * var_rho) : REAL_ZERO)

#endif
