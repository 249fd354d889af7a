/*
 * log2 and powers of two in fixed point (covctl/fixed_log.h).
 *
 * log2.  For x >= 1 with k = bitlen(x) - 1, the mantissa x 2^(63 - k) is
 * 1 + t in Q63 (t in [0, 1)).  j = the top six bits of t and
 * u = t - j/64 (exact, u < 2^-6) give
 *   log2 x = k + log2(1 + j/64) + log2(1 + v),  v = u / (1 + j/64),
 * with log2(1 + j/64) tabled in Q40 (rounded: 2^-41 error) and v formed in
 * Q38 as u (rounded to Q38: 2^-39) times the tabled reciprocal
 * 2^38 / (64 + j) (Q32, rounded: relative 2^-33, on v < 2^-6).  On
 * 0 <= v < 2^-6
 *   ln(1 + v) = v (1 - v (1/2 - v (1/3 - v (1/4 - v/5))))
 * truncates below v^6 / 6 < 2^-38.6, and each bracket lies in (0, 1], so the
 * Horner steps are unsigned Q32 products (v in Q38 below 2^32) rounded to
 * nearest; ln(1 + v) in Q38 times 1/ln 2 in Q31 gives log2(1 + v) in Q40.
 * The Q40 sum is rounded once to Q32: the error is that rounding (0.5 LSB)
 * plus below 0.05 LSB from everything before it (mostly v's roundings).
 *
 * 2^y.  e = ceil(y) and f = e - y in [0, 1) (Q32, exact); then
 * 2^-f = exp(-f ln 2) with f ln 2 = round(f LN2 / 2^32) (LN2 = ln 2 in Q32,
 * 0.18 LSB low; the product is below 2^64), by fx_exp_neg_q32: the argument
 * is within 0.68 * 2^-32 of f ln 2, which moves a result in (0.5, 1] by at
 * most 0.17 LSB of Q2.30, on top of fx_exp_neg_q32's 0.65.
 */
#include "covctl/fixed_log.h"

#include "int_util.h"

#define LN2_Q32 ((uint64_t)2977044472U)
#define INV_LN2_Q31 ((uint64_t)3098164009U)
#define ONE_Q32 ((uint64_t)1 << 32)

/* round(2^38 / (64 + j)): the reciprocal of 1 + j/64 in Q32 (j = 0 needs
 * 33 bits). */
static const uint64_t log_inv[64] = {
    4294967296U, 4228890876U, 4164816772U, 4102655328U,
    4042322161U, 3983737782U, 3926827242U, 3871519816U,
    3817748708U, 3765450780U, 3714566310U, 3665038759U,
    3616814565U, 3569842947U, 3524075730U, 3479467177U,
    3435973837U, 3393554407U, 3352169597U, 3311782011U,
    3272356035U, 3233857729U, 3196254732U, 3159516172U,
    3123612579U, 3088515808U, 3054198966U, 3020636340U,
    2987803336U, 2955676419U, 2924233053U, 2893451652U,
    2863311531U, 2833792855U, 2804876601U, 2776544515U,
    2748779069U, 2721563435U, 2694881441U, 2668717543U,
    2643056798U, 2617884828U, 2593187801U, 2568952401U,
    2545165805U, 2521815660U, 2498890063U, 2476377540U,
    2454267026U, 2432547849U, 2411209710U, 2390242669U,
    2369637129U, 2349383820U, 2329473788U, 2309898378U,
    2290649225U, 2271718239U, 2253097598U, 2234779731U,
    2216757314U, 2199023256U, 2181570690U, 2164392968U};

/* round(log2(1 + j/64) 2^40). */
static const uint64_t log_tab[64] = {
    0ULL, 24593670513ULL, 48811850439ULL,
    72665833379ULL, 96166410953ULL, 119323902126ULL,
    142148180405ULL, 164648699121ULL, 186834514936ULL,
    208714309726ULL, 230296410986ULL, 251588810853ULL,
    272599183877ULL, 293334903628ULL, 313803058232ULL,
    334010464915ULL, 353963683636ULL, 373669029871ULL,
    393132586612ULL, 412360215640ULL, 431357568124ULL,
    450130094590ULL, 468683054306ULL, 487021524133ULL,
    505150406860ULL, 523074439069ULL, 540798198572ULL,
    558326111421ULL, 575662458546ULL, 592811382031ULL,
    609776891055ULL, 626562867513ULL, 643173071356ULL,
    659611145637ULL, 675880621313ULL, 691984921795ULL,
    707927367273ULL, 723711178821ULL, 739339482309ULL,
    754815312112ULL, 770141614652ULL, 785321251761ULL,
    800357003888ULL, 815251573160ULL, 830007586292ULL,
    844627597367ULL, 859114090496ULL, 873469482342ULL,
    887696124545ULL, 901796306033ULL, 915772255233ULL,
    929626142182ULL, 943360080554ULL, 956976129588ULL,
    970476295949ULL, 983862535498ULL, 997136754992ULL,
    1010300813719ULL, 1023356525056ULL, 1036305657968ULL,
    1049149938451ULL, 1061891050909ULL, 1074530639480ULL,
    1087070309310ULL};

/* round(a b / 2^s) for a b < 2^64. */
static uint64_t mul_round(uint64_t a, uint64_t b, unsigned s)
{
    return (a * b + ((uint64_t)1 << (s - 1U))) >> s;
}

int64_t fx_log2_u64(uint64_t x, uint32_t *sat)
{
    unsigned k;
    uint64_t t;
    unsigned j;
    uint64_t v;
    uint64_t p;
    uint64_t ln;
    uint64_t frac;

    if (x == 0U) {
        if (sat != 0) {
            (*sat)++;
        }
        return INT64_MIN;
    }
    k = (unsigned)int_bit_length(x) - 1U;
    t = (x << (63U - k)) & ~((uint64_t)1 << 63); /* Q63 fraction below the leading one */
    j = (unsigned)(t >> 57);
    /* u = t - j/64 in Q38, rounded, and kept below 2^32 so that every
     * product below stays below 2^64 (the clamp moves u by 2^-38 at most,
     * once per binade) */
    v = ((t & (((uint64_t)1 << 57) - 1U)) + ((uint64_t)1 << 24)) >> 25;
    v = (v > 0xFFFFFFFFU) ? 0xFFFFFFFFU : v;
    v = mul_round(v, log_inv[j], 32U); /* Q38, < 2^32 */
    /* Horner in Q32: the products v p are below 2^64 (v < 2^32, p <= 2^32) */
    p = ONE_Q32 / 4U - mul_round(v, ONE_Q32 / 5U, 38U);
    p = ONE_Q32 / 3U - mul_round(v, p, 38U);
    p = ONE_Q32 / 2U - mul_round(v, p, 38U);
    p = ONE_Q32 - mul_round(v, p, 38U);
    ln = mul_round(v, p, 32U);                 /* ln(1 + v) in Q38 */
    frac = log_tab[j] + mul_round(ln, INV_LN2_Q31, 29U); /* Q40 */
    return (int64_t)(((uint64_t)k << 32) + ((frac + 128U) >> 8));
}

fx30_t fx_exp2_q32(int64_t y, int32_t *e, uint32_t *sat)
{
    int64_t ec;
    uint64_t f;

    if (e == 0) {
        if (sat != 0) {
            (*sat)++;
        }
        return 0;
    }
    /* ceil(y / 2^32) = -floor(-y / 2^32); y = INT64_MIN has no -y, but its
     * ceiling is exactly -2^31 and f = 0 */
    if (y == INT64_MIN) {
        *e = INT32_MIN;
        return FX30_ONE;
    }
    ec = -((-y) >> 32);
    if (ec > INT32_MAX) { /* y within 2^32 of INT64_MAX: 2^y = 2^(2^31) */
        if (sat != 0) {
            (*sat)++;
        }
        *e = INT32_MAX;
        return FX30_ONE;
    }
    f = (uint64_t)(ec * (int64_t)ONE_Q32 - y); /* in [0, 2^32) */
    *e = (int32_t)ec;
    if (f == 0U) {
        return FX30_ONE;
    }
    return fx_exp_neg_q32((int64_t)mul_round(f, LN2_Q32, 32U), sat);
}

fx30_t fx_exp2_neg_q32(int64_t y, uint32_t *sat)
{
    int32_t e;
    fx30_t m;

    if (y < 0) {
        if (sat != 0) {
            (*sat)++;
        }
        return FX30_ONE;
    }
    if (y >= ((int64_t)32 << 32)) {
        return 0;
    }
    m = fx_exp2_q32(-y, &e, sat); /* e = ceil(-y) in -31 .. 0 */
    if (e > 0 || e < -62) {
        return 0; /* not reached: the guard for the shift */
    }
    return (fx30_t)fx_rshift_round(m, (unsigned)(-e));
}
