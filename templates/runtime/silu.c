/* Fixed C of every generated model with spline edges: the SiLU base activation b(x) = x / (1 + e^-x)
 * of pykan's edges, once per precision.  Placeholders: see contract.h.
 */
#include "contract.h"
/* ---- copied into the generated file from here on ---- */
static fp_real tk_silu_fp(fp_real x)
{
    return x / (REAL_ONE + fp_exp(-x));
}
