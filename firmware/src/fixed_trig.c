/*
 * Fixed-point sin/cos, tan, atan2 and angle conversions (covctl/fixed_trig.h).
 *
 * sin/cos.  The binary angle a = q 2^30 + f (quadrant q, f in Q30 of a
 * quarter turn) is reduced exactly to the first octant: f' = f or 2^30 - f
 * with f' <= 2^29, r = f' pi/2 in Q32 (r <= pi/4).  On [0, pi/4]
 *   sin r = r (1 - r^2/6 (1 - r^2/20 (1 - r^2/42 (1 - r^2/72 (1 - r^2/110)))))
 *   cos r = 1 - r^2/2 (1 - r^2/12 (1 - r^2/30 (1 - r^2/56 (1 - r^2/90 (1 - r^2/132)))))
 * (truncation below 7e-12 and 4e-13).  Every bracket lies in (0, 1], so
 * the Horner steps are unsigned Q32 products rounded to nearest; 1/k is a
 * normalised reciprocal R_k = round(2^(32+e) / k) in [2^31, 2^32).
 * Error budget in LSB of Q2.30: the rounded r (2^-33) 0.125, the Horner
 * rounding (about one Q32 LSB, reaching the result scaled by r <= 0.79 or
 * directly for cos) <= 0.25, truncation 0.01, final rounding 0.5.
 *
 * tan.  x in Q16.16 is exact in Q62.  For |x| <= pi/4: sin/cos in Q32 and
 * one division.  Above: r = pi/2 - |x| in Q62 (pi/2 rounded to 2^-63), then
 * tan x = cot r = (r cot r) / r, where r cot r = cos r / (sin r / r) comes
 * from the same two polynomials (it lies in [0.78, 1]) and 1/r is taken
 * after normalising r to 32 significant bits, so the relative error does
 * not grow as r -> 0 (smallest r: 1.07e-5).
 *
 * atan2.  With t = min(|x|, |y|) / max(...) in Q32 (correctly rounded by
 * long division, for any int64 inputs),
 * atan t = atan c_j + atan u, u = (t - c_j) / (1 + t c_j), where j picks
 * the segment [tan(j pi/32), tan((j+1) pi/32)) containing t and c_j is
 * tan((2j+1) pi/64) rounded to Q32 (the identity is exact for any c_j; the
 * angle atan(c_j) of the rounded c_j, tabulated in 2^-40 turn, stands in
 * for (2j+1) pi/64).  |u| <= tan(pi/64) = 0.049, so
 * atan u = u (1 - u^2/3 + u^4/5 - u^6/7) is exact to 2e-13.  The octant
 * and the signs are restored exactly in binary-angle arithmetic.
 */
#include "covctl/fixed_trig.h"

#include "int_util.h"

#define ONE_Q32 ((uint64_t)1 << 32)
#define HALF_PI_Q32 ((uint64_t)6746518852ULL)           /* pi/2 2^32 */
#define HALF_PI_Q62 ((int64_t)7244019458077122842LL)    /* pi/2 2^62 */
#define QUARTER_PI_Q62 ((int64_t)3622009729038561421LL) /* pi/4 2^62 */
#define RAD2TURN_Q48 ((uint64_t)44798133900177ULL)       /* 2^48 / (2 pi) */
#define TWO_PI_Q28 ((int64_t)1686629713LL)              /* 2 pi 2^28 */
#define INV_2PI_Q36 ((int64_t)10937044409LL)            /* 2^36 / (2 pi) */

/* ---------------------------------------------------------------- helpers */

/* round(a * b / 2^32) for a * b + 2^31 < 2^64. */
static uint64_t mul_q32(uint64_t a, uint64_t b)
{
    return (a * b + ((uint64_t)1 << 31)) >> 32;
}

/* round(x / k) for x < 2^32, using R = round(2^(32+e) / k). */
static uint64_t div_k(uint64_t x, uint64_t r, unsigned e)
{
    unsigned s = 32U + e;
    return (x * r + ((uint64_t)1 << (s - 1U))) >> s;
}

/* sin(r) / r and cos(r) in Q32 for r in [0, pi/4] given as r^2 in Q32. */
static uint64_t sinc_q32(uint64_t r2)
{
    uint64_t p = ONE_Q32 - div_k(r2, 2498890063U, 6U);    /* 1/110 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 3817748708U, 6U); /* 1/72 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 3272356035U, 5U); /* 1/42 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 3435973837U, 4U); /* 1/20 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 2863311531U, 2U); /* 1/6 */
    return p;
}

static uint64_t cos_q32(uint64_t r2)
{
    uint64_t p = ONE_Q32 - div_k(r2, 4164816772U, 7U);    /* 1/132 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 3054198966U, 6U); /* 1/90 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 2454267026U, 5U); /* 1/56 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 2290649225U, 4U); /* 1/30 */
    p = ONE_Q32 - div_k(mul_q32(r2, p), 2863311531U, 3U); /* 1/12 */
    p = ONE_Q32 - ((mul_q32(r2, p) + 1U) >> 1);           /* 1/2 */
    return p;
}

/* ---------------------------------------------------------------- angles */

fx_angle_t fx_angle_from_rad(fx_t x)
{
    /* x 2^16 / (2 pi) = x RAD2TURN_Q48 / 2^32; only the product modulo
     * 2^64 is needed (the turn modulo 2^32), so the unsigned product's
     * wrap-around is the reduction itself. */
    uint64_t p = (uint64_t)(int64_t)x * RAD2TURN_Q48;
    return (fx_angle_t)((p + ((uint64_t)1 << 31)) >> 32);
}

fx_t fx_angle_to_rad(fx_angle_t a)
{
    int64_t s = (a >= FX_ANGLE_HALF) ? (int64_t)a - ((int64_t)1 << 32) : (int64_t)a;
    /* s 2 pi / 2^32 rad = s TWO_PI_Q28 / 2^60 rad, to Q16: shift by 44 */
    return (fx_t)fx_rshift_round(s * TWO_PI_Q28, 44U);
}

/* ---------------------------------------------------------------- sin/cos */

void fx_sincos(fx_angle_t a, fx30_t *s, fx30_t *c)
{
    unsigned quadrant = (unsigned)(a >> 30);
    uint64_t f = (uint64_t)(a & 0x3FFFFFFFU);
    int swap = 0;
    uint64_t r;
    uint64_t r2;
    fx30_t sv;
    fx30_t cv;
    fx30_t so;
    fx30_t co;

    if (f > ((uint64_t)1 << 29)) {
        f = ((uint64_t)1 << 30) - f;
        swap = 1;
    }
    r = (f * HALF_PI_Q32 + ((uint64_t)1 << 29)) >> 30; /* Q32, <= pi/4 */
    r2 = mul_q32(r, r);
    /* r * sinc in Q64 (< 0.79 2^64), rounded to Q30 */
    sv = (fx30_t)((r * sinc_q32(r2) + ((uint64_t)1 << 33)) >> 34);
    cv = (fx30_t)((cos_q32(r2) + 2U) >> 2);
    if (swap) {
        fx30_t t = sv;
        sv = cv;
        cv = t;
    }
    switch (quadrant) {
    case 0U:
        so = sv;
        co = cv;
        break;
    case 1U:
        so = cv;
        co = -sv;
        break;
    case 2U:
        so = -sv;
        co = -cv;
        break;
    default:
        so = -cv;
        co = sv;
        break;
    }
    if (s != 0) {
        *s = so;
    }
    if (c != 0) {
        *c = co;
    }
}

fx30_t fx_sin(fx_angle_t a)
{
    fx30_t s;
    fx_sincos(a, &s, 0);
    return s;
}

fx30_t fx_cos(fx_angle_t a)
{
    fx30_t c;
    fx_sincos(a, 0, &c);
    return c;
}

/* ---------------------------------------------------------------- tan */

/* tan of r in [0, pi/4] given in Q62, result Q32 (<= 2^32). */
static int64_t tan_low(int64_t r_q62)
{
    uint64_t r = ((uint64_t)r_q62 + ((uint64_t)1 << 29)) >> 30;
    uint64_t r2 = mul_q32(r, r);
    uint64_t sn = (r * sinc_q32(r2) + ((uint64_t)1 << 31)) >> 32; /* sin, Q32 */
    uint64_t cs = cos_q32(r2);                                    /* >= 0.7 2^32 */
    return (int64_t)(((sn << 32) + cs / 2U) / cs);
}

/* cot of r in (0, pi/4] given in Q62 (r > 2^45), result Q32. */
static int64_t cot_high(int64_t r_q62)
{
    uint64_t r = ((uint64_t)r_q62 + ((uint64_t)1 << 29)) >> 30;
    uint64_t r2 = mul_q32(r, r);
    uint64_t sc = sinc_q32(r2); /* sin r / r, in [0.9, 1] */
    uint64_t cs = cos_q32(r2);
    uint64_t q;
    uint64_t rn;
    unsigned e;

    if (cs >= ONE_Q32) {
        cs = ONE_Q32 - 1U; /* r cot r < 1; keeps cs << 32 in range */
    }
    q = ((cs << 32) + sc / 2U) / sc; /* r cot r in Q32, in [0.78, 1) */
    if (q >= ONE_Q32) {
        q = ONE_Q32 - 1U;
    }
    /* r normalised to [2^61, 2^62) by e left shifts, then to 32 bits */
    e = (unsigned)(62 - int_bit_length((uint64_t)r_q62));
    rn = (((uint64_t)r_q62 << e) + ((uint64_t)1 << 29)) >> 30; /* [2^31, 2^32] */
    if (rn == 0U) {
        return INT64_MAX; /* r == 0: not reachable from fx_tan_q32 */
    }
    /* cot = q / r = q 2^(32+e) / rn (real), so Q32 = ((q << 32) / rn) << e */
    return (int64_t)((((q << 32) + rn / 2U) / rn) << e);
}

int64_t fx_tan_q32(fx_t x, uint32_t *sat)
{
    int neg = (x < 0);
    int64_t ax = neg ? -(int64_t)x : (int64_t)x;
    int64_t rx;
    int64_t t;

    if (ax > (int64_t)FX_HALF_PI_FLOOR) {
        if (sat != 0) {
            (*sat)++;
        }
        return neg ? -INT64_MAX : INT64_MAX;
    }
    rx = ax * ((int64_t)1 << 46); /* Q62, exact */
    if (rx <= QUARTER_PI_Q62) {
        t = tan_low(rx);
    } else {
        t = cot_high(HALF_PI_Q62 - rx);
    }
    return neg ? -t : t;
}

fx_t fx_tan(fx_t x, uint32_t *sat)
{
    int64_t t = fx_tan_q32(x, sat);
    if (t == INT64_MAX || t == -INT64_MAX) {
        return (t > 0) ? FX_MAX : FX_MIN; /* already counted */
    }
    return fx_sat32(fx_rshift_round(t, 16U), sat);
}

/* ---------------------------------------------------------------- atan2 */

/* tan(j pi/32), j = 0..8, and tan((2j+1) pi/64), j = 0..7, in Q32. */
static const uint64_t atan_bound[9] = {
    0U, 423017356U, 854322113U, 1302864085U, 1779033704U,
    2295707848U, 2869805398U, 3524788567U, 4294967296U};
static const uint64_t atan_mid[8] = {
    210998213U, 637098215U, 1075833302U, 1536763871U,
    2031368245U, 2574304328U, 3185364841U, 3892731450U};
/* atan(atan_mid[j] / 2^32) / (2 pi) in units of 2^-40 turn: the exact
 * angle of the rounded table value (within 13 units of (2j+1) 2^33). */
static const int64_t atan_mid_turn40[8] = {
    8589934587LL, 25769803764LL, 42949672956LL, 60129542131LL,
    77309411341LL, 94489280508LL, 111669149688LL, 128849018885LL};

/* atan(t) for t in [0, 1] in Q32, as a binary angle in [0, 2^29]. */
static fx_angle_t atan_unit(uint64_t t)
{
    unsigned j = 0U;
    uint64_t c;
    int64_t num;
    int64_t den;
    int64_t u;
    uint64_t u2;
    uint64_t p;
    int64_t at;
    int64_t turn;

    if (t >= atan_bound[4]) {
        j = 4U;
    }
    if (t >= atan_bound[j + 2U]) {
        j += 2U;
    }
    if (t >= atan_bound[j + 1U]) {
        j += 1U;
    }
    if (j > 7U) {
        j = 7U; /* t == 1 exactly */
    }
    c = atan_mid[j];
    num = (int64_t)t - (int64_t)c;               /* |num| < 0.21 2^32 */
    den = (int64_t)(ONE_Q32 + mul_q32(t, c));    /* in [2^32, 2^33] */
    u = fx_div64(num * ((int64_t)1 << 32), den, 0); /* Q32, |u| < 0.05 2^32 */
    u2 = mul_q32((uint64_t)((u < 0) ? -u : u), (uint64_t)((u < 0) ? -u : u));
    /* p = 1 - u^2/3 + u^4/5 - u^6/7 = 1 - u^2 (1/3 - u^2 (1/5 - u^2/7)) */
    p = 858993459U - div_k(u2, 2454267026U, 2U); /* 1/5 - u^2/7 */
    p = 1431655765U - mul_q32(u2, p);            /* 1/3 - u^2 (...) */
    p = ONE_Q32 - mul_q32(u2, p);
    at = fx_rshift_round(u * (int64_t)p, 32U); /* atan u, Q32 rad */
    /* at 2^36 / (2 pi) is the angle in 2^-68 turn; add in 2^-40 turn */
    turn = atan_mid_turn40[j] + fx_rshift_round(at * INV_2PI_Q36, 28U);
    turn = fx_rshift_round(turn, 8U);
    if (turn < 0) {
        turn = 0; /* t = 0: atan u = -pi/64 up to rounding */
    }
    if (turn > ((int64_t)1 << 29)) {
        turn = (int64_t)1 << 29;
    }
    return (fx_angle_t)turn;
}

/* round(num 2^32 / den) for 0 <= num <= den, den > 0, by binary long
 * division: correctly rounded for every pair of 64-bit magnitudes. */
static uint64_t ratio_q32(uint64_t num, uint64_t den)
{
    uint64_t q = 0U;
    uint64_t r = num;
    unsigned i;
    if (num == den) {
        return ONE_Q32;
    }
    for (i = 0U; i < 32U; i++) {
        uint64_t carry = r >> 63;
        r <<= 1;
        q <<= 1;
        if (carry != 0U || r >= den) {
            r -= den;
            q |= 1U;
        }
    }
    if (r >= den - r) {
        q++; /* remainder at least half: round up */
    }
    return q;
}

fx_angle_t fx_atan2(int64_t y, int64_t x)
{
    uint64_t ux = (x < 0) ? (uint64_t)(-(x + 1)) + 1U : (uint64_t)x;
    uint64_t uy = (y < 0) ? (uint64_t)(-(y + 1)) + 1U : (uint64_t)y;
    int swap = (uy > ux);
    uint64_t num = swap ? ux : uy;
    uint64_t den = swap ? uy : ux;
    uint64_t t;
    fx_angle_t a;

    if (den == 0U) {
        return 0U;
    }
    t = ratio_q32(num, den);
    a = atan_unit(t);
    if (swap) {
        a = FX_ANGLE_QUARTER - a;
    }
    if (x < 0) {
        a = FX_ANGLE_HALF - a;
    }
    if (y < 0) {
        a = (fx_angle_t)(0U - a);
    }
    return a;
}
