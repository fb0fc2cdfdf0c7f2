/* tests/test_cfeatures_build.py: a Cortex-M4F firmware image that calls only
 * travkan_features_classify_scan with the default Lite's float32 batch (generated/), so that
 * -Wl,--gc-sections keeps exactly that path; nm then shows what it links.  With -DLITE_ONLY it
 * calls only the Lite's batch: what the model alone pulls in. */
#include "travkan_features.h"
#include "travkan_lite.h"

static uint64_t ws[TRAVKAN_FEATURES_CLASSIFY_WORKSPACE_BYTES(16) / 8u + 1u];
static float points[16 * TRAVKAN_FEATURES_POINT_STRIDE];
static float prob[TRAVKAN_FEATURES_CELLS];
static unsigned char valid[TRAVKAN_FEATURES_CELLS];

int main(void)
{
#ifdef LITE_ONLY
    (void)ws;
    (void)valid;
    return travkan_lite_f32_batch(points, prob, 1u);
#else
    travkan_features_scan_stats st;
    return travkan_features_classify_scan(points, 16, ws, sizeof ws, travkan_lite_f32_batch, prob, valid, &st);
#endif
}
