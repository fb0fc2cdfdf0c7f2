/* Fixed part of every generated NAME_features.h: the stack bound and the return codes.
 * Placeholders: see contract.h (tk_/TK_ become the --name prefix).
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* Upper bound of the deepest call's stack (classify_scan -> extractor -> eigen-solver, libm
 * excluded), checked by scripts/firmware_check.sh against -fstack-usage: about 1.5 KiB measured
 * on x86-64 and Cortex-M4F.  The big buffers are all in the caller's workspace. */
#define TK_FEATURES_STACK_BYTES  2048u

/* Return codes: 0 or a positive OR of warning flags on success, a negative code on error
 * (then every output is zero-filled and no workspace byte beyond ws_bytes is touched). */
#define TK_FEATURES_OK                 0
#define TK_FEATURES_WARN_NONFINITE     1  /* points with NaN/Inf in any field were skipped */
#define TK_FEATURES_WARN_NO_VALID_CELL 2  /* no cell reached the minimum point count */
#define TK_FEATURES_WARN_MODEL         4  /* the model's batch call returned a non-zero flag */
/* The generated model's NAME_OUT_OF_DOMAIN flag: a cell beyond the model's training domain. When a
 * chunk's batch call raises it, classify_scan asks the model cell by cell which ones, counts them
 * (scan_stats.n_out_of_domain) and, under TK_FEATURES_OOD_UNKNOWN 1, reports P = 0 for them: unknown,
 * so not traversable, as for an invalid cell. */
#define TK_FEATURES_MODEL_OUT_OF_DOMAIN 8
#define TK_FEATURES_ERR_NULL        (-1) /* a required pointer is NULL */
#define TK_FEATURES_ERR_WORKSPACE   (-2) /* ws_bytes is smaller than the *_WORKSPACE_BYTES macro */
#define TK_FEATURES_ERR_ALIGN       (-3) /* the workspace is not 8-byte aligned */
#define TK_FEATURES_ERR_TOO_MANY    (-4) /* n_points > TK_FEATURES_MAX_POINTS */
