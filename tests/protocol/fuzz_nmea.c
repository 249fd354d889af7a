/* fuzz_nmea.c - the GPS link's NMEA 0183 decoder (covctl/nmea.h) on
 * arbitrary bytes, one decoder carried across the input, with every fix it
 * returns checked against the header's ranges and the fix counts against
 * the fixes returned. */
#include <stdlib.h>

#include "covctl/nmea.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static void check(const nmea_fix_t *f)
{
    if ((f->type != NMEA_GGA && f->type != NMEA_RMC) || f->tod_ms >= 86400000U
        || f->lat_ndeg > 90000000000LL || f->lat_ndeg < -90000000000LL
        || f->lon_ndeg > 180000000000LL || f->lon_ndeg < -180000000000LL || f->quality < 1U
        || f->quality > 9U || (f->sats > 99U && f->sats != NMEA_SATS_NONE)
        || (f->hdop_centi > 99999U && f->hdop_centi != NMEA_HDOP_NONE)) {
        abort();
    }
    if (f->type == NMEA_RMC
        ? (f->day < 1U || f->day > 31U || f->month < 1U || f->month > 12U || f->year > 99U)
        : (f->day != 0U || f->month != 0U)) {
        abort();
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    nmea_decoder_t d;
    uint32_t fixes = 0U;
    size_t i;
    nmea_init(&d);
    for (i = 0; i < size; i++) {
        nmea_fix_t f;
        if (nmea_feed(&d, data[i], &f)) {
            check(&f);
            fixes++;
        }
        if (d.len > NMEA_MAX_SENTENCE) {
            abort();
        }
    }
    if (fixes != d.count[NMEA_FIX_GGA] + d.count[NMEA_FIX_RMC]) {
        abort();
    }
    return 0;
}
