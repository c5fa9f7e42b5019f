/*
 * test_fw.c - host unit tests of the portable firmware (build and run:
 * make -C firmware host-test; gcc with -fsanitize=undefined,address).
 *
 * The firmware runs through fwhost.h exactly as the Python virtual robot
 * sees it. Checks:
 *   - CRC-8 check value and the crc lines of protocol/vectors.txt;
 *   - every rx line of protocol/vectors.txt (expected replies written from
 *     PROTOCOL.md, CRCs by polynomial division);
 *   - 100,000 uniformly random bytes and 100,000 bytes of mixed good, corrupt,
 *     truncated and delayed frames, with random gaps in time, against a
 *     reference model of PROTOCOL.md written here independently (a frame
 *     buffer, a table-driven CRC, its own crisp rule and timers);
 *   - resynchronisation after noise, frame timeout, link watchdog timing;
 *   - the rate generator: exact step counts, ramp limit, pulse and DIR timing.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "config.h"
#include "fuzzy_tables.h"
#include "fwhost.h"
#include "protocol.h"

static int failures;
static int checks;

static void check(int ok, const char *fmt, ...)
{
    checks++;
    if (!ok) {
        va_list ap;
        failures++;
        fprintf(stderr, "FAIL: ");
        va_start(ap, fmt);
        vfprintf(stderr, fmt, ap);
        va_end(ap);
        fputc('\n', stderr);
    }
}

/* ---- helpers ------------------------------------------------------------ */

static uint8_t tbl[256];

/* Table-driven CRC-8/SMBUS, table built from the polynomial (a different
 * algorithm from the firmware's bit loop). */
static void crc_table_init(void)
{
    int i;
    int k;
    for (i = 0; i < 256; i++) {
        unsigned v = (unsigned)i;
        for (k = 0; k < 8; k++) {
            v = (v & 0x80u) ? ((v << 1) ^ 0x07u) : (v << 1);
        }
        tbl[i] = (uint8_t)v;
    }
}

static uint8_t crc_ref(const uint8_t *p, size_t n)
{
    uint8_t c = 0;
    size_t i;
    for (i = 0; i < n; i++) {
        c = tbl[c ^ p[i]];
    }
    return c;
}

static uint16_t drain(uint8_t *buf, uint16_t cap)
{
    uint16_t n = 0;
    uint16_t got;
    do {
        got = fwhost_tx_read(buf + n, (uint16_t)(cap - n));
        n = (uint16_t)(n + got);
    } while (got != 0u && n < cap);
    return n;
}

static void send(const uint8_t *p, uint16_t n)
{
    fwhost_rx(p, n);
}

static void send1(uint8_t b)
{
    fwhost_rx(&b, 1u);
}

static void rate_frame(uint8_t *f, uint8_t seq, int8_t l, int8_t r)
{
    f[0] = 0xA5u;
    f[1] = 0x02u;
    f[2] = seq;
    f[3] = (uint8_t)l;
    f[4] = (uint8_t)r;
    f[5] = crc_ref(f + 1, 4);
}

static void meas_frame(uint8_t *f, uint8_t seq, uint8_t flags, int8_t x, uint8_t box)
{
    f[0] = 0xA5u;
    f[1] = 0x01u;
    f[2] = seq;
    f[3] = flags;
    f[4] = (uint8_t)x;
    f[5] = box;
    f[6] = crc_ref(f + 1, 5);
}

/* xorshift32: deterministic pseudo-random stream. */
static uint32_t rng_state = 0x12345678u;
static uint32_t rng(void)
{
    uint32_t x = rng_state;
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    rng_state = x;
    return x;
}

/* ---- CRC ------------------------------------------------------------------ */

/* The firmware's byte step (proto_crc_byte on the accumulator proto_crc),
 * leaving the firmware's own accumulator as it was. */
static uint8_t crc_fw(const uint8_t *p, size_t n)
{
    uint8_t saved = proto_crc;
    uint8_t c;
    size_t i;
    proto_crc = 0u;
    for (i = 0; i < n; i++) {
        proto_crc_byte(p[i]);
    }
    c = proto_crc;
    proto_crc = saved;
    return c;
}

/* One step of the textbook bitwise CRC-8 (8 shift/xor rounds, MSB first). */
static uint8_t crc_bitwise_step(uint8_t crc, uint8_t b)
{
    int i;
    crc ^= b;
    for (i = 0; i < 8; i++) {
        crc = (uint8_t)((crc & 0x80u) != 0u ? (uint8_t)(crc << 1) ^ 0x07u : (uint8_t)(crc << 1));
    }
    return crc;
}

static void test_crc(void)
{
    const uint8_t msg[] = "123456789";
    uint8_t buf[64];
    int i;

    check(crc_fw(msg, 9) == 0xF4u, "CRC-8/SMBUS check value: crc(\"123456789\") = 0x%02X, want 0xF4",
          crc_fw(msg, 9));
    check(crc_ref(msg, 9) == 0xF4u, "reference CRC check value");
    {
        /* The closed-form byte step on every (crc, byte) pair. */
        uint8_t saved = proto_crc;
        unsigned c;
        unsigned b;
        int bad = 0;
        for (c = 0u; c < 256u; c++) {
            for (b = 0u; b < 256u; b++) {
                proto_crc = (uint8_t)c;
                proto_crc_byte((uint8_t)b);
                bad += proto_crc != crc_bitwise_step((uint8_t)c, (uint8_t)b);
            }
        }
        proto_crc = saved;
        check(bad == 0, "proto_crc_byte equals the bitwise step on all 65536 (crc, byte) pairs (%d differ)", bad);
    }
    for (i = 0; i < 2000; i++) {
        size_t n = rng() % sizeof buf;
        size_t k;
        for (k = 0; k < n; k++) {
            buf[k] = (uint8_t)rng();
        }
        check(crc_fw(buf, n) == crc_ref(buf, n), "firmware CRC equals table CRC on random message %d", i);
    }
}

/* ---- vectors.txt ------------------------------------------------------------ */

/* Hex bytes; on the input side the token ".." is the line idling 10 ms
 * (VECTOR_IDLE below, stored as -1). */
#define VECTOR_IDLE (-1)
#define VECTOR_IDLE_TICKS (APP_TICK_HZ / 100u)

static int parse_hex_list(char *s, int *out, int cap, int allow_idle, const char *path, int line)
{
    int n = 0;
    char *tok = strtok(s, " \t\r\n");
    while (tok != NULL) {
        char *end;
        unsigned long v;
        if (allow_idle && strcmp(tok, "..") == 0 && n < cap) {
            out[n++] = VECTOR_IDLE;
            tok = strtok(NULL, " \t\r\n");
            continue;
        }
        v = strtoul(tok, &end, 16);
        if (*end != '\0' || strlen(tok) != 2u || v > 255u || n >= cap) {
            fprintf(stderr, "%s:%d: expected two-digit hex bytes, got '%s'\n", path, line, tok);
            exit(2);
        }
        out[n++] = (int)v;
        tok = strtok(NULL, " \t\r\n");
    }
    return n;
}

static void test_vectors(const char *path)
{
    FILE *fp = fopen(path, "r");
    char line[4096];
    int lineno = 0;
    int n_crc = 0;
    int n_rx = 0;

    if (fp == NULL) {
        fprintf(stderr, "%s: cannot open the protocol test vectors\n", path);
        exit(2);
    }
    while (fgets(line, sizeof line, fp) != NULL) {
        char *hash = strchr(line, '#');
        char *eq;
        char *p = line;
        int in[1024];
        int want_i[1024];
        uint8_t want[1024];
        uint8_t crc_in[1024];
        uint8_t got[4096];
        int k;
        int n_in;
        int n_want;
        int is_crc;

        lineno++;
        if (hash != NULL) {
            *hash = '\0';
        }
        while (*p == ' ' || *p == '\t') {
            p++;
        }
        if (*p == '\0' || *p == '\n' || *p == '\r') {
            continue;
        }
        if (strncmp(p, "crc", 3) == 0 && (p[3] == ' ' || p[3] == '\t')) {
            is_crc = 1;
        } else if (strncmp(p, "rx", 2) == 0 && (p[2] == ' ' || p[2] == '\t')) {
            is_crc = 0;
        } else {
            fprintf(stderr, "%s:%d: expected a 'crc' or 'rx' line\n", path, lineno);
            exit(2);
        }
        p += is_crc ? 3 : 2;
        eq = strchr(p, '=');
        if (eq == NULL) {
            fprintf(stderr, "%s:%d: missing '='\n", path, lineno);
            exit(2);
        }
        *eq = '\0';
        n_in = parse_hex_list(p, in, 1024, !is_crc, path, lineno);
        n_want = parse_hex_list(eq + 1, want_i, 1024, 0, path, lineno);
        for (k = 0; k < n_want; k++) {
            want[k] = (uint8_t)want_i[k];
        }
        if (is_crc) {
            for (k = 0; k < n_in; k++) {
                crc_in[k] = (uint8_t)in[k];
            }
            if (n_want != 1) {
                fprintf(stderr, "%s:%d: a crc line has exactly one byte after '='\n", path, lineno);
                exit(2);
            }
            check(crc_fw(crc_in, (size_t)n_in) == want[0], "%s:%d: crc = %02X, want %02X", path, lineno,
                  crc_fw(crc_in, (size_t)n_in), want[0]);
            n_crc++;
        } else {
            uint16_t n_got;
            fwhost_reset();
            for (k = 0; k < n_in; k++) {
                if (in[k] == VECTOR_IDLE) {
                    fwhost_advance_ticks(VECTOR_IDLE_TICKS);
                } else {
                    send1((uint8_t)in[k]);
                }
            }
            n_got = drain(got, sizeof got);
            check(n_got == n_want && memcmp(got, want, (size_t)n_want) == 0,
                  "%s:%d: reply stream differs (got %u bytes, want %d)", path, lineno, n_got, n_want);
            if (!(n_got == n_want && memcmp(got, want, (size_t)n_want) == 0)) {
                uint16_t j;
                fprintf(stderr, "  got :");
                for (j = 0; j < n_got; j++) {
                    fprintf(stderr, " %02X", got[j]);
                }
                fprintf(stderr, "\n");
            }
            n_rx++;
        }
    }
    fclose(fp);
    check(n_crc >= 5 && n_rx >= 20, "%s: only %d crc and %d rx vectors", path, n_crc, n_rx);
    printf("vectors: %d crc, %d rx lines checked\n", n_crc, n_rx);
}

/* ---- reference model of PROTOCOL.md --------------------------------------- */

typedef struct {
    uint8_t frame[8];
    int n;               /* bytes of the current frame (0 = none) */
    uint32_t frame_ramps; /* ramp ticks since its sync byte */
    uint8_t dropped;
    uint8_t errors;
    uint32_t ticks;      /* ticks since reset; ramp ticks are its multiples of STEP_RAMP_TICKS */
    uint32_t quiet;      /* ramp ticks since the last valid input (or reset) */
    uint32_t idle;       /* ramp ticks since the last received byte (or reset) */
    int legacy_ok;       /* the gap rule: the next byte may be a legacy command */
    int framed_only;
    int wd_pending;      /* watchdog tripped since the last reply */
    uint8_t out[1 << 20];
    size_t n_out;
} ref_t;

static ref_t ref;

static void ref_reset(void)
{
    memset(&ref, 0, sizeof ref);
    ref.idle = 1000u;
    ref.framed_only = FW_FRAMED_ONLY;
}

static void ref_tick(void)
{
    ref.ticks++;
    if (ref.ticks % STEP_RAMP_TICKS != 0u) {
        return;
    }
    ref.frame_ramps++;
    ref.quiet++;
    ref.idle++;
    if (ref.quiet == WATCHDOG_RAMP_TICKS) {
        ref.wd_pending = 1;
    }
}

static int8_t clamp127(int8_t v)
{
    return v == -128 ? (int8_t)-127 : v;
}

static void ref_put(const uint8_t *body, size_t n)
{
    ref.out[ref.n_out++] = 0x5A;
    memcpy(ref.out + ref.n_out, body, n);
    ref.n_out += n;
    ref.out[ref.n_out++] = crc_ref(body, n);
}

static void ref_reply(uint8_t seq, uint8_t cmd, int8_t l, int8_t r, uint8_t flags)
{
    uint8_t body[7];
    body[0] = seq;
    body[1] = cmd;
    body[2] = (uint8_t)l;
    body[3] = (uint8_t)r;
    body[4] = ref.dropped;
    body[5] = ref.errors;
    body[6] = (uint8_t)(flags | (ref.wd_pending ? 0x01u : 0x00u));
    ref.wd_pending = 0;
    ref.quiet = 0;
    ref_put(body, 7);
}

static void ref_identify(uint8_t seq)
{
    /* PROTOCOL.md, identify reply: seq 'I' id version mode hash[4]. */
    uint8_t body[9];
    unsigned long h = FW_TABLES_HASH;
    body[0] = seq;
    body[1] = 'I';
    body[2] = 0xF0u;
    body[3] = 2u;
    body[4] = (uint8_t)((ref.framed_only ? 0x01u : 0x00u) | (FW_FRAMED_ONLY ? 0x02u : 0x00u));
    body[5] = (uint8_t)(h >> 24);
    body[6] = (uint8_t)(h >> 16);
    body[7] = (uint8_t)(h >> 8);
    body[8] = (uint8_t)h;
    ref.quiet = 0;
    ref_put(body, 9);
}

static int is_letter(uint8_t b)
{
    return b != 0u && strchr("PFSBLR", (int)b) != NULL;
}

static void letter_rates(char c, int8_t *l, int8_t *r)
{
    /* PROTOCOL.md table (a): fuzzy.CommandRates * 127, rounded half away. */
    switch (c) {
    case 'P': *l = 38; *r = -38; break;
    case 'F': *l = 89; *r = 89; break;
    case 'S': *l = 0; *r = 0; break;
    case 'B': *l = -64; *r = -64; break;
    case 'L': *l = -51; *r = 51; break;
    default: *l = 51; *r = -51; break; /* R */
    }
}

static char ref_crisp(int x, int box)
{
    if (box < 10) {
        return 'P';
    }
    if (box > 230) {
        return 'B';
    }
    if (box >= 130) {
        return 'S';
    }
    if (x >= -28 && x <= 28) {
        return 'F';
    }
    return x < 0 ? 'L' : 'R';
}

static int frame_len(uint8_t type)
{
    switch (type) {
    case 0x01u: return 7;
    case 0x02u: return 6;
    case 0x03u: return 5;
    case 0x04u: return 5;
    default: return 0;
    }
}

static void ref_frame(void)
{
    int8_t l;
    int8_t r;
    const uint8_t *f = ref.frame;

    if (f[1] == 0x02u) {
        ref_reply(f[2], 0x00u, clamp127((int8_t)f[3]), clamp127((int8_t)f[4]), 0u);
    } else if (f[1] == 0x03u) {
        if (!is_letter(f[3])) {
            ref.dropped = (uint8_t)(ref.dropped + 5);
            ref.errors++;
            return;
        }
        letter_rates((char)f[3], &l, &r);
        ref_reply(f[2], f[3], l, r, 0u);
    } else if (f[1] == 0x04u) {
        if ((f[3] & 0x01u) != 0u) {
            ref.framed_only = 1;
        }
        ref_identify(f[2]);
    } else if ((f[3] & 0x01u) == 0u) {
        letter_rates('P', &l, &r);
        ref_reply(f[2], 'P', l, r, 0u);
    } else if ((f[3] & 0x02u) != 0u) {
        fis_eval((int8_t)f[4], f[5], &l, &r);
        ref_reply(f[2], 0x00u, clamp127(l), clamp127(r), 0x06u);
    } else {
        char c = ref_crisp((int8_t)f[4], f[5]);
        letter_rates(c, &l, &r);
        ref_reply(f[2], (uint8_t)c, l, r, 0x04u);
    }
}

/* One byte of the stream; a rejected frame's bytes after its sync go back to
 * the front of the queue (never as legacy commands: legacy_ok is 0 then). */
static void ref_byte(uint8_t b)
{
    uint8_t q[64];
    int qn = 1;

    if (ref.idle >= PROTO_LEGACY_GAP_RAMP_TICKS) {
        ref.legacy_ok = 1;
    }
    ref.idle = 0;
    if (ref.n > 0 && ref.frame_ramps >= FRAME_TIMEOUT_RAMP_TICKS) {
        ref.dropped = (uint8_t)(ref.dropped + ref.n);
        ref.errors++;
        ref.n = 0;
    }
    q[0] = b;
    while (qn > 0) {
        uint8_t x = q[0];
        int len;
        memmove(q, q + 1, (size_t)(qn - 1));
        qn--;
        if (ref.n == 0) {
            if (x == 0xA5u) {
                ref.frame[0] = x;
                ref.n = 1;
                ref.frame_ramps = 0;
                ref.legacy_ok = 0;
            } else if (ref.legacy_ok && !ref.framed_only && is_letter(x)) {
                int8_t l;
                int8_t r;
                letter_rates((char)x, &l, &r);
                ref_reply(x, x, l, r, 0x08u);
            } else {
                ref.dropped++;
                ref.legacy_ok = 0;
            }
            continue;
        }
        ref.frame[ref.n++] = x;
        ref.legacy_ok = 0;
        len = frame_len(ref.frame[1]);
        if (len != 0 && ref.n < len) {
            continue;
        }
        if (len != 0 && crc_ref(ref.frame + 1, (size_t)(len - 2)) == ref.frame[len - 1]) {
            ref.n = 0;
            ref_frame();
            continue;
        }
        /* Reject: the sync is dropped, the rest re-scanned first. */
        ref.errors++;
        ref.dropped++;
        memmove(q + ref.n - 1, q, (size_t)qn);
        memcpy(q, ref.frame + 1, (size_t)(ref.n - 1));
        qn += ref.n - 1;
        ref.n = 0;
    }
}

/* Run one stream through firmware and reference; gap(i) = ticks before byte i. */
static uint8_t stream[200000];
static uint32_t gaps[200000];
static uint8_t fw_out[1 << 20];

static void compare_stream(const char *name, size_t n)
{
    size_t i;
    uint32_t now = 0;
    size_t n_fw = 0;
    size_t replies;

    fwhost_reset();
    ref_reset();
    for (i = 0; i < n; i++) {
        uint32_t g;
        for (g = 0; g < gaps[i]; g++) {
            ref_tick();
        }
        fwhost_advance_ticks(gaps[i]);
        now += gaps[i];
        ref_byte(stream[i]);
        send1(stream[i]);
        n_fw += fwhost_tx_read(fw_out + n_fw, (uint16_t)(sizeof fw_out - n_fw > 65535u ? 65535u : sizeof fw_out - n_fw));
    }
    n_fw += drain(fw_out + n_fw, (uint16_t)(sizeof fw_out - n_fw > 65535u ? 65535u : sizeof fw_out - n_fw));
    check(now == fwhost_ticks(), "%s: tick count", name);
    check(n_fw == ref.n_out, "%s: %zu reply bytes, reference %zu", name, n_fw, ref.n_out);
    for (i = 0; i < n_fw && i < ref.n_out; i++) {
        if (fw_out[i] != ref.out[i]) {
            check(0, "%s: reply byte %zu is %02X, reference %02X (reply %zu)", name, i, fw_out[i], ref.out[i],
                  i / 9u);
            break;
        }
    }
    replies = ref.n_out / 9u;
    check(replies > 0u, "%s: no replies at all", name);
    {
        size_t wd_flags = 0;
        for (i = 0; i + 8u < ref.n_out; i += 9u) {
            wd_flags += (ref.out[i + 7u] & 0x01u) != 0u;
        }
        check(wd_flags > 0u, "%s: the stream never tripped the watchdog", name);
        printf("%s: %zu bytes in, %zu replies (%zu after a watchdog stop), final rx_dropped %u, "
               "frame_errors %u; firmware == reference\n",
               name, n, replies, wd_flags, ref.dropped, ref.errors);
    }
}

static void test_random_bytes(void)
{
    size_t i;
    rng_state = 0xC0FFEE01u;
    for (i = 0; i < 100000u; i++) {
        uint32_t r = rng();
        stream[i] = (uint8_t)r;
        /* Mostly line-rate gaps (0..6 ticks ~ 1.04 ms per byte), sometimes
         * long enough for frame timeouts (>= 20 ms) and watchdog trips (500 ms). */
        r = rng() % 1000u;
        gaps[i] = r < 970u ? r % 7u : (r < 997u ? 90u + r % 40u : 2400u + (r % 3u) * 100u);
    }
    compare_stream("100000 random bytes", 100000u);
}

static size_t put_frame(size_t at)
{
    uint8_t f[7];
    uint32_t kind = rng() % 100u;
    size_t len;
    size_t k;

    if (kind < 30u) {
        meas_frame(f, (uint8_t)rng(), (uint8_t)(rng() & 0x03u), (int8_t)rng(), (uint8_t)rng());
        len = 7;
    } else {
        rate_frame(f, (uint8_t)rng(), (int8_t)rng(), (int8_t)rng());
        len = 6;
    }
    if (kind % 5u == 0u) {
        f[rng() % len] ^= (uint8_t)(1u << (rng() % 8u)); /* one bit flipped anywhere */
    }
    if (kind % 7u == 0u) {
        len = 1u + rng() % (len - 1u); /* truncated */
    }
    for (k = 0; k < len; k++) {
        stream[at + k] = f[k];
        gaps[at + k] = rng() % 6u;
    }
    return len;
}

static void test_mixed_stream(void)
{
    size_t n = 0;
    rng_state = 0xBADC0DEu;
    while (n < 100000u - 8u) {
        uint32_t r = rng() % 100u;
        if (r < 55u) {
            n += put_frame(n);
        } else if (r < 80u) {
            stream[n] = (uint8_t)"PFSBLR"[rng() % 6u];
            gaps[n++] = rng() % 6u;
        } else {
            stream[n] = (uint8_t)rng();
            gaps[n++] = rng() % 6u;
        }
        if (rng() % 200u == 0u) {
            gaps[n - 1u] += 100u + rng() % 3000u; /* a pause: timeouts, watchdog */
        }
    }
    compare_stream("100000 bytes of mixed frames", n);
}

/* ---- targeted behaviour --------------------------------------------------- */

static void test_resync_and_timeout(void)
{
    uint8_t f[7];
    uint8_t out[64];
    uint16_t n;

    /* Garbage that ends inside a frame: A5 01 is a frame start, its
     * measurement frame needs 5 more bytes; a good frame sent then would be
     * eaten. After 20 ms the partial frame is abandoned, and the next good
     * frame is answered. */
    fwhost_reset();
    {
        const uint8_t junk[] = {0x13, 0x37, 0xA5, 0x01, 0x22};
        send(junk, sizeof junk);
    }
    fwhost_advance_ticks(100u);
    check(drain(out, sizeof out) == 0u, "no reply to garbage");
    fwhost_advance_ticks(10u); /* 22 ms: abandoned whatever the ramp-tick phase */
    meas_frame(f, 0x42, 0x01, 0, 80);
    send(f, 7);
    n = drain(out, sizeof out);
    check(n == 9u && out[1] == 0x42u && out[2] == 'F', "good frame after a 20 ms gap is answered");
    check(n == 9u && out[5] == 5u && out[6] == 1u, "abandoned frame counted: dropped %u (want 5), errors %u (want 1)",
          out[5], out[6]);

    /* A frame whose last byte comes 20 ms (100 ticks) after its sync is
     * accepted, for every phase of the sync against the 2 ms ramp tick. */
    {
        uint32_t phase;
        for (phase = 0; phase < STEP_RAMP_TICKS; phase++) {
            fwhost_reset();
            fwhost_advance_ticks(phase);
            meas_frame(f, 0x43, 0x01, 0, 80);
            send(f, 6);
            fwhost_advance_ticks(100u);
            send(f + 6, 1);
            n = drain(out, sizeof out);
            check(n == 9u && out[1] == 0x43u && out[5] == 0u,
                  "frame completing 20 ms after its sync is accepted (phase %u)", phase);
        }
    }

    /* ... and with 100 ticks it is abandoned; its tail bytes are then read
     * outside a frame (00 50 0x?? -> the 'P' (0x50) box byte is a legacy
     * command). */
    fwhost_reset();
    meas_frame(f, 0x44, 0x01, 0, 0x50);
    send(f, 5);
    fwhost_advance_ticks(110u);
    send(f + 5, 2);
    n = drain(out, sizeof out);
    check(n == 9u && out[1] == 'P' && out[8] == crc_ref(out + 1, 7), "tail of an abandoned frame: 'P' executed");
    check(n == 9u && out[5] == 5u && out[6] == 1u, "abandoned after 22 ms: dropped %u (want 5), errors %u", out[5],
          out[6]);
}

static void test_watchdog(void)
{
    uint8_t out[256];
    uint16_t n;
    /* Trips on the 251st ramp tick after the kick: 2501..2510 ticks. */
    const uint32_t wd = WATCHDOG_RAMP_TICKS * STEP_RAMP_TICKS;
    uint32_t pulses;
    uint32_t phase;

    check(wd == 2510u, "watchdog limit 251 ramp ticks");
    for (phase = 0; phase < STEP_RAMP_TICKS; phase++) {
        fwhost_reset();
        fwhost_advance_ticks(phase);
        send1('F');
        drain(out, sizeof out);
        fwhost_advance_ticks(2500u);
        check(fwhost_target_q(0) == 89 && fwhost_target_q(1) == 89, "targets held for 500 ms (phase %u)", phase);
        fwhost_advance_ticks(10u);
        check(fwhost_target_q(0) == 0 && fwhost_target_q(1) == 0, "stopped by 502 ms (phase %u)", phase);
    }
    fwhost_reset();
    send1('F');
    drain(out, sizeof out);
    fwhost_advance_ticks(wd - 1u);
    check(fwhost_target_q(0) == 89 && fwhost_target_q(1) == 89, "targets held until the 251st ramp tick");
    check(fwhost_led(1) == 0u, "LED 1 off while the link is alive");
    fwhost_advance_ticks(1u);
    check(fwhost_target_q(0) == 0 && fwhost_target_q(1) == 0, "watchdog sets both targets to 0");
    check(fwhost_led(1) == 1u, "LED 1 on when the watchdog stopped the motors");
    /* Ramp down: 89 codes at one code per STEP_RAMP_TICKS. */
    fwhost_advance_ticks(89u * STEP_RAMP_TICKS);
    check(fwhost_rate_q(0) == 0 && fwhost_rate_q(1) == 0, "rates ramped to 0 (%d %d)", fwhost_rate_q(0),
          fwhost_rate_q(1));
    pulses = fwhost_pulses(0);
    fwhost_advance_ticks(5000u);
    check(fwhost_pulses(0) == pulses, "no steps after the watchdog stop");
    check(fwhost_timing_violations() == 0u, "pin timing during the stop");
    send1('S');
    n = drain(out, sizeof out);
    check(n == 9u && (out[7] & 0x01u) != 0u, "next reply has the watchdog flag");
    check(fwhost_led(1) == 0u, "LED 1 off again after a valid byte");
    send1('S');
    n = drain(out, sizeof out);
    check(n == 9u && (out[7] & 0x01u) == 0u, "and the one after it has not");

    /* Kicks keep it alive: a byte every 499 ms for 5 s. */
    fwhost_reset();
    {
        int i;
        for (i = 0; i < 10; i++) {
            send1('F');
            fwhost_advance_ticks(2495u);
            check(fwhost_target_q(0) == 89, "kicked watchdog does not trip (%d)", i);
        }
    }
    n = drain(out, sizeof out);
    check(n == 90u, "10 replies");
    /* Invalid bytes do not re-arm it. */
    fwhost_reset();
    send1('F');
    fwhost_advance_ticks(2490u);
    send1(0x00);
    fwhost_advance_ticks(30u);
    check(fwhost_target_q(0) == 0, "an unknown byte does not re-arm the watchdog");
}

static void test_fuzzy_dispatch(void)
{
    uint8_t f[7];
    uint8_t out[16];
    uint16_t n;
    int8_t l;
    int8_t r;

    fwhost_reset();
    meas_frame(f, 0x55, 0x03, 20, 100);
    fis_eval(20, 100, &l, &r);
    send(f, 7);
    n = drain(out, sizeof out);
    check(n == 9u && out[2] == 0x00u && out[7] == 0x06u, "fuzzy frame: command 0x00, flags fuzzy|found");
    check(n == 9u && (int8_t)out[3] == clamp127(l) && (int8_t)out[4] == clamp127(r), "fuzzy rates from fis_eval");
    check(fwhost_target_q(0) == clamp127(l) && fwhost_target_q(1) == clamp127(r), "fuzzy rates are the targets");
#if defined(FWHOST_FIS_double)
    /* The test double gives -160 -> -128 here; the chip applies -127. */
    fwhost_reset();
    meas_frame(f, 0x56, 0x03, -128, 0);
    send(f, 7);
    n = drain(out, sizeof out);
    check(n == 9u && (int8_t)out[3] == -127, "fis_eval -128 is applied as -127");
#endif
}

static void test_stepper(void)
{
    uint8_t f[6];
    uint8_t out[16];
    uint32_t t;
    uint32_t p0;
    int8_t prev;
    const uint32_t window = 100u * STEP_MODULUS; /* 63,500 ticks = 12.7 s */

    check(STEP_MODULUS == 635u, "modulus 635: 127 codes = 1000 steps/s at 5 kHz");

    /* Ramp from 0 to 127: one code per STEP_RAMP_TICKS, on ticks that are
     * multiples of STEP_RAMP_TICKS since reset. */
    fwhost_reset();
    rate_frame(f, 1, 127, -127);
    send(f, 6);
    drain(out, sizeof out);
    prev = 0;
    for (t = 1; t <= 1400u; t++) {
        int8_t now;
        fwhost_advance_ticks(1u);
        now = fwhost_rate_q(0);
        check(now - prev == ((t % STEP_RAMP_TICKS == 0u && prev < 127) ? 1 : 0), "ramp at tick %u: %d -> %d", t,
              prev, now);
        check(fwhost_rate_q(1) == -now, "right motor mirrors the ramp");
        prev = now;
    }
    check(prev == 127, "full rate reached");

    /* Constant rate 127: over any STEP_MODULUS ticks the accumulator gains
     * 127 * STEP_MODULUS, i.e. exactly 127 steps: 1000.0 steps/s. */
    p0 = fwhost_pulses(0);
    {
        uint32_t q0 = fwhost_pulses(1);
        int32_t pos1 = fwhost_position(1);
        int i;
        for (i = 0; i < 50; i++) {
            /* keep the link alive: a rate frame every 1270 ticks (254 ms) */
            rate_frame(f, (uint8_t)i, 127, -127);
            send(f, 6);
            fwhost_advance_ticks(window / 50u);
        }
        check(fwhost_pulses(0) - p0 == 12700u, "pulses in %u ticks at rate 127: %u, want 12700", window,
              fwhost_pulses(0) - p0);
        check(fwhost_pulses(1) - q0 == 12700u, "right motor too");
        check(pos1 - fwhost_position(1) == 12700, "right motor runs backward (DIR 0)");
        check(fwhost_dir(0) == 1u && fwhost_dir(1) == 0u, "DIR levels");
    }
    drain(out, sizeof out);
    check(fwhost_timing_violations() == 0u, "no STEP/DIR timing violations at full rate");

    /* Reversals at full rate, many times: DIR never changes near a STEP edge,
     * STEP levels always last >= 1 tick. */
    {
        int i;
        for (i = 0; i < 20; i++) {
            int8_t v = (int8_t)((i % 2 == 0) ? -127 : 127);
            rate_frame(f, (uint8_t)i, v, (int8_t)(i % 3 == 0 ? 5 : -v));
            send(f, 6);
            fwhost_advance_ticks(300u + rng() % 3000u);
        }
        drain(out, sizeof out);
        check(fwhost_timing_violations() == 0u, "no timing violations across reversals (%u)",
              fwhost_timing_violations());
    }

    /* Position bookkeeping: net steps of a slow backward run. */
    fwhost_reset();
    rate_frame(f, 9, -10, 10);
    send(f, 6);
    fwhost_advance_ticks(2000u);
    check(fwhost_position(0) == -(int32_t)fwhost_pulses(0) && fwhost_pulses(0) > 0u, "backward steps count negative");
    check(fwhost_position(1) == (int32_t)fwhost_pulses(1), "forward steps count positive");
}

/* ---- protocol version 2: framed commands, hello, framed-only, payload safety --- */

static void cmd_frame(uint8_t *f, uint8_t type, uint8_t seq, uint8_t arg)
{
    f[0] = 0xA5u;
    f[1] = type;
    f[2] = seq;
    f[3] = arg;
    f[4] = crc_ref(f + 1, 3);
}

/* Walk a reply stream (9-byte status replies, 11-byte identify replies);
 * returns the number of replies, or -1 when the stream does not parse. */
static int walk_replies(const uint8_t *p, size_t n, int *legacy, int *seq_seen, uint8_t seq)
{
    size_t i = 0;
    int count = 0;
    while (i < n) {
        size_t len = (i + 2u < n && p[i + 2u] == 'I') ? 11u : 9u;
        if (p[i] != 0x5Au || i + len > n || crc_ref(p + i + 1, len - 2u) != p[i + len - 1u]) {
            return -1;
        }
        if (len == 9u && (p[i + 7u] & 0x08u) != 0u) {
            (*legacy)++;
        }
        if (p[i + 1u] == seq) {
            *seq_seen = 1;
        }
        i += len;
        count++;
    }
    return count;
}

static void test_payload_never_legacy(void)
{
    static uint8_t out[4096];
    int trial;
    int legacy_total = 0;
    int missed = 0;
    int cut_trials = 0;
    rng_state = 0x5AFE5AFEu;
    for (trial = 0; trial < 20000; trial++) {
        uint8_t f[7];
        uint8_t g[6];
        size_t len;
        size_t k;
        uint32_t kind = rng() % 4u;
        int legacy = 0;
        int seen = 0;
        int cut = (int)(rng() % 2u);
        uint16_t n;
        const char *letters = "PFSBLR";
        uint8_t pick[4];
        for (k = 0; k < 4u; k++) {
            pick[k] = (rng() % 4u != 0u) ? (uint8_t)letters[rng() % 6u] : (uint8_t)rng();
        }
        if (kind == 0u) {
            meas_frame(f, pick[0], pick[1], (int8_t)pick[2], pick[3]);
            len = 7;
        } else if (kind == 1u) {
            rate_frame(f, pick[0], (int8_t)pick[1], (int8_t)pick[2]);
            len = 6;
        } else if (kind == 2u) {
            cmd_frame(f, 0x03u, pick[0], pick[1]);
            len = 5;
        } else {
            cmd_frame(f, 0x04u, pick[0], 0x00u);
            len = 5;
        }
        if (cut) {
            len = 1u + rng() % (len - 1u); /* cut short: bytes lost */
        } else {
            f[rng() % len] ^= (uint8_t)(1u << (rng() % 8u)); /* one bit flipped anywhere, sync too */
        }
        fwhost_reset();
        send1('S'); /* a valid message first, as in a running link */
        fwhost_advance_ticks(50u);
        drain(out, sizeof out);
        for (k = 0; k < len; k++) {
            send1(f[k]);
        }
        /* The valid frame right behind it, back to back (seq 0xEE is never a
         * letter; random rates, so that CRC collisions are random too). */
        rate_frame(g, 0xEEu, (int8_t)(rng() % 100u), (int8_t)(rng() % 100u));
        send(g, 6);
        n = drain(out, sizeof out);
        check(walk_replies(out, n, &legacy, &seen, 0xEEu) >= 0, "trial %d: the reply stream parses", trial);
        legacy_total += legacy;
        if (cut) {
            cut_trials++;
            missed += !seen;
            if (!seen && getenv("FW_DEBUG") != NULL) {
                fprintf(stderr, "missed: kind %u len %zu:", kind, len);
                for (k = 0; k < len; k++) {
                    fprintf(stderr, " %02X", f[k]);
                }
                fprintf(stderr, " | n=%u\n", n);
            }
        }
    }
    check(legacy_total == 0, "no payload byte of a corrupt or cut frame ran as a legacy command (%d did)",
          legacy_total);
    /* A cut frame plus the next one passes the CRC by chance 1 time in 256. */
    check(missed * 100 <= cut_trials, "the valid frame behind a cut frame is answered: missed %d of %d", missed,
          cut_trials);
    printf("payload safety: 20000 corrupt/cut frames, 0 legacy executions, valid frame behind a cut one missed %d "
           "of %d times (CRC-8 collisions)\n",
           missed, cut_trials);
}

static void test_hello_and_framed_only(int built_framed)
{
    uint8_t f[7];
    uint8_t out[64];
    uint16_t n;
    unsigned long h = FW_TABLES_HASH;
    uint8_t mode = (uint8_t)(built_framed ? 0x03u : 0x00u);

    fwhost_reset();
    cmd_frame(f, 0x04u, 0x11u, 0x00u);
    send(f, 5);
    n = drain(out, sizeof out);
    check(n == 11u && out[0] == 0x5Au && out[1] == 0x11u && out[2] == 'I' && out[3] == 0xF0u && out[4] == 2u,
          "hello -> identify reply: seq, 'I', firmware id, protocol version 2");
    check(n == 11u && out[5] == mode, "identify mode byte %02X, want %02X", out[5], mode);
    check(n == 11u && out[6] == (uint8_t)(h >> 24) && out[9] == (uint8_t)h, "identify carries the tables hash");
    check(n == 11u && out[10] == crc_ref(out + 1, 9), "identify CRC");

    /* Framed command frame: the letter inside a CRC'd frame. */
    cmd_frame(f, 0x03u, 0x12u, 'F');
    send(f, 5);
    n = drain(out, sizeof out);
    check(n == 9u && out[1] == 0x12u && out[2] == 'F' && (int8_t)out[3] == 89 && (out[7] & 0x08u) == 0u,
          "command frame F applied, not flagged legacy");
    cmd_frame(f, 0x03u, 0x13u, 'f');
    send(f, 5);
    check(drain(out, sizeof out) == 0u, "command frame with a non-letter: no reply");

    if (!built_framed) {
        fwhost_advance_ticks(50u);
        send1('S');
        n = drain(out, sizeof out);
        check(n == 9u && out[2] == 'S', "legacy bytes work until switched");
        cmd_frame(f, 0x04u, 0x14u, 0x01u);
        send(f, 5);
        n = drain(out, sizeof out);
        check(n == 11u && out[5] == 0x01u, "hello with bit 0 switches to framed-only");
    }
    cmd_frame(f, 0x03u, 0x17u, 'S');
    send(f, 5);
    drain(out, sizeof out);
    fwhost_advance_ticks(50u);
    send1('F');
    check(drain(out, sizeof out) == 0u && fwhost_target_q(0) == 0, "framed-only: a legacy F is ignored");

    /* Only valid frames re-arm the watchdog: a rate frame, then legacy letters
     * and junk every 100 ms; the motors stop 500..502 ms after the frame. */
    fwhost_reset();
    if (!built_framed) {
        cmd_frame(f, 0x04u, 0x15u, 0x01u);
        send(f, 5);
    }
    rate_frame(f, 0x16u, 40, 40);
    send(f, 6);
    drain(out, sizeof out);
    {
        int i;
        for (i = 0; i < 4; i++) {
            fwhost_advance_ticks(500u);
            send1((uint8_t)"FLRB"[i]);
            send1(0x00u);
        }
    }
    fwhost_advance_ticks(500u);
    check(fwhost_target_q(0) == 40, "targets held until 500 ms after the frame");
    fwhost_advance_ticks(10u);
    check(fwhost_target_q(0) == 0 && fwhost_target_q(1) == 0,
          "framed-only: letters and junk did not re-arm the watchdog");
    check(drain(out, sizeof out) == 0u, "and got no reply");
}

static void test_output_enable(void)
{
    uint8_t out[64];
    uint32_t t;
    const uint32_t ramp = STEP_RAMP_TICKS;

    fwhost_reset();
    check(fwhost_enabled() == 0u, "outputs released at reset");
    send1('F');
    drain(out, sizeof out);
    for (t = 0; t < 400u && fwhost_pulses(0) == 0u; t++) {
        fwhost_advance_ticks(1u);
        if (fwhost_pulses(0) == 0u && fwhost_rate_q(0) != 0) {
            check(fwhost_enabled() == 1u, "outputs enabled as the motor starts, before its first step");
        }
    }
    check(fwhost_pulses(0) > 0u && fwhost_enabled() == 1u, "stepping with outputs enabled");
    /* Stop, keep the link alive with S every 200 ms: released OE_IDLE ramp
     * ticks after both motors reached standstill. */
    send1('S');
    drain(out, sizeof out);
    for (t = 0; fwhost_rate_q(0) != 0 || fwhost_rate_q(1) != 0; t++) {
        fwhost_advance_ticks(1u);
    }
    {
        uint32_t idle = 0;
        while (fwhost_enabled() == 1u && idle < 4000u) {
            fwhost_advance_ticks(1u);
            idle++;
            if (idle % 1000u == 0u) {
                fwhost_advance_ticks(1u);
                send1('S');
                idle++;
            }
        }
        drain(out, sizeof out);
        check(idle + ramp >= OE_IDLE_RAMP_TICKS * ramp && idle <= (OE_IDLE_RAMP_TICKS + 1u) * ramp,
              "released %u ticks after standstill, want %u..%u", idle, (OE_IDLE_RAMP_TICKS - 1u) * ramp,
              (OE_IDLE_RAMP_TICKS + 1u) * ramp);
    }
    /* Moving again: enabled before the first step. */
    {
        uint32_t p0 = fwhost_pulses(0);
        send1('F');
        drain(out, sizeof out);
        fwhost_advance_ticks(2000u);
        check(fwhost_pulses(0) > p0 && fwhost_enabled() == 1u, "re-enabled to move");
    }
    /* Watchdog stop: released at the first ramp tick at standstill. */
    fwhost_advance_ticks(WATCHDOG_RAMP_TICKS * ramp);
    check(fwhost_target_q(0) == 0, "watchdog stopped the motors");
    for (t = 0; fwhost_rate_q(0) != 0 || fwhost_rate_q(1) != 0; t++) {
        fwhost_advance_ticks(1u);
        check(fwhost_enabled() == 1u || fwhost_rate_q(0) == 0, "outputs stay on while ramping down");
    }
    fwhost_advance_ticks(ramp);
    check(fwhost_enabled() == 0u, "outputs released at standstill after a watchdog stop");
    check(fwhost_timing_violations() == 0u, "no step with the outputs released (%u)", fwhost_timing_violations());
}

int main(int argc, char **argv)
{
    crc_table_init();
    if (argc == 2 && strcmp(argv[1], "--framed-only") == 0) {
        /* Built with FW_FRAMED_ONLY=1 (make host-test): the legacy vectors do
         * not apply. */
        check(FW_FRAMED_ONLY == 1, "--framed-only needs a FW_FRAMED_ONLY=1 build");
        test_crc();
        test_hello_and_framed_only(1);
        test_payload_never_legacy();
        test_mixed_stream();
        printf("framed-only build: %d checks, %d failures\n", checks, failures);
        return failures == 0 ? 0 : 1;
    }
    if (argc != 2) {
        fprintf(stderr, "usage: %s protocol/vectors.txt | --framed-only\n", argv[0]);
        return 2;
    }
    check(FW_FRAMED_ONLY == 0, "the vectors need a build with legacy bytes (FW_FRAMED_ONLY=0)");
    test_crc();
    test_vectors(argv[1]);
    test_resync_and_timeout();
    test_watchdog();
    test_fuzzy_dispatch();
    test_stepper();
    test_hello_and_framed_only(0);
    test_payload_never_legacy();
    test_output_enable();
    test_random_bytes();
    test_mixed_stream();
    printf("%d checks, %d failures (fis_eval: %s)\n", checks, failures,
#if defined(FWHOST_FIS_double)
           "test double"
#else
           "generated tables"
#endif
    );
    return failures == 0 ? 0 : 1;
}
