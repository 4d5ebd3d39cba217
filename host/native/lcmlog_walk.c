/* lcmlog_walk.c: the event walk of an LCM log in one pass, for omnitrack.logs.headers (loaded
 * with ctypes; the package walks with numpy where this library is not built). Every read is
 * bounds-checked against the mapping's size; nothing is allocated, from a length in the file or
 * otherwise: the caller passes arrays of `capacity` entries and calls again when they are short.
 *
 * An event: sync word 0xEDA1DA01, event number and timestamp (int64), channel and data lengths
 * (uint32), the channel, the data; all big-endian. */
#include <stdint.h>
#include <string.h>

#define SYNC         0xEDA1DA01u
#define HEADER_BYTES 28u

static uint32_t be32(const uint8_t *p)
{
    return ((uint32_t)p[0] << 24) | ((uint32_t)p[1] << 16) | ((uint32_t)p[2] << 8) | (uint32_t)p[3];
}

static int64_t be64(const uint8_t *p)
{
    return (int64_t)(((uint64_t)be32(p) << 32) | (uint64_t)be32(p + 4));
}

/* The walk's stop, as headers.Walk tells it. */
enum { STOP_END = 0, STOP_NO_HEADER = 1, STOP_BAD_LENGTHS = 2 };

struct ot_walk {
    int64_t events;                 /* sound events from the start of the file */
    int64_t names;                  /* distinct channels among the stored events; -1: more than max_names */
    int64_t end;                    /* the file's size, or where the first unsound event begins */
    int64_t last;                   /* where the last sound event begins */
    int32_t stop;                   /* STOP_* */
    uint32_t bad_channel, bad_data; /* STOP_BAD_LENGTHS: the lengths the header claims */
};

/* The channel of event `event` as the number of its name in order of first appearance: the name that followed the last one's the last time is
 * tried first (a bench log's channels come round in turns), then every name; -1 for a new name
 * past max_names. */
static int64_t channel_id(const uint8_t *buf, const int64_t *starts, const int64_t *channel_lens,
                          int64_t event, int64_t *names, int64_t max_names, int64_t *firsts, int64_t *next,
                          int64_t previous)
{
    const uint8_t *name = buf + starts[event] + HEADER_BYTES;
    const int64_t len = channel_lens[event];
    const int64_t guess = (previous >= 0) ? next[previous] : -1;
    if ((guess >= 0) && (channel_lens[firsts[guess]] == len)
        && (memcmp(buf + starts[firsts[guess]] + HEADER_BYTES, name, (size_t)len) == 0)) {
        return guess;
    }
    for (int64_t k = 0; k < *names; k++) {
        const int64_t at = firsts[k];
        if ((channel_lens[at] == len) && (memcmp(buf + starts[at] + HEADER_BYTES, name, (size_t)len) == 0)) {
            return k;
        }
    }
    if (*names == max_names) {
        return -1;
    }
    firsts[*names] = event;
    next[*names] = -1;
    return (*names)++;
}

/* Walks the events of buf[0..size), and stores the first `capacity` of them: offset, channel
 * and data lengths, event number, timestamp, the first head_bytes of the data, and the channel's
 * number (firsts[k]: the event where name k first appears; next: max_names of scratch). Returns
 * the number of sound events, which may exceed capacity (then the caller calls again with
 * arrays that long). */
int64_t ot_lcmlog_walk(const uint8_t *buf, int64_t size, uint32_t max_channel, uint32_t max_data,
                       int64_t capacity, int64_t *starts, int64_t *channel_lens, int64_t *data_lens,
                       int64_t *eventnums, int64_t *utimes, uint8_t *heads, int32_t head_bytes, int64_t *ids,
                       int64_t max_names, int64_t *firsts, int64_t *next, struct ot_walk *out)
{
    int64_t offset = 0, events = 0, last = 0, names = 0, previous = -1;
    out->stop = STOP_NO_HEADER;
    for (;;) {
        if ((offset > size - (int64_t)HEADER_BYTES) || (be32(buf + offset) != SYNC)) {
            out->stop = STOP_NO_HEADER;
            break;
        }
        const uint32_t ch = be32(buf + offset + 20);
        const uint32_t dl = be32(buf + offset + 24);
        const int64_t ends = offset + (int64_t)HEADER_BYTES + (int64_t)ch + (int64_t)dl;
        if ((ch < 1u) || (ch > max_channel) || (dl > max_data) || (ends > size)) {
            out->stop = STOP_BAD_LENGTHS;
            out->bad_channel = ch;
            out->bad_data = dl;
            break;
        }
        if (events < capacity) {
            starts[events] = offset;
            channel_lens[events] = ch;
            data_lens[events] = dl;
            eventnums[events] = be64(buf + offset + 4);
            utimes[events] = be64(buf + offset + 12);
            /* the first head_bytes of the data (zeros past its end): the fingerprint, utime and
             * seq of a message, read while its bytes are in the cache */
            uint8_t *head = heads + events * head_bytes;
            const uint32_t take = (dl < (uint32_t)head_bytes) ? dl : (uint32_t)head_bytes;
            memcpy(head, buf + offset + HEADER_BYTES + ch, take);
            memset(head + take, 0, (size_t)((uint32_t)head_bytes - take));
            if (names >= 0) {
                const int64_t id =
                    channel_id(buf, starts, channel_lens, events, &names, max_names, firsts, next, previous);
                if (id < 0) {
                    names = -1; /* too many to number here */
                } else {
                    if (previous >= 0) {
                        next[previous] = id;
                    }
                    ids[events] = id;
                    previous = id;
                }
            }
        }
        events++;
        last = offset;
        offset = ends;
        if (offset == size) {
            out->stop = STOP_END;
            break;
        }
    }
    out->events = events;
    out->names = names;
    out->end = offset;
    out->last = last;
    return events;
}

/* out[i] = the big-endian number of `width` bytes (4 or 8) at buf + at[i], for n offsets; the
 * bytes are copied as they are (the caller's dtype says signed or not). Returns 0, or -1 when
 * an offset is outside the buffer (then out is not all written). */
int ot_lcmlog_gather_be(const uint8_t *buf, int64_t size, const int64_t *at, int64_t n, int32_t width,
                        void *out)
{
    if ((width != 4) && (width != 8)) {
        return -1;
    }
    for (int64_t i = 0; i < n; i++) {
        const int64_t a = at[i];
        if ((a < 0) || (a > size - width)) {
            return -1;
        }
        if (width == 4) {
            ((uint32_t *)out)[i] = be32(buf + a);
        } else {
            ((int64_t *)out)[i] = be64(buf + a);
        }
    }
    return 0;
}

/* out[i] = the `width` bytes at buf + at[i], for n offsets: whole fixed-size messages copied
 * into rows of one array. Returns 0, or -1 when a row would reach outside the buffer. */
int ot_lcmlog_gather_rows(const uint8_t *buf, int64_t size, const int64_t *at, int64_t n, int64_t width,
                          uint8_t *out)
{
    if (width < 0) {
        return -1;
    }
    for (int64_t i = 0; i < n; i++) {
        const int64_t a = at[i];
        if ((a < 0) || (a > size - width)) {
            return -1;
        }
        memcpy(out + i * width, buf + a, (size_t)width);
    }
    return 0;
}
