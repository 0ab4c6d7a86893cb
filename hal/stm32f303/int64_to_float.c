/*
 * 64-bit integer -> float conversions for the STM32F303 image. The compiler calls __aeabi_ul2f and
 * __aeabi_l2f for them (the FPU converts 32-bit integers only); libgcc's versions live in the same
 * object as its software float add and subtract, so one conversion links 540 B of soft-float code
 * that a hard-float image never runs. These take ~100 B: the top 32 significant bits with a sticky
 * bit for everything below, one correctly rounded vcvt.f32.u32, then an exact scaling by 2^k: the
 * same round-to-nearest-even result as libgcc (tests/unit/stm32_int64_to_float_test.cpp checks
 * them against the host compiler's conversions). Compiled everywhere as ibb_u64_to_f32 /
 * ibb_i64_to_f32; in the STM32 image they are also the RTABI helpers, which use the base
 * (core-register) calling convention even in a hard-float image, and take precedence over libgcc.
 */
#include <stdint.h>
#include <string.h>

float ibb_u64_to_f32(uint64_t v);
float ibb_i64_to_f32(int64_t v);

/* 2^k for 1 <= k <= 32, from its bits */
static float pow2f(uint32_t k)
{
    const uint32_t bits = (127u + k) << 23;
    float f;
    memcpy(&f, &bits, sizeof(f));
    return f;
}

float ibb_u64_to_f32(uint64_t v)
{
    const uint32_t hi = (uint32_t)(v >> 32);
    if (hi == 0u) {
        return (float)(uint32_t)v;
    }
    const uint32_t sh = 32u - (uint32_t)__builtin_clz(hi); /* 1 .. 32: v >> sh < 2^32 */
    uint32_t m = (uint32_t)(v >> sh);
    if ((v & ((UINT64_C(1) << sh) - 1u)) != 0u) {
        m |= 1u; /* sticky: bit 0 is below the rounding position (bit 7 of m, whose bit 31 is set) */
    }
    return (float)m * pow2f(sh);
}

float ibb_i64_to_f32(int64_t v)
{
    const uint64_t a = v < 0 ? 0u - (uint64_t)v : (uint64_t)v;
    const float f = ibb_u64_to_f32(a);
    return v < 0 ? -f : f; /* round to nearest even is symmetric */
}

#ifdef IBB_INT64_TO_FLOAT_IS_AEABI
__attribute__((pcs("aapcs"))) float __aeabi_ul2f(uint64_t v);
__attribute__((pcs("aapcs"))) float __aeabi_l2f(int64_t v);

__attribute__((pcs("aapcs"))) float __aeabi_ul2f(uint64_t v)
{
    return ibb_u64_to_f32(v);
}

__attribute__((pcs("aapcs"))) float __aeabi_l2f(int64_t v)
{
    return ibb_i64_to_f32(v);
}
#endif
