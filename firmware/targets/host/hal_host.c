/*
 * hal_host.c - the node HAL on a POSIX host, for running node programs as
 * processes under the HIL harness.
 *
 *   swarmbot --id N --radio LINK --can LINK [--storage FILE] [--key-file FILE]
 *            [--lockstep] [--armed] [--insecure]
 *
 * LINK is a path (a pty slave or other tty: raw mode; a Unix stream socket:
 * connected) or fd:N for a descriptor the harness passed down.  The CAN bus
 * is a byte stream carrying can_stream.h frames.  --key-file (or the
 * environment variable COVCTL_SIGNING_KEY_FILE) names a file holding the
 * 32-byte MAVLink signing key as 64 hex digits; it must not be readable by
 * group or others.  --storage is the non-volatile storage (a file of
 * HAL_STORAGE_SIZE bytes, created when missing; default: none, i.e. RAM).
 *
 * Writes block for at most 1 s (the harness reads every link), then drop
 * and count.  The node exits when the radio link reaches end of file.
 */
/* Feature-test macros are the application's to define (POSIX), not reserved use. */
#define _DEFAULT_SOURCE /* cfmakeraw */ /* NOLINT(bugprone-reserved-identifier,cert-dcl37-c) */
#define _POSIX_C_SOURCE 200809L /* NOLINT(bugprone-reserved-identifier,cert-dcl37-c) */

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "can_stream.h"
#include "hal.h"

static int radio_fd = -1;
static int can_fd = -1;
static int storage_fd = -1;
static int exiting;
static uint8_t ram_storage[HAL_STORAGE_SIZE];
static can_stream_rx_t can_rx;
static can_frame_t can_q[8];
static size_t can_q_len;
static size_t can_q_off;
static uint8_t can_in[256];
static size_t can_in_len;
static size_t can_in_off;

static void die_usage(const char *why)
{
    (void)fprintf(stderr, "swarmbot: %s\n"
            "usage: swarmbot --id N --radio PATH|fd:N --can PATH|fd:N [--storage FILE]\n"
            "                [--key-file FILE] [--lockstep] [--armed] [--insecure]\n", why);
}

static int open_link(const char *spec)
{
    int fd;
    struct stat st;
    if (strncmp(spec, "fd:", 3) == 0) {
        char *end = NULL;
        long v = strtol(spec + 3, &end, 10);
        if (end == spec + 3 || *end != '\0' || v < 0 || v > 65535) {
            return -1;
        }
        fd = (int)v;
    } else if (stat(spec, &st) == 0 && S_ISSOCK(st.st_mode)) {
        struct sockaddr_un sa;
        fd = socket(AF_UNIX, SOCK_STREAM, 0);
        if (fd < 0 || strlen(spec) >= sizeof sa.sun_path) {
            return -1;
        }
        memset(&sa, 0, sizeof sa);
        sa.sun_family = AF_UNIX;
        memcpy(sa.sun_path, spec, strlen(spec));
        if (connect(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
            close(fd);
            return -1;
        }
    } else {
        fd = open(spec, O_RDWR | O_NOCTTY);
        if (fd < 0) {
            return -1;
        }
    }
    if (isatty(fd)) {
        struct termios t;
        if (tcgetattr(fd, &t) == 0) {
            cfmakeraw(&t);
            (void)tcsetattr(fd, TCSANOW, &t);
        }
    }
    (void)fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
    return fd;
}

static int hexval(int c)
{
    if (c >= '0' && c <= '9') {
        return c - '0';
    }
    if (c >= 'a' && c <= 'f') {
        return c - 'a' + 10;
    }
    if (c >= 'A' && c <= 'F') {
        return c - 'A' + 10;
    }
    return -1;
}

static int load_key(const char *path, uint8_t key[HAL_KEY_LEN])
{
    char text[200];
    struct stat st;
    size_t n;
    size_t i;
    unsigned got = 0;
    int hi = -1;
    FILE *fp = fopen(path, "r");
    if (fp == NULL) {
        (void)fprintf(stderr, "swarmbot: cannot open key file %s: %s\n", path, strerror(errno));
        return -1;
    }
    if (fstat(fileno(fp), &st) != 0 || (st.st_mode & 077) != 0) {
        (void)fprintf(stderr, "swarmbot: key file %s must not be accessible to group or others "
                        "(chmod 600)\n", path);
        (void)fclose(fp);
        return -1;
    }
    n = fread(text, 1, sizeof text - 1U, fp);
    (void)fclose(fp);
    for (i = 0; i < n; i++) {
        int v = hexval((unsigned char)text[i]);
        if (v < 0) {
            if (text[i] == ' ' || text[i] == '\n' || text[i] == '\r' || text[i] == '\t') {
                continue;
            }
            got = 0;
            break;
        }
        if (hi < 0) {
            hi = v;
        } else {
            if (got >= HAL_KEY_LEN) {
                got = 0;
                break;
            }
            key[got++] = (uint8_t)((hi << 4) | v);
            hi = -1;
        }
    }
    if (got != HAL_KEY_LEN || hi >= 0) {
        (void)fprintf(stderr, "swarmbot: key file %s must hold exactly 64 hex digits\n", path);
        return -1;
    }
    return 0;
}

static int open_storage(const char *path)
{
    struct stat st;
    int fd = open(path, O_RDWR | O_CREAT, 0600);
    if (fd < 0) {
        return -1;
    }
    if (fstat(fd, &st) == 0 && st.st_size < (off_t)HAL_STORAGE_SIZE) {
        static const uint8_t blank[HAL_STORAGE_SIZE];
        if (pwrite(fd, blank, HAL_STORAGE_SIZE, 0) != (ssize_t)HAL_STORAGE_SIZE) {
            close(fd);
            return -1;
        }
    }
    return fd;
}

int hal_init(int argc, char **argv, hal_boot_t *boot)
{
    const char *radio = NULL;
    const char *can = NULL;
    const char *storage = NULL;
    const char *key_file = getenv("COVCTL_SIGNING_KEY_FILE");
    long id = -1;
    int i;
    memset(boot, 0, sizeof *boot);
    for (i = 1; i < argc; i++) {
        const char *a = argv[i];
        const char *v = (i + 1 < argc) ? argv[i + 1] : NULL;
        if (strcmp(a, "--lockstep") == 0) {
            boot->lockstep = 1;
        } else if (strcmp(a, "--armed") == 0) {
            boot->armed = 1;
        } else if (strcmp(a, "--insecure") == 0) {
            boot->insecure = 1;
        } else if (v != NULL && strcmp(a, "--id") == 0) {
            id = strtol(v, NULL, 10);
            i++;
        } else if (v != NULL && strcmp(a, "--radio") == 0) {
            radio = v;
            i++;
        } else if (v != NULL && strcmp(a, "--can") == 0) {
            can = v;
            i++;
        } else if (v != NULL && strcmp(a, "--storage") == 0) {
            storage = v;
            i++;
        } else if (v != NULL && strcmp(a, "--key-file") == 0) {
            key_file = v;
            i++;
        } else {
            die_usage("unknown or incomplete option");
            return -1;
        }
    }
    if (id < 1 || id > 250 || radio == NULL || can == NULL) {
        die_usage("--id (1..250), --radio and --can are required");
        return -1;
    }
    boot->sysid = (uint8_t)id;
    radio_fd = open_link(radio);
    can_fd = open_link(can);
    if (radio_fd < 0 || can_fd < 0) {
        (void)fprintf(stderr, "swarmbot: cannot open %s: %s\n", radio_fd < 0 ? radio : can,
                strerror(errno));
        return -1;
    }
    if (storage != NULL) {
        storage_fd = open_storage(storage);
        if (storage_fd < 0) {
            (void)fprintf(stderr, "swarmbot: cannot open storage %s: %s\n", storage,
                          strerror(errno));
            return -1;
        }
    }
    if (key_file != NULL && key_file[0] != '\0') {
        if (load_key(key_file, boot->key) != 0) {
            return -1;
        }
        boot->have_key = 1;
    }
    can_stream_init(&can_rx);
    return 0;
}

size_t hal_serial_read(unsigned link, uint8_t *buf, size_t cap)
{
    ssize_t n;
    if (link != HAL_LINK_RADIO) {
        return 0;
    }
    n = read(radio_fd, buf, cap);
    if (n == 0 || (n < 0 && errno == EIO)) {
        exiting = 1; /* peer closed */
        return 0;
    }
    return n > 0 ? (size_t)n : 0U;
}

static size_t write_all(int fd, const uint8_t *buf, size_t len)
{
    size_t done = 0;
    struct timespec t0;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    while (done < len) {
        ssize_t n = write(fd, buf + done, len - done);
        if (n > 0) {
            done += (size_t)n;
            continue;
        }
        if (n < 0 && errno != EAGAIN && errno != EWOULDBLOCK && errno != EINTR) {
            if (errno == EIO || errno == EPIPE) {
                exiting = 1;
            }
            break;
        }
        {
            struct pollfd p;
            struct timespec t1;
            p.fd = fd;
            p.events = POLLOUT;
            p.revents = 0;
            (void)poll(&p, 1, 100);
            clock_gettime(CLOCK_MONOTONIC, &t1);
            if (t1.tv_sec - t0.tv_sec >= 2) {
                break;
            }
        }
    }
    return done;
}

size_t hal_serial_write(unsigned link, const uint8_t *buf, size_t len)
{
    if (link != HAL_LINK_RADIO) {
        return 0;
    }
    return write_all(radio_fd, buf, len);
}

int hal_can_recv(can_frame_t *f)
{
    for (;;) {
        if (can_q_off < can_q_len) {
            *f = can_q[can_q_off++];
            return 1;
        }
        can_q_off = 0;
        can_q_len = 0;
        if (can_in_off == can_in_len) {
            ssize_t n = read(can_fd, can_in, sizeof can_in);
            if (n <= 0) {
                return 0;
            }
            can_in_len = (size_t)n;
            can_in_off = 0;
        }
        {
            size_t used = 0;
            can_q_len = can_stream_feed(&can_rx, &can_in[can_in_off], can_in_len - can_in_off,
                                        can_q, sizeof can_q / sizeof can_q[0], &used);
            can_in_off += used;
        }
    }
}

int hal_can_send(const can_frame_t *f)
{
    uint8_t buf[CAN_STREAM_MAX];
    size_t n = can_stream_encode(f, buf);
    if (n == 0U) {
        return -1;
    }
    return write_all(can_fd, buf, n) == n ? 0 : -1;
}

uint32_t hal_can_errors(void)
{
    return can_rx.errors;
}

uint64_t hal_clock_us(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (uint64_t)t.tv_sec * 1000000U + (uint64_t)t.tv_nsec / 1000U;
}

int hal_storage_read(uint32_t off, void *buf, uint32_t len)
{
    if (off > HAL_STORAGE_SIZE || len > HAL_STORAGE_SIZE - off) {
        return -1;
    }
    if (storage_fd < 0) {
        memcpy(buf, &ram_storage[off], len);
        return 0;
    }
    return pread(storage_fd, buf, len, (off_t)off) == (ssize_t)len ? 0 : -1;
}

int hal_storage_write(uint32_t off, const void *buf, uint32_t len)
{
    if (off > HAL_STORAGE_SIZE || len > HAL_STORAGE_SIZE - off) {
        return -1;
    }
    if (storage_fd < 0) {
        memcpy(&ram_storage[off], buf, len);
        return 0;
    }
    if (pwrite(storage_fd, buf, len, (off_t)off) != (ssize_t)len) {
        return -1;
    }
    return fdatasync(storage_fd) == 0 ? 0 : -1;
}

void hal_idle(uint32_t max_us)
{
    struct pollfd p[2];
    p[0].fd = radio_fd;
    p[0].events = POLLIN;
    p[0].revents = 0;
    p[1].fd = can_fd;
    p[1].events = POLLIN;
    p[1].revents = 0;
    if (can_in_off < can_in_len || can_q_off < can_q_len) {
        return;
    }
    (void)poll(p, 2, (int)((max_us + 999U) / 1000U));
    if ((p[0].revents & (POLLHUP | POLLERR)) != 0 && (p[0].revents & POLLIN) == 0) {
        exiting = 1;
    }
}

int hal_should_exit(void)
{
    return exiting;
}
