/* classify_cells -- firmware-style example: read polar-grid cells from a binary file, classify
 * them with a generated travkan-codegen model (default ../../generated/travkan_lite.c) and print
 * per-cell traversability.
 *
 *   classify_cells CELLS.bin        one line per cell on stdout, a summary on stderr
 *
 * Cells file (little-endian; written by scripts/cells_to_bin.py):
 *   offset 0   4 bytes  magic "TKC1"
 *   offset 4   uint32   n_in     features per cell (must equal <MODEL>_N_IN)
 *   offset 8   uint32   n_cells
 *   offset 12  uint32   reserved (0)
 *   offset 16  float32  x[n_cells][n_in], row-major, raw (un-normalised) features in the model's order
 *
 * Output: "cell p_traversable traversable flags", p = softmax(logits)[1] = 1 / (1 + exp(l0 - l1)).
 * A cell flagged <MODEL>_NONFINITE_INPUT is reported as not traversable (no decision is a "no").
 * Exit status: 0 ok, 2 bad arguments or a malformed cells file (one line on stderr).
 *
 * What a firmware keeps from this file: the classify_chunk() calling pattern. Everything in the
 * "input stage" is host I/O and is replaced by the robot's own cell source.
 */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

/* Model binding: the Makefile passes NAME/UNAME/header of the artifact (default travkan_lite). */
#ifndef MODEL_NAME
#define MODEL_NAME travkan_lite
#define MODEL_UNAME TRAVKAN_LITE
#define MODEL_HEADER "travkan_lite.h"
#endif
#include MODEL_HEADER

#define TK_CAT_(a, b) a##b
#define TK_CAT(a, b) TK_CAT_(a, b)
#define MODEL_FN(suffix) TK_CAT(MODEL_NAME, suffix)  /* travkan_lite_f32_batch, ... */
#define MODEL_K(suffix) TK_CAT(MODEL_UNAME, suffix)  /* TRAVKAN_LITE_N_IN, ... */

#define N_IN MODEL_K(_N_IN)
#define N_OUT MODEL_K(_N_OUT)
#define FLAG_NONFINITE MODEL_K(_NONFINITE_INPUT)
#define CHUNK 32 /* cells per batch call: CHUNK * (N_IN + N_OUT) floats live on the stack */

/* ------------------------------------------------------------------ input stage
 * A cell source fills up to `max` rows of N_IN floats and returns how many it wrote (0 = done,
 * -1 = error, already reported). This one reads a TKC1 cells file; scan_map.c computes the
 * rows from a raw scan with the generated feature extractor instead. */
struct cell_file {
    FILE *fp;
    const char *path;
    uint32_t n_cells;
    uint32_t n_read;
};

static uint32_t le32(const unsigned char *b)
{
    return (uint32_t)b[0] | ((uint32_t)b[1] << 8) | ((uint32_t)b[2] << 16) | ((uint32_t)b[3] << 24);
}

static int cell_file_open(struct cell_file *cf, const char *path)
{
    unsigned char head[16];
    long size;
    uint32_t n_in;
    cf->path = path;
    cf->n_read = 0;
    cf->fp = fopen(path, "rb");
    if (cf->fp == NULL) {
        fprintf(stderr, "classify_cells: error: %s: cannot open\n", path);
        return -1;
    }
    if (fread(head, 1, sizeof head, cf->fp) != sizeof head || memcmp(head, "TKC1", 4) != 0) {
        fprintf(stderr, "classify_cells: error: %s: not a TKC1 cells file (bad magic or short header)\n", path);
        return -1;
    }
    n_in = le32(head + 4);
    cf->n_cells = le32(head + 8);
    if (n_in != (uint32_t)N_IN) {
        fprintf(stderr, "classify_cells: error: %s: %lu features per cell, the model expects %d\n", path,
                (unsigned long)n_in, N_IN);
        return -1;
    }
    if (le32(head + 12) != 0u) {
        fprintf(stderr, "classify_cells: error: %s: reserved header field is not 0\n", path);
        return -1;
    }
    if (fseek(cf->fp, 0L, SEEK_END) != 0 || (size = ftell(cf->fp)) < 0 || fseek(cf->fp, 16L, SEEK_SET) != 0) {
        fprintf(stderr, "classify_cells: error: %s: cannot determine the file size\n", path);
        return -1;
    }
    if ((unsigned long)size - 16ul != (unsigned long)cf->n_cells * (unsigned long)N_IN * 4ul) {
        fprintf(stderr, "classify_cells: error: %s: %ld bytes, the header promises 16 + %lu cells x %d x 4\n", path,
                size, (unsigned long)cf->n_cells, N_IN);
        return -1;
    }
    return 0;
}

static int cell_file_next(struct cell_file *cf, float *x, size_t max)
{
    unsigned char raw[4];
    size_t want = cf->n_cells - cf->n_read, c, i;
    if (want > max) {
        want = max;
    }
    for (c = 0; c < want; ++c) {
        for (i = 0; i < (size_t)N_IN; ++i) {
            uint32_t bits;
            if (fread(raw, 1, 4, cf->fp) != 4) {
                fprintf(stderr, "classify_cells: error: %s: truncated at cell %lu\n", cf->path,
                        (unsigned long)(cf->n_read + c));
                return -1;
            }
            bits = le32(raw);
            memcpy(&x[c * (size_t)N_IN + i], &bits, sizeof bits); /* IEEE-754 binary32 host */
        }
    }
    cf->n_read += (uint32_t)want;
    return (int)want;
}

/* ------------------------------------------------------------------ classification
 * The firmware pattern: one batch call per chunk; only when the batch reports a flag, re-run the
 * single-cell entry point to attribute the flag to its cells (the results are bit-identical). */
static void classify_chunk(const float *x, float *logits, int *flags, size_t n)
{
    size_t c;
    int any = MODEL_FN(_f32_batch)(x, logits, n);
    for (c = 0; c < n; ++c) {
        flags[c] = any ? MODEL_FN(_f32)(x + c * (size_t)N_IN, logits + c * (size_t)N_OUT) : 0;
    }
}

/* ------------------------------------------------------------------ output stage */
struct tally {
    unsigned long cells, traversable, nonfinite, flagged;
};

static void print_cells(const float *logits, const int *flags, size_t n, unsigned long first, struct tally *t)
{
    size_t c;
    for (c = 0; c < n; ++c) {
        const float *l = logits + c * (size_t)N_OUT;
        float p = 1.0f / (1.0f + expf(l[0] - l[1]));
        int trav = (flags[c] & FLAG_NONFINITE) ? 0 : (l[1] > l[0]);
        printf("%lu %.6f %d 0x%x\n", first + (unsigned long)c, (double)p, trav, (unsigned)flags[c]);
        t->traversable += (unsigned long)trav;
        t->nonfinite += (flags[c] & FLAG_NONFINITE) ? 1ul : 0ul;
        t->flagged += flags[c] ? 1ul : 0ul;
    }
    t->cells += (unsigned long)n;
}

int main(int argc, char **argv)
{
    struct cell_file cf;
    struct tally t = {0, 0, 0, 0};
    float x[CHUNK * N_IN];
    float logits[CHUNK * N_OUT];
    int flags[CHUNK];
    int n;
    if (argc != 2) {
        fprintf(stderr, "usage: %s CELLS.bin   (model: %s)\n", argv[0], MODEL_FN(_info)());
        return 2;
    }
    if (cell_file_open(&cf, argv[1]) != 0) {
        if (cf.fp != NULL) {
            fclose(cf.fp);
        }
        return 2;
    }
    printf("# cell p_traversable traversable flags\n");
    while ((n = cell_file_next(&cf, x, CHUNK)) > 0) {
        classify_chunk(x, logits, flags, (size_t)n);
        print_cells(logits, flags, (size_t)n, (unsigned long)cf.n_read - (unsigned long)n, &t);
    }
    fclose(cf.fp);
    if (n < 0) {
        return 2;
    }
    fprintf(stderr, "classify_cells: %lu cells, %lu traversable, %lu non-finite, %lu flagged\n", t.cells,
            t.traversable, t.nonfinite, t.flagged);
    return 0;
}
