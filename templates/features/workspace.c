/* Fixed C of every generated feature extractor: the views of the caller's workspace, the checks
 * of the arguments every entry point runs first, and the statistics' initial values.
 * Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
/* Workspace views; the caller checked size and alignment. */
typedef struct {
    uint32_t *start;              /* cells + 1 */
    uint32_t *order;              /* n_points */
    tk_feat_cell_t *cell;     /* n_points */
} tk_feat_ws;

static tk_feat_ws tk_feat_views(void *ws, size_t n_points)
{
    tk_feat_ws v;
    v.start = (uint32_t *)ws;
    v.order = v.start + GEN_STARTS_U;
    v.cell = (tk_feat_cell_t *)(void *)(v.order + n_points);
    return v;
}

static int tk_feat_check(const void *points, size_t n_points, const void *ws, size_t ws_bytes, size_t need)
{
    if (ws == NULL || (points == NULL && n_points > 0)) {
        return TK_FEATURES_ERR_NULL;
    }
    if (n_points > (size_t)TK_FEATURES_MAX_POINTS) {
        return TK_FEATURES_ERR_TOO_MANY;
    }
    if (ws_bytes < need) {
        return TK_FEATURES_ERR_WORKSPACE;
    }
    if (((uintptr_t)ws & 7u) != 0u) {
        return TK_FEATURES_ERR_ALIGN;
    }
    return TK_FEATURES_OK;
}

static void tk_feat_stats_init(tk_features_scan_stats *st, size_t n_points)
{
    st->n_points = n_points;
    st->n_nonfinite = 0;
    st->n_outside = 0;
    st->n_binned = 0;
    st->n_valid_cells = 0;
    st->scene_normal[0] = 0.0;
    st->scene_normal[1] = 0.0;
    st->scene_normal[2] = 1.0;
    st->n_out_of_domain = 0;
}
