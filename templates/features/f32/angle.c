/* Fixed C of every generated feature extractor whose single-precision path needs it: the normal's angle to the vertical.
 * It calls no libm function but sqrtf, so the float32 path gives the same bits on every core (no
 * libm's last-bit differences, no soft-float helper on a Cortex-M4F).  Placeholders: see contract.h.
 *
 * Coefficients: scripts/f32_math_coefficients.py; error: tests/test_cfeatures_f32.py.
 */
#include "../contract.h"
/* ---- copied into the generated file from here on ---- */
/* The angle between the unit normal (nx, ny, nz >= 0) and the vertical, acos(nz), computed as
 * atan2(|n_xy|, nz): acos loses half the digits near nz = 1 (a flat cell), this does not.
 * atan(t) = t P(t^2) on [0, 1], 2e-7 relative. */
static float tk_feat_angle_f32(float nx, float ny, float nz)
{
    const float h = sqrtf(nx * nx + ny * ny);
    const int steep = h > nz;
    const float t = steep ? nz / h : (nz > 0.0f ? h / nz : 0.0f);
    const float s = t * t;
    float p = -0.0047433996f;
    float a;
    p = p * s + 0.024451163f;
    p = p * s - 0.05980212f;
    p = p * s + 0.09939833f;
    p = p * s - 0.14030507f;
    p = p * s + 0.19972138f;
    p = p * s - 0.33332214f;
    p = p * s + 0.99999994f;
    a = t * p;
    return steep ? 1.57079637f - a : a;
}
