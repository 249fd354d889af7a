/* nmea_driver.c - covctl/nmea.h over stdin: every byte fed in order; one
 * line per fix
 *   fix TYPE TALKER LAT_NDEG LON_NDEG TOD_MS QUALITY SATS HDOP DAY MONTH YEAR
 * (TYPE 1 GGA, 2 RMC) after the byte that completed it, then one line
 * per count kind
 *   count KIND N
 * (tests/firmware/test_nmea.py). */
#include <stdio.h>

#include "covctl/nmea.h"

int main(void)
{
    static nmea_decoder_t d;
    nmea_fix_t f;
    int c;
    unsigned k;
    nmea_init(&d);
    while ((c = getchar()) != EOF) {
        if (nmea_feed(&d, (uint8_t)c, &f)) {
            printf("fix %u %c%c %lld %lld %lu %u %u %lu %u %u %u\n", (unsigned)f.type, f.talker[0],
                   f.talker[1], (long long)f.lat_ndeg, (long long)f.lon_ndeg,
                   (unsigned long)f.tod_ms, (unsigned)f.quality, (unsigned)f.sats,
                   (unsigned long)f.hdop_centi, (unsigned)f.day, (unsigned)f.month,
                   (unsigned)f.year);
        }
    }
    for (k = 0U; k < NMEA_N_COUNTS; k++) {
        printf("count %u %lu\n", k, (unsigned long)d.count[k]);
    }
    return 0;
}
