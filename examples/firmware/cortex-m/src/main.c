/* travkan on a Cortex-M: one LiDAR scan -> polar-grid features -> TravKAN-Lite -> P(traversable)
 * per cell, with the generated travkan_features.c and travkan_lite.c (travkan-codegen export
 * --target c --form lite --with-features).  Prints the frame's counts, its cost in core cycles and
 * a coarse map; exits 0 when the frame was classified.
 *
 * The firmware pattern is main()'s three calls: size a static workspace with the header's macro,
 * call NAME_features_classify_scan with the model's batch function, read prob[] and valid[]. */
#include <math.h>
#include <stddef.h>
#include <stdint.h>

#include "board.h"
#include "travkan_features.h"
#include "travkan_lite.h"

#ifndef SCAN_MAX_POINTS
#define SCAN_MAX_POINTS 131072u /* a 64-beam scan: about 125,000 points */
#endif
#define STRIDE TRAVKAN_FEATURES_POINT_STRIDE

extern const float scan_points[];
extern const unsigned char scan_points_end[];

/* Every buffer is static: no heap.  The workspace is the one big one (about 6 bytes a point). */
static uint64_t workspace[TRAVKAN_FEATURES_CLASSIFY_WORKSPACE_BYTES(SCAN_MAX_POINTS) / 8u + 1u];
static float prob[TRAVKAN_FEATURES_CELLS];
static unsigned char valid[TRAVKAN_FEATURES_CELLS];

/* One character per 4 rings x 2 sectors: '.' traversable, '#' not, ' ' unknown (too few points). */
static void print_map(float p_go)
{
    char row[TRAVKAN_FEATURES_SECTORS / 2u + 2u];
    uint32_t ring, sector;
    for (ring = TRAVKAN_FEATURES_RINGS; ring >= 4u; ring -= 4u) {
        for (sector = 0; sector < TRAVKAN_FEATURES_SECTORS / 2u; ++sector) {
            const uint32_t cell = (2u * sector) * TRAVKAN_FEATURES_RINGS + (ring - 4u);
            row[sector] = valid[cell] ? (prob[cell] > p_go ? '.' : '#') : ' ';
        }
        row[TRAVKAN_FEATURES_SECTORS / 2u] = '\n';
        row[TRAVKAN_FEATURES_SECTORS / 2u + 1u] = '\0';
        board_puts(row);
    }
}

int main(void)
{
    const size_t n = (size_t)(scan_points_end - (const unsigned char *)scan_points) / (STRIDE * sizeof(float));
    /* the Lite's rule, margin > TRAVKAN_LITE_THRESHOLD, as a probability */
    const float p_go = 1.0f / (1.0f + expf(-TRAVKAN_LITE_THRESHOLD));
    travkan_features_scan_stats st;
    uint64_t t0, t1;
    size_t c, go = 0;
    int rc;
    if (n > SCAN_MAX_POINTS) {
        board_puts("scan larger than SCAN_MAX_POINTS\n");
        return 1;
    }
    board_timer_start();
    t0 = board_cycles();
    rc = travkan_features_classify_scan(scan_points, n, workspace, sizeof workspace, travkan_lite_f32_batch, prob,
                                        valid, &st);
    t1 = board_cycles();
    for (c = 0; c < TRAVKAN_FEATURES_CELLS; ++c) {
        go += valid[c] && prob[c] > p_go;
    }
    board_puts("travkan: ");
    board_put_u64(st.n_points);
    board_puts(" points, ");
    board_put_u64(st.n_nonfinite);
    board_puts(" skipped, ");
    board_put_u64(st.n_valid_cells);
    board_puts(" valid cells (");
    board_put_u64(st.n_out_of_domain);
    board_puts(" outside the model's domain: unknown), ");
    board_put_u64(go);
    board_puts(" traversable; rc ");
    board_put_u64((uint64_t)(rc < 0 ? 0 : rc));
    board_puts(rc < 0 ? " (an error)" : "");
    board_puts("\ntravkan: frame ");
    board_put_u64(t1 - t0);
    board_puts(" core cycles at the board clock (under QEMU -icount shift=0: x40 instructions)\n");
    print_map(p_go);
    return rc < 0;
}
