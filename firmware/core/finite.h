/* Portable finiteness test without libm: x - x is 0 for every finite x and NaN for NaN and
 * +/-inf. IEEE arithmetic forbids folding x - x to 0, so this holds unless the build uses
 * -ffast-math / -ffinite-math-only (the firmware never does). */
#ifndef FLEXARM_FINITE_H
#define FLEXARM_FINITE_H

static inline int fa_isfinite(float x)
{
    return (x - x) == 0.0f;
}

#endif
