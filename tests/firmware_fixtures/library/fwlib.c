/* fwlib.c -- HAND-WRITTEN test fixture for the firmware checks (see fwlib.h). */
#include "fwlib.h"
#include <math.h>

int fwlib_moments(const float *x, size_t n, double *mean, double *std)
{
    double s = 0.0, q = 0.0;
    size_t i;
    if (n == 0) {
        *mean = 0.0;
        *std = 0.0;
        return 1;
    }
    for (i = 0; i < n; ++i) {
        s += (double)x[i];
    }
    *mean = s / (double)n;
    for (i = 0; i < n; ++i) {
        double d = (double)x[i] - *mean;
        q += d * d;
    }
    *std = sqrt(q / (double)n);
    return 0;
}

const char *fwlib_info(void)
{
    return "fwlib: hand-written library fixture";
}

#ifdef FWLIB_WITH_SELFTEST
int fwlib_selftest(double *max_rel_err)
{
    static const float x[4] = {1.0f, 2.0f, 3.0f, 4.0f};
    double m, s;
    int rc = fwlib_moments(x, 4, &m, &s);
    double err = fabs(m - 2.5) / 2.5 + fabs(s - 1.118033988749895) / 1.118033988749895;
    if (max_rel_err != NULL) {
        *max_rel_err = err;
    }
    return rc != 0 || err > 1e-15;
}
#endif

#ifdef FWLIB_SELFTEST_MAIN
#include <stdio.h>
int main(void)
{
    double err = 0.0;
    int failures = fwlib_selftest(&err);
    printf("fwlib selftest: %s (max rel err %.3g)\n", failures ? "FAIL" : "PASS", err);
    return failures;
}
#endif
