/*
 * covctl/nmea.h - the herd box's GPS link: an NMEA 0183 decoder of GGA and
 * RMC sentences, one byte at a time, into integer fixes.
 *
 * Framing: a sentence is '$', an address of 5 characters (talker, 2, and
 * sentence type, 3), comma-separated fields, '*' and two hexadecimal digits
 * (either case) that must equal the XOR of every byte between '$' and '*'.
 * The sentence is decoded when its second checksum digit arrives; the CR LF
 * after it (and any CR or LF between sentences) is skipped.  At most
 * NMEA_MAX_SENTENCE bytes from '$' to the last checksum digit: the
 * standard's 82 characters (with CR LF) plus room for positions to 1e-7
 * minute, which the project's logs carry (herd/tracks_write.py).
 *
 * Accepted: talkers GP, GL, GA, GB, GN, BD, GQ, GI; sentence types GGA and
 * RMC.  Decoded fields (fields the decoder does not use are covered by the
 * checksum only):
 *   time      hhmmss with 0 to 3 fractional digits; hh < 24, mm < 60,
 *             ss < 60                      -> tod_ms, exact
 *   latitude  ddmm.m (2 degree digits) / longitude dddmm.m (3), 1 to 9
 *             fractional minute digits, minutes < 60, |lat| <= 90 deg,
 *             |lon| <= 180 deg, hemisphere N/S, E/W
 *                                          -> lat_ndeg, lon_ndeg
 *   GGA       fix quality one digit (0 = no fix); satellites 1 or 2 digits
 *             and HDOP (up to 3 integer and 2 fractional digits), either
 *             may be empty (absent)
 *   RMC       status A (V = no fix); date ddmmyy, 1 <= dd <= 31,
 *             1 <= mm <= 12; the mode indicator, when present, N = no fix
 *
 * Position format: int64 in units of 1e-9 degree (0.11 mm of latitude;
 * north and east positive).  From the sentence's digits, exactly:
 *   ndeg = deg * 10^9 + round(M / 60),
 * M the minutes in units of 1e-9 minute (the digits as an integer, scaled
 * by 10^(9 - fractional digits)), rounded half up, the hemisphere's sign
 * applied afterwards (so half away from zero).  1e-7 degree (int32, the
 * usual GPS integer) is 1.1 cm, coarser than the 1e-7 minute (0.19 mm) the
 * herd identification needs: it differences positions twice.
 *
 * Every sentence that is not returned as a fix is counted once, under one
 * kind (enum nmea_count); nothing else is returned.  A '$' inside a sentence
 * counts the broken one as NMEA_TRUNCATED and starts anew; bytes outside
 * sentences other than CR and LF count as NMEA_STRAY, one per byte.
 *
 * No heap, no floating point, no recursion; the decoder's state and buffer
 * are the caller's (nmea_decoder_t, NMEA_MAX_SENTENCE + ~70 bytes).
 */
#ifndef COVCTL_NMEA_H
#define COVCTL_NMEA_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define NMEA_MAX_SENTENCE 96U   /* bytes from '$' to the last checksum digit */
#define NMEA_MAX_MIN_DIGITS 9U  /* fractional minute digits */
#define NMEA_SATS_NONE 0xFFU    /* satellites absent (RMC, or an empty field) */
#define NMEA_HDOP_NONE 0xFFFFFFFFU

enum nmea_type { NMEA_GGA = 1, NMEA_RMC = 2 };

/* What became of each sentence (and stray byte), nmea_decoder_t.count[]. */
enum nmea_count {
    NMEA_FIX_GGA = 0,       /* returned as a fix */
    NMEA_FIX_RMC,           /* returned as a fix */
    NMEA_BAD_CHECKSUM,      /* checksum digits not hex, or not the XOR */
    NMEA_NO_CHECKSUM,       /* CR or LF before '*' */
    NMEA_OVERLONG,          /* longer than NMEA_MAX_SENTENCE; skipped to the next '$' */
    NMEA_BAD_CHAR,          /* a byte outside 0x20..0x7E inside a sentence */
    NMEA_TRUNCATED,         /* '$' before the sentence ended */
    NMEA_STRAY,             /* a byte outside any sentence (not CR, LF) */
    NMEA_BAD_ADDRESS,       /* address not 5 characters of [A-Z0-9] */
    NMEA_UNKNOWN_TALKER,    /* talker not one of the GNSS talkers above */
    NMEA_OTHER_TYPE,        /* a good sentence of a type other than GGA, RMC */
    NMEA_MISSING_FIELD,     /* a field needed is empty or absent */
    NMEA_GARBLED_FIELD,     /* a field needed is not in its syntax */
    NMEA_OUT_OF_RANGE,      /* a field in its syntax but out of range */
    NMEA_NO_FIX,            /* GGA quality 0, RMC status V or mode N */
    NMEA_N_COUNTS
};

typedef struct {
    int64_t lat_ndeg;      /* 1e-9 degree, north positive */
    int64_t lon_ndeg;      /* 1e-9 degree, east positive */
    uint32_t tod_ms;       /* UTC time of day, ms */
    uint32_t hdop_centi;   /* HDOP x 100 (GGA), NMEA_HDOP_NONE when absent */
    uint8_t type;          /* enum nmea_type */
    uint8_t quality;       /* GGA fix quality 1..9; RMC 1 */
    uint8_t sats;          /* GGA satellites 0..99, NMEA_SATS_NONE when absent */
    uint8_t day;           /* RMC date (GGA: 0) */
    uint8_t month;
    uint8_t year;          /* two digits, as sent */
    char talker[2];
} nmea_fix_t;

typedef struct {
    uint32_t count[NMEA_N_COUNTS];
    uint8_t buf[NMEA_MAX_SENTENCE];
    uint8_t len;           /* bytes in buf (from the address on) */
    uint8_t state;         /* private */
    uint8_t sum;           /* XOR so far */
    uint8_t hex;           /* first checksum digit's value */
} nmea_decoder_t;

/* Empties the decoder and zeroes its counts. */
void nmea_init(nmea_decoder_t *d);

/* Takes one byte; returns 1 when it completed a sentence that is a fix
 * (written to *fix), else 0 (*fix untouched).  d and fix must be non-NULL. */
int nmea_feed(nmea_decoder_t *d, uint8_t byte, nmea_fix_t *fix);

/* Struct sizes for foreign bindings: 0 nmea_decoder_t, 1 nmea_fix_t. */
uint32_t nmea_struct_size(uint32_t which);

#ifdef __cplusplus
}
#endif

#endif /* COVCTL_NMEA_H */
