/* NMEA 0183 GGA / RMC decoder (covctl/nmea.h). */
#include "covctl/nmea.h"

#include <string.h>

enum { ST_IDLE = 0, ST_BODY, ST_SUM1, ST_SUM2, ST_SKIP };

#define MAX_FIELDS 16U
#define NDEG_PER_DEG 1000000000LL

typedef struct {
    const uint8_t *p[MAX_FIELDS];
    uint8_t n[MAX_FIELDS];
    unsigned count;
} fields_t;

static void bump(nmea_decoder_t *d, enum nmea_count k)
{
    if (d->count[k] < UINT32_MAX) {
        d->count[k]++;
    }
}

void nmea_init(nmea_decoder_t *d)
{
    memset(d, 0, sizeof *d);
    d->state = ST_IDLE;
}

uint32_t nmea_struct_size(uint32_t which)
{
    switch (which) {
    case 0U:
        return (uint32_t)sizeof(nmea_decoder_t);
    case 1U:
        return (uint32_t)sizeof(nmea_fix_t);
    default:
        return 0U;
    }
}

static int hex_value(uint8_t b)
{
    if (b >= '0' && b <= '9') {
        return b - '0';
    }
    if (b >= 'A' && b <= 'F') {
        return b - 'A' + 10;
    }
    if (b >= 'a' && b <= 'f') {
        return b - 'a' + 10;
    }
    return -1;
}

static int is_digit(uint8_t b)
{
    return b >= '0' && b <= '9';
}

/* n digits at p (all must be digits) into *v; 0 when one is not. */
static int digits(const uint8_t *p, unsigned n, uint32_t *v)
{
    uint32_t x = 0U;
    unsigned i;
    for (i = 0U; i < n; i++) {
        if (!is_digit(p[i])) {
            return 0;
        }
        x = x * 10U + (uint32_t)(p[i] - '0');
    }
    *v = x;
    return 1;
}

static const uint32_t POW10[10] = {1U, 10U, 100U, 1000U, 10000U, 100000U, 1000000U,
                                   10000000U, 100000000U, 1000000000U};

/* hhmmss[.s{1,3}] -> ms of the day. */
static enum nmea_count parse_time(const uint8_t *p, unsigned n, uint32_t *tod)
{
    uint32_t hh, mm, ss, frac = 0U;
    unsigned nf = 0U;
    if (n == 0U) {
        return NMEA_MISSING_FIELD;
    }
    if (n < 6U || !digits(p, 2U, &hh) || !digits(p + 2, 2U, &mm) || !digits(p + 4, 2U, &ss)) {
        return NMEA_GARBLED_FIELD;
    }
    if (n > 6U) {
        nf = n - 7U;
        if (p[6] != '.' || nf < 1U || nf > 3U || !digits(p + 7, nf, &frac)) {
            return NMEA_GARBLED_FIELD;
        }
    }
    if (hh > 23U || mm > 59U || ss > 59U) {
        return NMEA_OUT_OF_RANGE;
    }
    *tod = ((hh * 60U + mm) * 60U + ss) * 1000U + frac * POW10[3U - nf];
    return NMEA_N_COUNTS;
}

/* (d)ddmm.m{1,9} with degdig degree digits -> 1e-9 degree, >= 0. */
static enum nmea_count parse_angle(const uint8_t *p, unsigned n, unsigned degdig, uint32_t maxdeg,
                                   int64_t *ndeg)
{
    uint32_t deg, mm, frac;
    unsigned nf;
    int64_t m9;
    int64_t v;
    if (n == 0U) {
        return NMEA_MISSING_FIELD;
    }
    if (n < degdig + 4U || !digits(p, degdig, &deg) || !digits(p + degdig, 2U, &mm)
        || p[degdig + 2U] != '.') {
        return NMEA_GARBLED_FIELD;
    }
    nf = n - degdig - 3U;
    if (nf > NMEA_MAX_MIN_DIGITS || !digits(p + degdig + 3U, nf, &frac)) {
        return NMEA_GARBLED_FIELD;
    }
    if (mm > 59U || deg > maxdeg) {
        return NMEA_OUT_OF_RANGE;
    }
    /* minutes in 1e-9 minute, then / 60 rounded half up */
    m9 = (int64_t)mm * NDEG_PER_DEG + (int64_t)frac * (int64_t)POW10[NMEA_MAX_MIN_DIGITS - nf];
    v = (int64_t)deg * NDEG_PER_DEG + (m9 + 30) / 60;
    if (v > (int64_t)maxdeg * NDEG_PER_DEG) {
        return NMEA_OUT_OF_RANGE;
    }
    *ndeg = v;
    return NMEA_N_COUNTS;
}

/* One of two letters: +1 for pos, -1 for neg. */
static enum nmea_count parse_hemi(const uint8_t *p, unsigned n, uint8_t pos, uint8_t neg, int *sign)
{
    if (n == 0U) {
        return NMEA_MISSING_FIELD;
    }
    if (n != 1U || (p[0] != pos && p[0] != neg)) {
        return NMEA_GARBLED_FIELD;
    }
    *sign = (p[0] == pos) ? 1 : -1;
    return NMEA_N_COUNTS;
}

static enum nmea_count parse_sats(const uint8_t *p, unsigned n, uint8_t *sats)
{
    uint32_t v;
    if (n == 0U) {
        *sats = NMEA_SATS_NONE;
        return NMEA_N_COUNTS;
    }
    if (n > 2U || !digits(p, n, &v)) {
        return NMEA_GARBLED_FIELD;
    }
    *sats = (uint8_t)v;
    return NMEA_N_COUNTS;
}

/* i{1,3}[.f{1,2}] -> x 100. */
static enum nmea_count parse_hdop(const uint8_t *p, unsigned n, uint32_t *centi)
{
    unsigned ni = 0U;
    unsigned nf = 0U;
    uint32_t iv, fv = 0U;
    if (n == 0U) {
        *centi = NMEA_HDOP_NONE;
        return NMEA_N_COUNTS;
    }
    while (ni < n && p[ni] != '.') {
        ni++;
    }
    if (ni < n) {
        nf = n - ni - 1U;
        if (nf < 1U || nf > 2U || !digits(p + ni + 1U, nf, &fv)) {
            return NMEA_GARBLED_FIELD;
        }
    }
    if (ni < 1U || ni > 3U || !digits(p, ni, &iv)) {
        return NMEA_GARBLED_FIELD;
    }
    *centi = iv * 100U + fv * POW10[2U - nf];
    return NMEA_N_COUNTS;
}

static enum nmea_count parse_date(const uint8_t *p, unsigned n, nmea_fix_t *f)
{
    uint32_t dd, mm, yy;
    if (n == 0U) {
        return NMEA_MISSING_FIELD;
    }
    if (n != 6U || !digits(p, 2U, &dd) || !digits(p + 2, 2U, &mm) || !digits(p + 4, 2U, &yy)) {
        return NMEA_GARBLED_FIELD;
    }
    if (dd < 1U || dd > 31U || mm < 1U || mm > 12U) {
        return NMEA_OUT_OF_RANGE;
    }
    f->day = (uint8_t)dd;
    f->month = (uint8_t)mm;
    f->year = (uint8_t)yy;
    return NMEA_N_COUNTS;
}

static void split(const nmea_decoder_t *d, fields_t *fl)
{
    unsigned start = 0U;
    unsigned i;
    fl->count = 0U;
    for (i = 0U; i <= d->len; i++) {
        if (i == d->len || d->buf[i] == ',') {
            if (fl->count < MAX_FIELDS) {
                fl->p[fl->count] = &d->buf[start];
                fl->n[fl->count] = (uint8_t)(i - start);
            }
            fl->count++;
            start = i + 1U;
        }
    }
    if (fl->count > MAX_FIELDS) {
        fl->count = MAX_FIELDS; /* fields beyond are not used */
    }
}

static int is_talker(const uint8_t *a)
{
    static const char T[][3] = {"GP", "GL", "GA", "GB", "GN", "BD", "GQ", "GI"};
    unsigned i;
    for (i = 0U; i < sizeof T / sizeof T[0]; i++) {
        if (a[0] == (uint8_t)T[i][0] && a[1] == (uint8_t)T[i][1]) {
            return 1;
        }
    }
    return 0;
}

/* time, lat, N/S, lon, E/W from field k on. */
static enum nmea_count parse_position(const fields_t *fl, unsigned kt, unsigned kp, nmea_fix_t *f)
{
    enum nmea_count r;
    int s_lat = 1;
    int s_lon = 1;
    r = parse_time(fl->p[kt], fl->n[kt], &f->tod_ms);
    if (r == NMEA_N_COUNTS) {
        r = parse_angle(fl->p[kp], fl->n[kp], 2U, 90U, &f->lat_ndeg);
    }
    if (r == NMEA_N_COUNTS) {
        r = parse_hemi(fl->p[kp + 1U], fl->n[kp + 1U], 'N', 'S', &s_lat);
    }
    if (r == NMEA_N_COUNTS) {
        r = parse_angle(fl->p[kp + 2U], fl->n[kp + 2U], 3U, 180U, &f->lon_ndeg);
    }
    if (r == NMEA_N_COUNTS) {
        r = parse_hemi(fl->p[kp + 3U], fl->n[kp + 3U], 'E', 'W', &s_lon);
    }
    f->lat_ndeg *= s_lat;
    f->lon_ndeg *= s_lon;
    return r;
}

static enum nmea_count decode_gga(const fields_t *fl, nmea_fix_t *f)
{
    enum nmea_count r;
    if (fl->count < 7U) {
        return NMEA_MISSING_FIELD;
    }
    if (fl->n[6] == 0U) {
        return NMEA_MISSING_FIELD;
    }
    if (fl->n[6] != 1U || !is_digit(fl->p[6][0])) {
        return NMEA_GARBLED_FIELD;
    }
    f->quality = (uint8_t)(fl->p[6][0] - '0');
    if (f->quality == 0U) {
        return NMEA_NO_FIX;
    }
    r = parse_position(fl, 1U, 2U, f);
    f->sats = NMEA_SATS_NONE;
    f->hdop_centi = NMEA_HDOP_NONE;
    if (r == NMEA_N_COUNTS && fl->count > 7U) {
        r = parse_sats(fl->p[7], fl->n[7], &f->sats);
    }
    if (r == NMEA_N_COUNTS && fl->count > 8U) {
        r = parse_hdop(fl->p[8], fl->n[8], &f->hdop_centi);
    }
    f->type = NMEA_GGA;
    return r;
}

static enum nmea_count decode_rmc(const fields_t *fl, nmea_fix_t *f)
{
    enum nmea_count r;
    if (fl->count < 3U || fl->n[2] == 0U) {
        return NMEA_MISSING_FIELD;
    }
    if (fl->n[2] != 1U || (fl->p[2][0] != 'A' && fl->p[2][0] != 'V')) {
        return NMEA_GARBLED_FIELD;
    }
    if (fl->p[2][0] == 'V') {
        return NMEA_NO_FIX;
    }
    if (fl->count > 12U && fl->n[12] != 0U) {
        uint8_t m = fl->p[12][0];
        if (fl->n[12] != 1U || m < 'A' || m > 'Z') {
            return NMEA_GARBLED_FIELD;
        }
        if (m == 'N') {
            return NMEA_NO_FIX;
        }
    }
    if (fl->count < 10U) {
        return NMEA_MISSING_FIELD;
    }
    r = parse_position(fl, 1U, 3U, f);
    if (r == NMEA_N_COUNTS) {
        r = parse_date(fl->p[9], fl->n[9], f);
    }
    f->quality = 1U;
    f->sats = NMEA_SATS_NONE;
    f->hdop_centi = NMEA_HDOP_NONE;
    f->type = NMEA_RMC;
    return r;
}

/* A sentence whose checksum matched: 1 and *fix when it is a fix. */
static int decode(nmea_decoder_t *d, nmea_fix_t *fix)
{
    fields_t fl;
    nmea_fix_t f;
    enum nmea_count r;
    unsigned i;
    const uint8_t *a;
    split(d, &fl);
    a = fl.p[0];
    if (fl.n[0] != 5U) {
        bump(d, NMEA_BAD_ADDRESS);
        return 0;
    }
    for (i = 0U; i < 5U; i++) {
        if (!((a[i] >= 'A' && a[i] <= 'Z') || is_digit(a[i]))) {
            bump(d, NMEA_BAD_ADDRESS);
            return 0;
        }
    }
    if (!is_talker(a)) {
        bump(d, NMEA_UNKNOWN_TALKER);
        return 0;
    }
    memset(&f, 0, sizeof f);
    if (a[2] == 'G' && a[3] == 'G' && a[4] == 'A') {
        r = decode_gga(&fl, &f);
    } else if (a[2] == 'R' && a[3] == 'M' && a[4] == 'C') {
        r = decode_rmc(&fl, &f);
    } else {
        r = NMEA_OTHER_TYPE;
    }
    if (r != NMEA_N_COUNTS) {
        bump(d, r);
        return 0;
    }
    f.talker[0] = (char)a[0];
    f.talker[1] = (char)a[1];
    bump(d, (f.type == NMEA_GGA) ? NMEA_FIX_GGA : NMEA_FIX_RMC);
    *fix = f;
    return 1;
}

int nmea_feed(nmea_decoder_t *d, uint8_t b, nmea_fix_t *fix)
{
    int v;
    if (b == '$') {
        if (d->state == ST_BODY || d->state == ST_SUM1 || d->state == ST_SUM2) {
            bump(d, NMEA_TRUNCATED);
        }
        d->state = ST_BODY;
        d->len = 0U;
        d->sum = 0U;
        return 0;
    }
    switch (d->state) {
    case ST_BODY:
        if (b == '*') {
            d->state = ST_SUM1;
        } else if (b == '\r' || b == '\n') {
            bump(d, NMEA_NO_CHECKSUM);
            d->state = ST_IDLE;
        } else if (b < 0x20U || b > 0x7EU) {
            bump(d, NMEA_BAD_CHAR);
            d->state = ST_SKIP;
        } else if (d->len + 4U >= NMEA_MAX_SENTENCE) {
            /* '$', this byte and '*HH' would not fit */
            bump(d, NMEA_OVERLONG);
            d->state = ST_SKIP;
        } else {
            d->buf[d->len++] = b;
            d->sum ^= b;
        }
        return 0;
    case ST_SUM1:
    case ST_SUM2:
        v = hex_value(b);
        if (v < 0) {
            bump(d, NMEA_BAD_CHECKSUM);
            d->state = (b == '\r' || b == '\n') ? ST_IDLE : ST_SKIP;
            return 0;
        }
        if (d->state == ST_SUM1) {
            d->hex = (uint8_t)v;
            d->state = ST_SUM2;
            return 0;
        }
        d->state = ST_IDLE;
        if ((uint8_t)((d->hex << 4) | v) != d->sum) {
            bump(d, NMEA_BAD_CHECKSUM);
            return 0;
        }
        return decode(d, fix);
    case ST_SKIP:
        if (b == '\r' || b == '\n') {
            d->state = ST_IDLE;
        }
        return 0;
    default:
        if (b != '\r' && b != '\n') {
            bump(d, NMEA_STRAY);
        }
        return 0;
    }
}
