/* Fixed part of every generated NAME_features.h: the per-scan statistics every entry point fills.
 * Placeholders: see contract.h (tk_ becomes the --name prefix, GEN_ the grid's values).
 */
#include <stddef.h>
/* ---- copied into the generated file from here on ---- */
typedef struct {
    size_t n_points;       /* points given */
    size_t n_nonfinite;    /* skipped: NaN or Inf in any of the GEN_STRIDE fields (the float32 path: or
                              a field beyond its bound, 2^20 m or 2^20 channel full scales) */
    size_t n_outside;      /* finite but outside GEN_R_MIN < rho < GEN_R_MAX m */
    size_t n_binned;       /* in some cell (valid or not) */
    size_t n_valid_cells;  /* cells with >= GEN_MIN_POINTS points */
    double scene_normal[3]; /* smallest-eigenvalue eigenvector of all finite points' covariance */
    size_t n_out_of_domain; /* classify_scan: valid cells the model flagged outside its domain */
} tk_features_scan_stats;
