/* scan_map -- the whole firmware path in C: a raw LiDAR scan (.bin, float32 records) -> the
 * generated feature extractor (NAME_features.c) -> the generated model (travkan_lite.c or
 * travkan_spline.c) -> P(traversable) per polar cell, printed as a map.
 *
 *   scan_map SCAN.bin [MAP.pgm]
 *
 * SCAN.bin: SemanticKITTI velodyne layout, float32 x, y, z, remission per point (kitti5 layout with
 * a 5th float, reflectivity, for extractors emitted with reflectivity features).
 * stdout: an ASCII map, one row per ring (far ring on top), one column per sector:
 *   '.' traversable (p > 0.5), '#' not traversable, ' ' unknown (fewer than min_points points).
 * MAP.pgm (optional): a top-down 8-bit image, 10 px per metre around the sensor (+x up):
 *   255 traversable, 96 not traversable, 0 unknown or outside the grid.
 * stderr: one summary line.  Exit status 0, or 2 with one line on stderr for a missing,
 * malformed or too large scan.
 *
 * No heap: the points, the workspace and the outputs are static buffers sized at compile time
 * (SCAN_MAX_POINTS); a firmware keeps the classify call and replaces the file reading.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#ifndef MODEL_NAME
#define MODEL_NAME travkan_lite
#define MODEL_HEADER "travkan_lite.h"
#endif
#ifndef FEAT_NAME
#define FEAT_NAME travkan
#define FEAT_UNAME TRAVKAN
#define FEAT_HEADER "travkan_features.h"
#endif
#include MODEL_HEADER
#include FEAT_HEADER

#define TK_CAT_(a, b) a##b
#define TK_CAT(a, b) TK_CAT_(a, b)
#define MODEL_FN(suffix) TK_CAT(MODEL_NAME, suffix)
#define FEAT_FN(suffix) TK_CAT(FEAT_NAME, suffix)
#define FEAT_K(suffix) TK_CAT(FEAT_UNAME, suffix)

#define RINGS FEAT_K(_FEATURES_RINGS)
#define SECTORS FEAT_K(_FEATURES_SECTORS)
#define CELLS FEAT_K(_FEATURES_CELLS)
#define STRIDE FEAT_K(_FEATURES_POINT_STRIDE)
#ifndef SCAN_MAX_POINTS
#define SCAN_MAX_POINTS 200000u
#endif
#define PGM_SIDE 801 /* pixels: +-40 m at 10 px/m */

static float points[SCAN_MAX_POINTS * STRIDE];
static uint64_t workspace[FEAT_K(_FEATURES_CLASSIFY_WORKSPACE_BYTES)(SCAN_MAX_POINTS) / 8u + 1u];
static float prob[CELLS];
static unsigned char valid[CELLS];
static unsigned char image[PGM_SIDE * PGM_SIDE];

/* Reads the whole scan into `points`; returns the point count, or -1 (reported). */
static long read_scan(const char *path)
{
    FILE *fp = fopen(path, "rb");
    long size;
    size_t n;
    if (fp == NULL) {
        fprintf(stderr, "scan_map: error: %s: cannot open\n", path);
        return -1;
    }
    if (fseek(fp, 0L, SEEK_END) != 0 || (size = ftell(fp)) < 0 || fseek(fp, 0L, SEEK_SET) != 0) {
        fprintf(stderr, "scan_map: error: %s: cannot determine the file size\n", path);
        fclose(fp);
        return -1;
    }
    if (size == 0 || (unsigned long)size % (4ul * STRIDE) != 0ul) {
        fprintf(stderr, "scan_map: error: %s: %ld bytes is not a positive multiple of the %lu-byte record\n", path,
                size, 4ul * STRIDE);
        fclose(fp);
        return -1;
    }
    n = (size_t)size / (4u * STRIDE);
    if (n > (size_t)SCAN_MAX_POINTS) {
        fprintf(stderr, "scan_map: error: %s: %lu points, this build holds at most %lu (SCAN_MAX_POINTS)\n", path,
                (unsigned long)n, (unsigned long)SCAN_MAX_POINTS);
        fclose(fp);
        return -1;
    }
    if (fread(points, 4u * STRIDE, n, fp) != n) { /* little-endian IEEE-754 host */
        fprintf(stderr, "scan_map: error: %s: short read\n", path);
        fclose(fp);
        return -1;
    }
    fclose(fp);
    return (long)n;
}

static char cell_char(size_t c)
{
    return valid[c] ? (prob[c] > 0.5f ? '.' : '#') : ' ';
}

static void print_map(void)
{
    size_t ring, sector;
    for (ring = RINGS; ring-- > 0;) {
        for (sector = 0; sector < SECTORS; ++sector) {
            putchar(cell_char(sector * RINGS + ring));
        }
        putchar('\n');
    }
}

/* Top-down raster: each pixel centre is binned like a point (the extractor's rule, in float64). */
static int write_pgm(const char *path)
{
    const double r_min = FEAT_K(_FEATURES_R_MIN), r_max = FEAT_K(_FEATURES_R_MAX);
    const double dr = (r_max - r_min) / (double)RINGS, dtheta = 6.283185307179586 / (double)SECTORS;
    FILE *fp;
    int row, col;
    for (row = 0; row < PGM_SIDE; ++row) {
        for (col = 0; col < PGM_SIDE; ++col) {
            const double x = (double)(PGM_SIDE / 2 - row) * 0.1, y = (double)(PGM_SIDE / 2 - col) * 0.1;
            const double rho = sqrt(x * x + y * y);
            unsigned char v = 0;
            if (rho > r_min && rho < r_max) {
                double phi = atan2(y, x);
                size_t ring = (size_t)((rho - r_min) / dr), sector;
                phi = phi < 0.0 ? phi + 6.283185307179586 : phi;
                sector = (size_t)(phi / dtheta) % SECTORS;
                ring = ring < RINGS ? ring : RINGS - 1u;
                v = (unsigned char)(valid[sector * RINGS + ring] ? (prob[sector * RINGS + ring] > 0.5f ? 255 : 96) : 0);
            }
            image[row * PGM_SIDE + col] = v;
        }
    }
    fp = fopen(path, "wb");
    if (fp == NULL) {
        fprintf(stderr, "scan_map: error: %s: cannot write\n", path);
        return -1;
    }
    fprintf(fp, "P5\n%d %d\n255\n", PGM_SIDE, PGM_SIDE);
    if (fwrite(image, 1, sizeof image, fp) != sizeof image || fclose(fp) != 0) {
        fprintf(stderr, "scan_map: error: %s: write failed\n", path);
        return -1;
    }
    return 0;
}

int main(int argc, char **argv)
{
    FEAT_FN(_features_scan_stats) st;
    unsigned long traversable = 0;
    size_t c;
    long n;
    int rc;
    if (argc < 2 || argc > 3) {
        fprintf(stderr, "usage: %s SCAN.bin [MAP.pgm]   (%s)\n", argv[0], FEAT_FN(_features_info)());
        return 2;
    }
    if ((n = read_scan(argv[1])) < 0) {
        return 2;
    }
    /* the firmware call: points -> features -> model -> P(traversable) per cell */
    rc = FEAT_FN(_features_classify_scan)(points, (size_t)n, workspace, sizeof workspace, MODEL_FN(_f32_batch), prob, valid, &st);
    if (rc < 0) {
        fprintf(stderr, "scan_map: error: %s: classify_scan failed with code %d\n", argv[1], rc);
        return 2;
    }
    for (c = 0; c < CELLS; ++c) {
        traversable += (valid[c] && prob[c] > 0.5f) ? 1ul : 0ul;
    }
    print_map();
    if (argc == 3 && write_pgm(argv[2]) != 0) {
        return 2;
    }
    fprintf(stderr, "scan_map: %lu points, %lu non-finite, %lu outside, %lu valid cells, %lu traversable, rc %d\n",
            (unsigned long)st.n_points, (unsigned long)st.n_nonfinite, (unsigned long)st.n_outside,
            (unsigned long)st.n_valid_cells, traversable, rc);
    return 0;
}
