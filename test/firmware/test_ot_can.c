/* test_ot_can.c: the CAN link's portable parts: CRC-8 SAE J1850 and CRC-32 against their check
 * values, the SLCAN parser on good, malformed and overlong lines, the frame codec's refusals
 * (length, identifier, CRC, stale counter, order), configuration and path assembly, the 16-bit
 * counters extended over their wrap against 32-bit truth, SESSION (sealed under the session it
 * announces), FAULT_TRIGGER and FAULT_RECORD, TEL_CLOCK's lag, and 10^6 random inputs each to the parser and the
 * decoder without a crash (this suite also runs under ASan and UBSan). */
#include <string.h>

#include "ot_test_util.h"
#include "ot_can.h"
#include "ot_can_codec.h"
#include "ot_can_e2e.h"
#include "ot_protocol.h"
#include "ot_slcan.h"

#define NODE 1u

static ot_can_codec_t codec;
static uint8_t counters[32];

static int setup(void **state)
{
    (void)state;
    ot_can_codec_init(&codec, NODE, 10u, 1000u);
    memset(counters, 0, sizeof counters);
    return 0;
}

/* A sealed control frame of `cmd` with its generated packing, the next alive counter set. */
static ot_can_frame_t sealed(uint16_t cmd, unsigned len, const uint8_t *payload)
{
    ot_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = ot_can_id(NODE, cmd);
    f.len = (uint8_t)len;
    memcpy(f.data, payload, len);
    ot_can_e2e_seal(&f);
    return f;
}

static int feed(const ot_can_frame_t *f, ot_msg_t *m)
{
    return ot_can_decode(&codec, f, m);
}

static ot_can_frame_t config_a(uint8_t traj, int32_t limit)
{
    struct ot_can_config_a_t m = {
        .trajectory = traj, .robust = 1, .u_limit = limit, .counter = (uint8_t)(++counters[8] & 15u), .crc = 0
    };
    uint8_t d[8];
    (void)ot_can_config_a_pack(d, &m, sizeof d);
    return sealed(OT_CAN_CONFIG_A_FRAME_ID, 8u, d);
}

/* CONFIG_A..D of one configuration; `sampled`: every run option at its test value. */
static void send_config_of(uint16_t tag, ot_msg_t *m, int sampled)
{
    uint8_t d[8];
    struct ot_can_config_a_t a = {
        .trajectory = 2, .robust = 1, .u_limit = 1 << 20, .counter = (uint8_t)(++counters[8] & 15u), .crc = 0
    };
    struct ot_can_config_b_t b = {
        .t0 = 150000000u, .start = 0, .counter = (uint8_t)(++counters[9] & 15u), .crc = 0
    };
    struct ot_can_config_c_t c = {
        .x0_x = -5 * (1 << 20), .x0_y = 1 << 20, .counter = (uint8_t)(++counters[10] & 15u), .crc = 0
    };
    struct ot_can_config_d_t dd = {
        .x0_th = -3, .tag = tag, .counter = (uint8_t)(++counters[11] & 15u), .crc = 0
    };
    if (sampled) {
        OT_RUN_OPTIONS_SAMPLE_CONFIG_A(&a);
        OT_RUN_OPTIONS_SAMPLE_CONFIG_B(&b);
        OT_RUN_OPTIONS_SAMPLE_CONFIG_C(&c);
        OT_RUN_OPTIONS_SAMPLE_CONFIG_D(&dd);
    }
    (void)ot_can_config_a_pack(d, &a, sizeof d);
    ot_can_frame_t f = sealed(OT_CAN_CONFIG_A_FRAME_ID, 8u, d);
    assert_int_equal(feed(&f, m), 0);
    (void)ot_can_config_b_pack(d, &b, sizeof d);
    f = sealed(OT_CAN_CONFIG_B_FRAME_ID, 8u, d);
    assert_int_equal(feed(&f, m), 0);
    (void)ot_can_config_c_pack(d, &c, sizeof d);
    f = sealed(OT_CAN_CONFIG_C_FRAME_ID, 8u, d);
    assert_int_equal(feed(&f, m), 0);
    (void)ot_can_config_d_pack(d, &dd, sizeof d);
    f = sealed(OT_CAN_CONFIG_D_FRAME_ID, 8u, d);
    assert_int_equal(feed(&f, m), 0);
}

static void send_config(uint16_t tag, ot_msg_t *m)
{
    send_config_of(tag, m, 0);
}

static int send_arm(uint16_t tag, ot_msg_t *m)
{
    uint8_t d[8];
    struct ot_can_arm_t a = { .tag = tag, .counter = (uint8_t)(++counters[1] & 15u), .crc = 0 };
    (void)ot_can_arm_pack(d, &a, sizeof d);
    const ot_can_frame_t f = sealed(OT_CAN_ARM_FRAME_ID, 4u, d);
    return feed(&f, m);
}

static ot_can_frame_t sensors(uint8_t step, const uint32_t enc[3])
{
    struct ot_can_sensors_t s = { .encoder0 = (uint16_t)enc[0],
                                  .encoder1 = (uint16_t)enc[1],
                                  .encoder2 = (uint16_t)enc[2],
                                  .step = step,
                                  .crc = 0 };
    uint8_t d[8];
    (void)ot_can_sensors_pack(d, &s, sizeof d);
    return sealed(OT_CAN_SENSORS_FRAME_ID, 8u, d);
}

static void test_crc_check_values(void **state)
{
    (void)state;
    /* "123456789": its first two bytes are the identifier, little-endian. */
    const uint8_t rest[] = { '3', '4', '5', '6', '7', '8', '9' };
    assert_int_equal(ot_can_crc8(0x3231u, rest, sizeof rest), 0x4Bu);
    /* zlib.crc32(b"12345678") */
    uint32_t c = OT_CAN_CRC32_INIT;
    c = ot_can_crc32_word(c, 0x34333231u);
    c = ot_can_crc32_word(c, 0x38373635u);
    assert_int_equal(OT_CAN_CRC32_FINAL(c), 0x9AE0DAAFu);
    assert_true(ot_can_counter_fresh(3, 4));
    assert_true(ot_can_counter_fresh(15, 0));
    assert_false(ot_can_counter_fresh(4, 4));
    assert_false(ot_can_counter_fresh(4, 3));
}

static ot_slcan_event_t feed_line(ot_slcan_parser_t *p, const char *text, ot_can_frame_t *f)
{
    ot_slcan_event_t ev = OT_SLCAN_NONE;
    for (const char *c = text; *c != '\0'; c++) {
        const ot_slcan_event_t e = ot_slcan_feed(p, (uint8_t)*c, f);
        if (e != OT_SLCAN_NONE) {
            ev = e;
        }
    }
    return ev;
}

static void test_slcan_lines(void **state)
{
    (void)state;
    ot_slcan_parser_t p;
    ot_slcan_init(&p);
    ot_can_frame_t f;
    assert_int_equal(feed_line(&p, "t12330A0bFF\r", &f), OT_SLCAN_FRAME);
    assert_int_equal(f.id, 0x123);
    assert_int_equal(f.len, 3);
    assert_int_equal(f.data[0], 0x0A);
    assert_int_equal(f.data[2], 0xFF);
    assert_int_equal(feed_line(&p, "t7FF0\r", &f), OT_SLCAN_FRAME);
    assert_int_equal(f.len, 0);
    char text[OT_SLCAN_FRAME_TEXT_MAX];
    const ot_can_frame_t g = { .id = 0x2A5, .len = 8, .data = { 1, 2, 3, 4, 5, 6, 7, 0xFE } };
    const size_t n = ot_slcan_format(&g, text, sizeof text);
    assert_int_equal(n, 22);
    assert_memory_equal(text, "t2A5801020304050607FE\r", n);
    assert_int_equal(ot_slcan_format(&g, text, 21), 0); /* no room: nothing written */
    static const char *bad[] = { "t1230\r\0",  "t12390011223344556677889\r",
                                 "t1232001\r", "t12G1AA\r",
                                 "t8001AA\r",  "T123456780\r",
                                 "r1230\r",    "d1231AA\r",
                                 "Q\r",        "O1\r",
                                 "t12\r" };
    for (unsigned k = 0; k < sizeof bad / sizeof bad[0]; k++) {
        const uint32_t before = p.refused;
        const ot_slcan_event_t ev = feed_line(&p, bad[k], &f);
        if (k == 0) {
            assert_int_equal(ev, OT_SLCAN_FRAME); /* the control case: well formed */
            continue;
        }
        assert_int_equal(ev, OT_SLCAN_REFUSED);
        assert_int_equal(p.refused, before + 1u);
    }
    /* A line of 10^5 bytes is refused whole, and the next line parses. */
    for (unsigned k = 0; k < 100000u; k++) {
        assert_int_equal(ot_slcan_feed(&p, (uint8_t)'A', &f), OT_SLCAN_NONE);
    }
    assert_int_equal(ot_slcan_feed(&p, (uint8_t)'\r', &f), OT_SLCAN_REFUSED);
    assert_int_equal(p.why, OT_SLCAN_WHY_TOO_LONG);
    assert_int_equal(feed_line(&p, "O\rS8\rV\rN\r", &f), OT_SLCAN_SERIAL);
    assert_int_equal(feed_line(&p, "t0011AB\r", &f), OT_SLCAN_FRAME);
    assert_int_equal(f.id, 1);
}

static void test_refusals(void **state)
{
    (void)state;
    ot_msg_t m;
    uint32_t enc[3] = { 0 };
    ot_can_frame_t f = sensors(0, enc);
    f.data[7] ^= 1u; /* bad CRC */
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_CRC], 1);
    f = sensors(0, enc);
    f.len = 7; /* wrong length */
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_LENGTH], 1);
    f = sensors(0, enc);
    f.id = ot_can_id(NODE, 7); /* our node, no such frame */
    ot_can_e2e_seal(&f);
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_ID], 1);
    f = sensors(0, enc);
    f.id = ot_can_id(NODE + 1u, OT_CAN_SENSORS_FRAME_ID); /* another node: not ours, not refused */
    ot_can_e2e_seal(&f);
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused, 3);
    /* ARM before its configuration is whole */
    assert_int_equal(send_arm(7, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_RANGE], 1);
    /* a repeated alive counter is stale */
    f = config_a(2, 1 << 20);
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_COUNTER], 1);
    assert_int_equal(codec.refused, 5);
}

static void test_session_is_in_every_crc(void **state)
{
    (void)state;
    ot_msg_t m;
    /* CRC-8 over the session's four bytes, then id and payload, is one CRC over their concatenation. */
    const uint8_t joined[] = { 0x78u, 0x56u, 0x34u, 0x12u, 0x31u, 0x32u, '3', '4', '5', '6', '7', '8', '9' };
    const uint8_t rest[] = { '3', '4', '5', '6', '7', '8', '9' };
    assert_int_equal(
        ot_can_crc8_session(0x12345678u, 0x3231u, rest, sizeof rest),
        ot_can_crc8_session(0u, (uint16_t)(joined[0] | (joined[1] << 8)), joined + 2, sizeof joined - 2u));
    codec.session = 0xCAFEF00Du;
    uint8_t d[2] = { 1u, 0u };
    ot_can_frame_t f = sealed(OT_CAN_BENCH_ALIVE_FRAME_ID, 2u, d); /* sealed without the session */
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_CRC], 1);
    ot_can_e2e_seal_session(&f, 0xCAFEF00Eu); /* another run's session */
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_CRC], 2);
    ot_can_e2e_seal_session(&f, 0xCAFEF00Du);
    assert_int_equal(feed(&f, &m), 1);
    assert_int_equal(m.kind, OT_MSG_HEARTBEAT);
    assert_int_equal(m.session, 0xCAFEF00Du);
    /* The firmware's own frames carry it too: the bench checks them with it. */
    ot_msg_bridges_t cmd;
    memset(&cmd, 0, sizeof cmd);
    ot_can_encode_bridges(&codec, &cmd, 4096u, &f);
    assert_true(ot_can_e2e_intact_session(&f, 0xCAFEF00Du));
    assert_false(ot_can_e2e_intact(&f));
}

static ot_can_frame_t tick(uint16_t step, uint8_t counter)
{
    struct ot_can_tick_t t = { .step = step, .counter = counter, .crc = 0 };
    uint8_t d[4];
    (void)ot_can_tick_pack(d, &t, sizeof d);
    return sealed(OT_CAN_TICK_FRAME_ID, 4u, d);
}

static void test_ticks_carry_the_time_across_lost_samples(void **state)
{
    (void)state;
    ot_msg_t m;
    uint32_t enc[3] = { 10u, 20u, 30u };
    ot_can_frame_t f = sensors(5, enc);
    assert_int_equal(feed(&f, &m), 1);
    assert_int_equal(m.u.sample.seq, 5);
    /* 295 samples lost, ticks in their place: far past the 8-bit step's reach */
    for (uint16_t k = 6; k <= 300; k++) {
        f = tick(k, (uint8_t)(k & 15u));
        assert_int_equal(feed(&f, &m), 1);
        assert_int_equal(m.kind, OT_MSG_TICK);
        assert_int_equal(m.u.tick.utime_us, (int64_t)k * 1000);
    }
    enc[0] = 500u;
    f = sensors((uint8_t)301u, enc);
    assert_int_equal(feed(&f, &m), 1);
    assert_int_equal(m.kind, OT_MSG_SAMPLE);
    assert_int_equal(m.u.sample.seq, 301); /* not 301 - 256 */
    assert_int_equal(m.u.sample.encoder[0], 500u);
    f = tick(302, (uint8_t)(300u & 15u)); /* the last tick's alive counter again: stale */
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_COUNTER], 1);
}

static void test_configuration_is_armed_whole(void **state)
{
    (void)state;
    ot_msg_t m;
    send_config(42, &m);
    assert_int_equal(send_arm(41, &m), 0); /* arms another configuration: refused, nothing changes */
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_RANGE], 1);
    assert_int_equal(send_arm(42, &m), 1);
    assert_int_equal(m.kind, OT_MSG_CONFIG);
    assert_int_equal(m.u.config.trajectory, 2);
    assert_int_equal(m.u.config.robust, 1);
    assert_int_equal(m.u.config.u_limit, 1 << 20);
    assert_int_equal(m.u.config.t0_us, 150000000);
    assert_int_equal(m.u.config.x0.x, -5 * (1 << 20));
    assert_int_equal(m.u.config.x0.y, 1 << 20);
    assert_int_equal(m.u.config.x0.th, -3);
    assert_int_equal(m.u.config.tag, 42);
    assert_int_equal(send_arm(42, &m), 0); /* each ARM needs its own configuration */
}

/* Every option of hil/msg/run.toml travels in its CONFIG_* signal into the configuration and
 * is within its range for the application's record: a new option needs no code here or in the
 * codec. */
static void test_every_run_option_reaches_the_configuration(void **state)
{
    (void)state;
    ot_msg_t m;
    send_config_of(7, &m, 1);
    assert_int_equal(send_arm(7, &m), 1);
    assert_true(OT_RUN_OPTIONS_SAMPLE_IS(&m.u.config.options));
    ot_run_options_t app;
    assert_int_equal(ot_run_options_to_app(&m.u.config.options, &app), 0);
    send_config_of(8, &m, 0);
    assert_int_equal(send_arm(8, &m), 1);
    assert_true((OT_RUN_OPTIONS_COUNT == 0u) || !OT_RUN_OPTIONS_SAMPLE_IS(&m.u.config.options));
}

static void test_counters_extend_over_their_wrap(void **state)
{
    (void)state;
    ot_msg_t m;
    uint32_t truth[3] = { 0xFFFFFFF0u, 70000u, 5u }; /* near zero, as a run starts: -16 */
    uint64_t seed = 7;
    for (int k = 0; k < 3000; k++) {
        const ot_can_frame_t f = sensors((uint8_t)k, truth);
        assert_int_equal(feed(&f, &m), 1);
        assert_int_equal(m.kind, OT_MSG_SAMPLE);
        assert_int_equal(m.u.sample.seq, k);
        assert_int_equal(m.u.sample.utime_us, (int64_t)k * 1000);
        if (k == 0) {
            truth[1] = 70000u & 0xFFFFu; /* the first reading is taken as a small value */
            assert_int_equal(m.u.sample.encoder[1], truth[1]);
        }
        for (int i = 0; i < 3; i++) {
            assert_int_equal(m.u.sample.encoder[i], truth[i]);
            truth[i] += (uint32_t)((int32_t)(t_rand_u64(&seed) % 60001u) - 30000); /* under 2^15 */
        }
    }
    /* a repeat of the last step: the same seq and counters */
    uint32_t other[3] = { 1, 2, 3 };
    ot_can_frame_t f = sensors((uint8_t)2999, other);
    assert_int_equal(feed(&f, &m), 1);
    assert_int_equal(m.u.sample.seq, 2999);
    /* a gap of three steps */
    f = sensors((uint8_t)3002, truth);
    assert_int_equal(feed(&f, &m), 1);
    assert_int_equal(m.u.sample.seq, 3002);
}

static void path_word(int32_t chunk, int32_t word, ot_msg_t *m, int expect)
{
    uint8_t d[8];
    struct ot_can_path_data_t p = {
        .chunk = (uint16_t)chunk, .word = word, .counter = (uint8_t)(++counters[13] & 15u), .crc = 0
    };
    (void)ot_can_path_data_pack(d, &p, sizeof d);
    const ot_can_frame_t f = sealed(OT_CAN_PATH_DATA_FRAME_ID, 8u, d);
    assert_int_equal(feed(&f, m), expect);
}

static int upload(int32_t n, int skip_chunk, int corrupt_crc, ot_msg_t *m)
{
    uint32_t crc = OT_CAN_CRC32_INIT;
    const int32_t words = n * (int32_t)OT_CAN_WORDS_PER_SEGMENT;
    for (int32_t w = 0; w < words; w++) {
        crc = ot_can_crc32_word(crc, (uint32_t)(w == 0 ? 1000000 : w * 3));
    }
    uint8_t d[8];
    struct ot_can_path_begin_t b = { .n_segments = (uint8_t)n,
                                     .path_crc = OT_CAN_CRC32_FINAL(crc) ^ (uint32_t)corrupt_crc,
                                     .counter = (uint8_t)(++counters[12] & 15u),
                                     .crc = 0 };
    (void)ot_can_path_begin_pack(d, &b, sizeof d);
    ot_can_frame_t f = sealed(OT_CAN_PATH_BEGIN_FRAME_ID, 8u, d);
    assert_int_equal(feed(&f, m), 1);
    assert_int_equal(m->kind, OT_MSG_PATH_BEGIN);
    int segments = 0;
    for (int32_t w = 0; w < words; w++) {
        if (w == skip_chunk) {
            continue;
        }
        const int last = (w % (int32_t)OT_CAN_WORDS_PER_SEGMENT) == (int32_t)OT_CAN_WORDS_PER_SEGMENT - 1;
        const int expect = (skip_chunk >= 0 && w > skip_chunk) ? 0 : last;
        path_word(w, w == 0 ? 1000000 : w * 3, m, expect);
        if (expect) {
            assert_int_equal(m->kind, OT_MSG_PATH_SEGMENT);
            assert_int_equal(m->u.path_segment.index, segments);
            assert_int_equal(m->u.path_segment.coeff[2][5], (w)*3);
            segments++;
        }
    }
    struct ot_can_path_end_t e = { .n_chunks = (uint16_t)words,
                                   .counter = (uint8_t)(++counters[14] & 15u),
                                   .crc = 0 };
    (void)ot_can_path_end_pack(d, &e, sizeof d);
    f = sealed(OT_CAN_PATH_END_FRAME_ID, 4u, d);
    assert_int_equal(feed(&f, m), 1);
    assert_int_equal(m->kind, OT_MSG_PATH_END);
    return m->u.path_end.intact;
}

static void test_path_upload(void **state)
{
    (void)state;
    ot_msg_t m;
    assert_int_equal(upload(2, -1, 0, &m), 1);
    assert_int_equal(upload(2, 25, 0, &m), 0); /* a missing chunk */
    assert_int_equal(upload(2, -1, 1, &m), 0); /* a bad path CRC */
    assert_int_equal(upload(3, -1, 0, &m), 1);
}

static ot_can_frame_t session_frame(uint32_t announced, uint32_t sealed_under, uint8_t counter)
{
    struct ot_can_session_t s = { .session = announced, .counter = counter, .crc = 0 };
    ot_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = ot_can_id(NODE, OT_CAN_SESSION_FRAME_ID);
    f.len = OT_CAN_SESSION_LENGTH;
    (void)ot_can_session_pack(f.data, &s, sizeof f.data);
    ot_can_e2e_seal_session(&f, sealed_under);
    return f;
}

static void test_session_frame_is_sealed_under_the_session_it_announces(void **state)
{
    (void)state;
    ot_msg_t m;
    codec.session = 0x11111111u; /* the run so far */
    ot_can_frame_t f = session_frame(0x89ABCDEFu, 0x89ABCDEFu, 1u);
    assert_int_equal(f.len, 6);
    assert_int_equal(feed(&f, &m), 1);
    assert_int_equal(m.kind, OT_MSG_SESSION);
    assert_int_equal(m.u.session.session, 0x89ABCDEFu);
    assert_int_equal(m.session, 0x89ABCDEFu);
    assert_int_equal(codec.session, 0x11111111u); /* the protocol decides, not the codec */
    assert_int_equal(codec.refused, 0);
    /* Sealed under the run's session, or under none, it does not speak for the one it names. */
    f = session_frame(0x89ABCDEFu, 0x11111111u, 2u);
    assert_int_equal(feed(&f, &m), 0);
    f = session_frame(0x89ABCDEFu, 0u, 3u);
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_CRC], 2);
    /* one bit of the session changed: the CRC no longer holds */
    f = session_frame(0x89ABCDEFu, 0x89ABCDEFu, 4u);
    f.data[0] ^= 0x01u;
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_CRC], 3);
    /* a repeat is stale, a wrong length refused; session 0 (none) is announced like any other */
    f = session_frame(0x89ABCDEFu, 0x89ABCDEFu, 1u);
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_COUNTER], 1);
    f = session_frame(5u, 5u, 6u);
    f.len = 8;
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_LENGTH], 1);
    f = session_frame(0u, 0u, 7u);
    assert_int_equal(feed(&f, &m), 1);
    assert_int_equal(m.kind, OT_MSG_SESSION);
    assert_int_equal(m.u.session.session, 0u);
    assert_int_equal(codec.refused, 5);
}

static ot_can_frame_t fault_trigger(uint8_t kind, uint8_t counter)
{
    /* packed by hand: the generated pack would not refuse a kind outside the DBC's range */
    ot_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = ot_can_id(NODE, OT_CAN_FAULT_TRIGGER_FRAME_ID);
    f.len = OT_CAN_FAULT_TRIGGER_LENGTH;
    f.data[0] = kind;
    f.data[1] = (uint8_t)(counter & 0x0Fu);
    ot_can_e2e_seal_session(&f, codec.session);
    return f;
}

static void test_fault_trigger_and_fault_record(void **state)
{
    (void)state;
    ot_msg_t m;
    codec.session = 0x5EED0001u;
    uint8_t counter = 0;
    for (uint8_t kind = 0; kind < 10u; kind++) {
        ot_can_frame_t f = fault_trigger(kind, ++counter);
        const int in_range = (kind >= OT_MCU_FAULT_HARDFAULT) && (kind <= OT_MCU_FAULT_USAGEFAULT);
        assert_int_equal(feed(&f, &m), in_range);
        if (in_range) {
            assert_int_equal(m.kind, OT_MSG_FAULT_TRIGGER);
            assert_int_equal(m.u.fault_trigger.kind, kind);
        }
    }
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_RANGE], 6); /* 0, 1, 2, 7, 8, 9 */
    ot_can_frame_t f = fault_trigger(3u, ++counter);
    f.data[2] ^= 0x80u;
    assert_int_equal(feed(&f, &m), 0);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_CRC], 1);
    /* the link's own refusal of a decoded trigger counts like the codec's */
    ot_can_codec_refuse(&codec, OT_CAN_REFUSED_BOARD);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_BOARD], 1);
    assert_int_equal(codec.last_refusal, OT_CAN_REFUSED_BOARD);
    ot_can_codec_refuse(&codec, OT_CAN_REFUSED_REASONS); /* not a reason: nothing counted */
    assert_int_equal(codec.refused, 8);

    /* FAULT_RECORD: every field as the handler saw it, sealed under the session, counted on */
    ot_can_frame_t r;
    assert_int_equal(ot_can_encode_fault_record(&codec, OT_MCU_FAULT_BUSFAULT, 0x00008200u, 1u, &r), 1);
    assert_int_equal(r.id, ot_can_id(NODE, OT_CAN_FAULT_RECORD_FRAME_ID));
    assert_int_equal(r.len, 8);
    assert_true(ot_can_e2e_intact_session(&r, 0x5EED0001u));
    assert_false(ot_can_e2e_intact(&r));
    struct ot_can_fault_record_t got;
    assert_int_equal(ot_can_fault_record_unpack(&got, r.data, r.len), 0);
    assert_int_equal(got.kind, 5);
    assert_int_equal(got.cfsr, 0x00008200u);
    assert_int_equal(got.forced, 1);
    assert_int_equal(got.counter, 0);
    assert_int_equal(ot_can_encode_fault_record(&codec, OT_MCU_FAULT_HARDFAULT, 0xFFFFFFFFu, 0x40000000u, &r),
                     1);
    assert_int_equal(ot_can_fault_record_unpack(&got, r.data, r.len), 0);
    assert_int_equal(got.kind, 3);
    assert_int_equal(got.cfsr, 0xFFFFFFFFu);
    assert_int_equal(got.forced, 1); /* any nonzero FORCED word is the bit set */
    assert_int_equal(got.counter, 1);
    assert_int_equal(ot_can_encode_fault_record(&codec, OT_MCU_FAULT_USAGEFAULT, 0u, 0u, &r), 1);
    assert_int_equal(ot_can_fault_record_unpack(&got, r.data, r.len), 0);
    assert_int_equal(got.forced, 0);
    /* not an exception a fault handler records: nothing written */
    memset(&r, 0xA5, sizeof r);
    assert_int_equal(ot_can_encode_fault_record(&codec, 2u, 0u, 0u, &r), 0);
    assert_int_equal(ot_can_encode_fault_record(&codec, 7u, 0u, 0u, &r), 0);
    assert_int_equal(ot_can_encode_fault_record(&codec, 0x103u, 0u, 0u, &r), 0);
    assert_int_equal(r.len, 0xA5);
}

/* TEL_CLOCK: the path clock's lag on every tenth step beside the other slow frames, in us,
 * clamped to its 32 bits at either end. */
static void test_slow_telemetry_carries_the_clock_lag(void **state)
{
    (void)state;
    static const struct {
        int64_t lag_us;
        uint32_t expect;
    } cases[] = { { 0, 0u },
                  { 140273960, 140273960u },
                  { -5, 0u },
                  { (int64_t)UINT32_MAX, UINT32_MAX },
                  { (int64_t)UINT32_MAX + 1, UINT32_MAX },
                  { INT64_MAX, UINT32_MAX } };
    ot_msg_telemetry_t t;
    memset(&t, 0, sizeof t);
    ot_can_frame_t f[OT_CAN_TELEMETRY_FRAMES_MAX];
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        t.seq = 70010 + 10 * (int32_t)i; /* a slow step past 16 bits */
        t.path_lag_us = cases[i].lag_us;
        assert_int_equal(ot_can_encode_telemetry(&codec, &t, f), OT_CAN_TELEMETRY_FRAMES_MAX);
        assert_int_equal(f[3].id, ot_can_id(NODE, OT_CAN_TEL_CLOCK_FRAME_ID));
        assert_int_equal(f[3].len, 8);
        struct ot_can_tel_clock_t k;
        assert_int_equal(ot_can_tel_clock_unpack(&k, f[3].data, f[3].len), 0);
        assert_int_equal(k.lag, cases[i].expect);
        assert_int_equal(f[4].id, ot_can_id(NODE, OT_CAN_TEL_STEP_FRAME_ID));
    }
    t.seq = 70011; /* not a slow step: TEL_STEP alone */
    assert_int_equal(ot_can_encode_telemetry(&codec, &t, f), 1);
    assert_int_equal(f[0].id, ot_can_id(NODE, OT_CAN_TEL_STEP_FRAME_ID));
}

/* Every telemetry frame is sealed under the run's session, as the bench's frames are, and takes
 * the next value of one alive counter (bits 52-55): a frame of no session, or a repeated one,
 * is told from the run's. */
static void test_telemetry_frames_are_sealed_under_the_session_and_counted(void **state)
{
    (void)state;
    ot_can_codec_t c;
    ot_can_codec_init(&c, NODE, 10u, 1000u);
    c.session = 0x5EC0DE42u;
    ot_msg_telemetry_t t;
    memset(&t, 0, sizeof t);
    t.u_h[0] = 3 * OT_Q20_ONE; /* beyond Q1.10's +2: saturated */
    t.u_h[1] = -OT_Q20_ONE / 2;
    t.d.pose.x = 9 * OT_Q20_ONE; /* beyond Q3.14's 8 m: saturated */
    t.d.pose.y = OT_Q20_ONE / 4;
    ot_can_frame_t f[OT_CAN_TELEMETRY_FRAMES_MAX];
    unsigned expect_counter = 0u;
    for (int32_t seq = 0; seq < 40; seq++) {
        t.seq = seq;
        const unsigned n = ot_can_encode_telemetry(&c, &t, f);
        assert_int_equal(n, (seq % 10 == 0) ? OT_CAN_TELEMETRY_FRAMES_MAX : 1u);
        for (unsigned i = 0; i < n; i++) {
            assert_int_equal(f[i].len, 8);
            assert_true(ot_can_e2e_intact_session(&f[i], c.session));
            /* sealed under the session: the CRC folds it in (ot_can_e2e.h) */
            assert_int_equal(f[i].data[7], ot_can_crc8_session(c.session, f[i].id, f[i].data, 7u));
            assert_int_equal((f[i].data[6] >> 4) & 0x0Fu, expect_counter);
            expect_counter = (expect_counter + 1u) & 0x0Fu;
        }
        if (seq == 0) {
            struct ot_can_tel_desired_t d;
            assert_int_equal(ot_can_tel_desired_unpack(&d, f[0].data, f[0].len), 0);
            assert_int_equal(d.x, 131071); /* Q3.14's largest */
            assert_int_equal(d.y, 4096);   /* 0.25 m */
        }
        struct ot_can_tel_step_t s;
        assert_int_equal(ot_can_tel_step_unpack(&s, f[n - 1u].data, f[n - 1u].len), 0);
        assert_int_equal(s.u_h0, 2047); /* Q1.10's largest */
        assert_int_equal(s.u_h1, -512);
    }
}

static void test_receive_ids_are_exactly_the_frames_the_decoder_takes(void **state)
{
    (void)state;
    uint16_t ids[OT_CAN_RECEIVE_IDS_MAX];
    ot_can_codec_init(&codec, 9u, 10u, 1000u);
    const unsigned n = ot_can_codec_receive_ids(&codec, ids, OT_CAN_RECEIVE_IDS_MAX);
    assert_int_equal(n, 17); /* STOP ARM SENSORS BENCH_ALIVE TICK CONFIG_A..D PATH_* SESSION FAULT_TRIGGER
                                PLAN_* */
    for (unsigned k = 0; k < n; k++) {
        assert_int_equal(ot_can_node_of(ids[k]), 9);
        if (k > 0u) {
            assert_true(ids[k] > ids[k - 1u]); /* in command order, each once */
        }
    }
    /* every command of the node: listed exactly when the decoder does not refuse its identifier */
    for (uint16_t cmd = 0; cmd <= OT_CAN_CMD_MASK; cmd++) {
        ot_can_frame_t f = { .id = ot_can_id(9u, cmd), .len = 0, .data = { 0 } };
        ot_msg_t m;
        const uint32_t before = codec.refused_by[OT_CAN_REFUSED_ID];
        (void)ot_can_decode(&codec, &f, &m);
        int listed = 0;
        for (unsigned k = 0; k < n; k++) {
            listed |= (ids[k] == f.id);
        }
        assert_int_equal(listed, codec.refused_by[OT_CAN_REFUSED_ID] == before);
    }
    assert_int_equal(ot_can_codec_receive_ids(&codec, ids, 3u), 3); /* never past cap */
    assert_int_equal(ids[2], ot_can_id(9u, OT_CAN_SENSORS_FRAME_ID));
}

static void test_random_inputs_never_crash(void **state)
{
    (void)state;
    uint64_t seed = 0x1234567u;
    ot_slcan_parser_t p;
    ot_slcan_init(&p);
    ot_can_frame_t f;
    ot_msg_t m;
    unsigned frames = 0, decoded = 0;
    /* 10^6 lines: well-formed frames, then each mutated, cut, extended or replaced by noise. */
    for (unsigned k = 0; k < 1000000u; k++) {
        const uint64_t r = t_rand_u64(&seed);
        ot_can_frame_t g = { .id = (uint16_t)(r & 0x7FFu), .len = (uint8_t)((r >> 11) % 9u), .data = { 0 } };
        memcpy(g.data, &seed, 8);
        char line[64];
        size_t n = ot_slcan_format(&g, line, sizeof line);
        switch ((r >> 16) % 6u) {
        case 0:
            break;
        case 1:
            line[(r >> 24) % n] = (char)(r >> 32);
            break; /* one byte changed */
        case 2:
            n = (size_t)((r >> 24) % n);
            line[n++] = '\r';
            break; /* cut short */
        case 3:
            line[n - 1u] = (char)(r >> 32);
            line[n++] = 'A';
            line[n++] = '\r';
            break;
        case 4:
            for (size_t i = 0; i + 1u < n; i++) {
                line[i] = (char)(t_rand_u64(&seed) >> 7);
            }
            break;
        default:
            line[0] = "TrRdDbBxOCS"[(r >> 24) % 11u];
            break;
        }
        for (size_t i = 0; i < n; i++) {
            if (ot_slcan_feed(&p, (uint8_t)line[i], &f) == OT_SLCAN_FRAME) {
                assert_true(f.id <= OT_CAN_ID_MAX && f.len <= 8u);
                frames++;
            }
        }
    }
    for (unsigned k = 0; k < 1000000u; k++) {
        const uint64_t r = t_rand_u64(&seed);
        const uint64_t r2 = t_rand_u64(&seed);
        memset(&f, 0, sizeof f);
        f.id = (uint16_t)((r & 1u) ? ot_can_id(NODE, (uint16_t)(r >> 1)) : (r >> 1) & 0xFFFFu);
        f.len = (uint8_t)((r >> 20) % 12u);
        memcpy(f.data, &r2, 8);
        if ((r >> 40) & 1u) {
            ot_can_e2e_seal(&f); /* half of them pass the CRC */
        }
        if (ot_can_decode(&codec, &f, &m)) {
            /* sealed under the run's session (0 here), or a SESSION under the one it announces */
            assert_true(
                ot_can_e2e_intact(&f)
                || ((m.kind == OT_MSG_SESSION) && ot_can_e2e_intact_session(&f, (uint32_t)m.session)));
            decoded++;
        }
    }
    assert_true(frames > 100000u); /* the streams did reach the frame parser */
    assert_true(decoded > 1000u);  /* and the decoder's accepting paths */
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_crc_check_values),
        cmocka_unit_test(test_slcan_lines),
        cmocka_unit_test_setup(test_refusals, setup),
        cmocka_unit_test_setup(test_session_is_in_every_crc, setup),
        cmocka_unit_test_setup(test_ticks_carry_the_time_across_lost_samples, setup),
        cmocka_unit_test_setup(test_configuration_is_armed_whole, setup),
        cmocka_unit_test_setup(test_every_run_option_reaches_the_configuration, setup),
        cmocka_unit_test_setup(test_counters_extend_over_their_wrap, setup),
        cmocka_unit_test_setup(test_path_upload, setup),
        cmocka_unit_test_setup(test_session_frame_is_sealed_under_the_session_it_announces, setup),
        cmocka_unit_test_setup(test_fault_trigger_and_fault_record, setup),
        cmocka_unit_test(test_telemetry_frames_are_sealed_under_the_session_and_counted),
        cmocka_unit_test_setup(test_slow_telemetry_carries_the_clock_lag, setup),
        cmocka_unit_test_setup(test_receive_ids_are_exactly_the_frames_the_decoder_takes, setup),
        cmocka_unit_test_setup(test_random_inputs_never_crash, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
