/* fwstub.c -- HAND-WRITTEN STAND-IN for a travkan-codegen C artifact (test fixture only).
 * Edge functions: layer 0  p0*z + p1*z*z + p2*tanh(z)  on z = clamp((x - mean) * inv_std, +-clip);
 *                 layer 1  q0*h + q1*sin(h).
 * NaN policy: a non-finite input gives zero logits for that cell and FWSTUB_NONFINITE_INPUT;
 * |z| > clip is clamped and reported as FWSTUB_OUT_OF_GRID. */
#include "fwstub.h"
#include <math.h>
#include <stdint.h>

#define FWSTUB_HID 3

static const double fwstub_mean_d[FWSTUB_N_IN] = {0.25, -1.5, 3.0, 0.0};
static const double fwstub_inv_std_d[FWSTUB_N_IN] = {2.0, 0.5, 0.125, 1.0};
static const double fwstub_p_d[FWSTUB_HID][FWSTUB_N_IN][3] = {
    {{0.5, -0.25, 1.0}, {0.125, 0.0625, -0.75}, {-0.3, 0.1, 0.2}, {0.9, -0.05, 0.4}},
    {{-0.6, 0.2, 0.3}, {0.7, -0.1, 0.05}, {0.2, 0.3, -0.4}, {-0.15, 0.25, 0.6}},
    {{0.05, 0.15, -0.2}, {-0.45, 0.35, 0.1}, {0.8, -0.2, 0.3}, {0.1, 0.1, -0.9}}};
static const double fwstub_b0_d[FWSTUB_HID] = {0.1, -0.2, 0.05};
static const double fwstub_q_d[FWSTUB_N_OUT][FWSTUB_HID][2] = {
    {{0.8, -0.3}, {-0.5, 0.6}, {0.2, 0.1}}, {{-0.7, 0.4}, {0.6, -0.2}, {-0.1, 0.9}}};
static const double fwstub_b1_d[FWSTUB_N_OUT] = {0.3, -0.3};

static const float fwstub_mean_f[FWSTUB_N_IN] = {0.25f, -1.5f, 3.0f, 0.0f};
static const float fwstub_inv_std_f[FWSTUB_N_IN] = {2.0f, 0.5f, 0.125f, 1.0f};
static const float fwstub_p_f[FWSTUB_HID][FWSTUB_N_IN][3] = {
    {{0.5f, -0.25f, 1.0f}, {0.125f, 0.0625f, -0.75f}, {-0.3f, 0.1f, 0.2f}, {0.9f, -0.05f, 0.4f}},
    {{-0.6f, 0.2f, 0.3f}, {0.7f, -0.1f, 0.05f}, {0.2f, 0.3f, -0.4f}, {-0.15f, 0.25f, 0.6f}},
    {{0.05f, 0.15f, -0.2f}, {-0.45f, 0.35f, 0.1f}, {0.8f, -0.2f, 0.3f}, {0.1f, 0.1f, -0.9f}}};
static const float fwstub_b0_f[FWSTUB_HID] = {0.1f, -0.2f, 0.05f};
static const float fwstub_q_f[FWSTUB_N_OUT][FWSTUB_HID][2] = {
    {{0.8f, -0.3f}, {-0.5f, 0.6f}, {0.2f, 0.1f}}, {{-0.7f, 0.4f}, {0.6f, -0.2f}, {-0.1f, 0.9f}}};
static const float fwstub_b1_f[FWSTUB_N_OUT] = {0.3f, -0.3f};

static int fwstub_nonfinite_f(float v)
{
    union { float f; uint32_t u; } b;
    b.f = v;
    return (b.u & 0x7f800000u) == 0x7f800000u;
}

static int fwstub_nonfinite_d(double v)
{
    union { double f; uint64_t u; } b;
    b.f = v;
    return (b.u & 0x7ff0000000000000u) == 0x7ff0000000000000u;
}

static int fwstub_cell_f(const float *x, float *y)
{
    float z[FWSTUB_N_IN];
    float h[FWSTUB_HID];
    int flags = FWSTUB_OK;
    int i, j, k;
    for (i = 0; i < FWSTUB_N_IN; ++i) {
        if (fwstub_nonfinite_f(x[i])) {
            y[0] = 0.0f;
            y[1] = 0.0f;
            return FWSTUB_NONFINITE_INPUT;
        }
        z[i] = (x[i] - fwstub_mean_f[i]) * fwstub_inv_std_f[i];
        if (z[i] > 5.0f) { z[i] = 5.0f; flags |= FWSTUB_OUT_OF_GRID; }
        if (z[i] < -5.0f) { z[i] = -5.0f; flags |= FWSTUB_OUT_OF_GRID; }
    }
    for (j = 0; j < FWSTUB_HID; ++j) {
        float acc = fwstub_b0_f[j];
        for (i = 0; i < FWSTUB_N_IN; ++i) {
            const float *p = fwstub_p_f[j][i];
            acc += p[0] * z[i] + p[1] * z[i] * z[i] + p[2] * tanhf(z[i]);
        }
        h[j] = acc;
    }
    for (k = 0; k < FWSTUB_N_OUT; ++k) {
        float acc = fwstub_b1_f[k];
        for (j = 0; j < FWSTUB_HID; ++j) {
            acc += fwstub_q_f[k][j][0] * h[j] + fwstub_q_f[k][j][1] * sinf(h[j]);
        }
        y[k] = acc;
    }
    return flags;
}

static int fwstub_cell_d(const double *x, double *y)
{
    double z[FWSTUB_N_IN];
    double h[FWSTUB_HID];
    int flags = FWSTUB_OK;
    int i, j, k;
    for (i = 0; i < FWSTUB_N_IN; ++i) {
        if (fwstub_nonfinite_d(x[i])) {
            y[0] = 0.0;
            y[1] = 0.0;
            return FWSTUB_NONFINITE_INPUT;
        }
        z[i] = (x[i] - fwstub_mean_d[i]) * fwstub_inv_std_d[i];
        if (z[i] > 5.0) { z[i] = 5.0; flags |= FWSTUB_OUT_OF_GRID; }
        if (z[i] < -5.0) { z[i] = -5.0; flags |= FWSTUB_OUT_OF_GRID; }
    }
    for (j = 0; j < FWSTUB_HID; ++j) {
        double acc = fwstub_b0_d[j];
        for (i = 0; i < FWSTUB_N_IN; ++i) {
            const double *p = fwstub_p_d[j][i];
            acc += p[0] * z[i] + p[1] * z[i] * z[i] + p[2] * tanh(z[i]);
        }
        h[j] = acc;
    }
    for (k = 0; k < FWSTUB_N_OUT; ++k) {
        double acc = fwstub_b1_d[k];
        for (j = 0; j < FWSTUB_HID; ++j) {
            acc += fwstub_q_d[k][j][0] * h[j] + fwstub_q_d[k][j][1] * sin(h[j]);
        }
        y[k] = acc;
    }
    return flags;
}

int fwstub_f32_batch(const float *FWSTUB_RESTRICT x, float *FWSTUB_RESTRICT logits, size_t n)
{
    int flags = FWSTUB_OK;
    size_t c;
    for (c = 0; c < n; ++c) {
        flags |= fwstub_cell_f(x + c * FWSTUB_N_IN, logits + c * FWSTUB_N_OUT);
    }
    return flags;
}

int fwstub_f32(const float *FWSTUB_RESTRICT x, float *FWSTUB_RESTRICT logits)
{
    return fwstub_f32_batch(x, logits, 1);
}

int fwstub_f64_batch(const double *FWSTUB_RESTRICT x, double *FWSTUB_RESTRICT logits, size_t n)
{
    int flags = FWSTUB_OK;
    size_t c;
    for (c = 0; c < n; ++c) {
        flags |= fwstub_cell_d(x + c * FWSTUB_N_IN, logits + c * FWSTUB_N_OUT);
    }
    return flags;
}

int fwstub_f64(const double *FWSTUB_RESTRICT x, double *FWSTUB_RESTRICT logits)
{
    return fwstub_f64_batch(x, logits, 1);
}

const char *fwstub_info(void)
{
    return "fwstub: hand-written test stand-in; form=lite; n_in=4; n_out=2; "
           "flags: -std=c99 -O2 -ffp-contract=off (never -ffast-math)";
}

#ifdef FWSTUB_WITH_SELFTEST
#define FWSTUB_N_GOLD 3
static const double fwstub_gold_x[FWSTUB_N_GOLD][FWSTUB_N_IN] = {
    {0.25, -1.5, 3.0, 0.0}, {1.0, 2.0, -4.0, 0.5}, {100.0, -100.0, 0.0, -2.0}};
static const double fwstub_gold_y[FWSTUB_N_GOLD][FWSTUB_N_OUT] = {
    {0.34584629345598267, -0.37035151483864598},
    {1.1227503970759449, -1.1147927901931727},
    {2.2731052899904132, -1.0501816445974008}
};

int fwstub_selftest(double *max_abs_err)
{
    double worst = 0.0;
    int failures = 0;
    int c, k;
    for (c = 0; c < FWSTUB_N_GOLD; ++c) {
        double yd[FWSTUB_N_OUT];
        float xf[FWSTUB_N_IN];
        float yf[FWSTUB_N_OUT];
        for (k = 0; k < FWSTUB_N_IN; ++k) {
            xf[k] = (float)fwstub_gold_x[c][k];
        }
        (void)fwstub_f64(fwstub_gold_x[c], yd);
        (void)fwstub_f32(xf, yf);
        for (k = 0; k < FWSTUB_N_OUT; ++k) {
            double ref = fwstub_gold_y[c][k];
            double e64 = fabs(yd[k] - ref);
            double e32 = fabs((double)yf[k] - ref);
            if (e64 > 1e-12 * (1.0 + fabs(ref))) { ++failures; }
            if (e32 > 1e-5 * (1.0 + fabs(ref))) { ++failures; }
            if (e32 > worst) { worst = e32; }
        }
    }
    {
        float bad[FWSTUB_N_IN] = {0.0f, 0.0f, 0.0f, 0.0f};
        float yb[FWSTUB_N_OUT];
        bad[2] = (float)HUGE_VAL;
        if (fwstub_f32(bad, yb) != FWSTUB_NONFINITE_INPUT || yb[0] != 0.0f || yb[1] != 0.0f) { ++failures; }
    }
    if (max_abs_err != NULL) { *max_abs_err = worst; }
    return failures;
}
#endif

#ifdef FWSTUB_SELFTEST_MAIN
#include <stdio.h>
#include <string.h>
/* `prog` runs the self-test; `prog --eval` reads FWSTUB_N_IN numbers per cell from stdin and prints
 * the f64 logits and the flags, one cell per line (the generated main's protocol). */
int main(int argc, char **argv)
{
    if (argc > 1 && strcmp(argv[1], "--eval") == 0) {
        double x[FWSTUB_N_IN];
        double y[FWSTUB_N_OUT];
        for (;;) {
            int i, rc;
            for (i = 0; i < FWSTUB_N_IN; ++i) {
                if (scanf("%lf", &x[i]) != 1) {
                    return 0;
                }
            }
            rc = fwstub_f64(x, y);
            printf("%.17g %.17g %d\n", y[0], y[1], rc);
        }
    } else {
        double err = 0.0;
        int failures = fwstub_selftest(&err);
        printf("fwstub selftest: %s (failures=%d, max_abs_err=%.3g)\n", failures ? "FAIL" : "PASS", failures, err);
        return failures ? 1 : 0;
    }
}
#endif
