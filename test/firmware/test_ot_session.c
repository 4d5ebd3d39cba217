/* test_ot_session.c: how a board learns the run's session from the bench (OT_MSG_SESSION, CAN's
 * SESSION frame): adopted and passed down to the link while the run is not live, refused and
 * counted as foreign while it is live or when the port pinned the session; and end to end through
 * the CAN codec, whose CRCs then check the configuration under the adopted session. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_can.h"
#include "ot_can_codec.h"
#include "ot_can_e2e.h"
#include "ot_facts.h"
#include "ot_gains.h"
#include "ot_loop.h"
#include "ot_test_loop.h"
#include "ot_test_port.h"

static ot_loop_t loop;

static int setup(void **state)
{
    (void)state;
    return tl_init(&loop);
}

static void handle(const ot_msg_t m)
{
    assert_int_equal(ot_proto_handle(&loop.proto, &m), OT_PROTO_CONTINUE);
}

static ot_msg_t announce(uint64_t session)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_SESSION;
    m.session = session;
    m.u.session.session = session;
    return m;
}

static ot_msg_t config(uint64_t session)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_CONFIG;
    m.session = session;
    m.u.config.robust = 1;
    m.u.config.trajectory = OT_TRAJ_CIRCLE;
    m.u.config.t0_us = 150000000;
    m.u.config.u_limit = OT_Q20_ONE;
    m.u.config.steps = 1000;
    return m;
}

static ot_msg_t sample(uint64_t session, int32_t seq, uint32_t c0)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = OT_MSG_SAMPLE;
    m.session = session;
    m.u.sample.seq = seq;
    m.u.sample.utime_us = (int64_t)seq * 1000;
    m.u.sample.encoder[0] = c0;
    return m;
}

static void test_an_announced_session_is_adopted_while_disarmed(void **state)
{
    (void)state;
    handle(announce(0x1234u));
    assert_true(loop.proto.have_session);
    assert_int_equal(loop.proto.session, 0x1234u);
    assert_int_equal(tp.n_link_session, 1); /* the link checks the next frames under it */
    assert_int_equal(tp.link_session, 0x1234u);
    handle(announce(0x1234u)); /* the bench announces it before every configuration */
    assert_int_equal(tp.n_link_session, 1);
    handle(config(0x1234u));
    assert_true(loop.app.configured);
    /* configured, not yet live: the bench may still start another run */
    handle(announce(0x5678u));
    assert_int_equal(loop.proto.session, 0x5678u);
    assert_int_equal(tp.n_link_session, 2);
    assert_int_equal(tp.link_session, 0x5678u);
    handle(sample(0x1234u, 0, 0u)); /* the old run's sample is foreign now */
    assert_int_equal(tp.n_cmd, 0);
    handle(sample(0x5678u, 0, 0u));
    assert_int_equal(tp.n_cmd, 1);
    assert_int_equal(loop.proto.foreign, 1u);
    assert_true(tp.cmd[0].status & OT_STATUS_FOREIGN);
}

static void test_an_announced_session_is_refused_while_live(void **state)
{
    (void)state;
    handle(announce(0x77u));
    handle(config(0x77u));
    handle(sample(0x77u, 0, 0u));
    handle(sample(0x77u, 1, 3u));
    assert_int_equal(tp.n_cmd, 2);
    assert_false(tp.cmd[1].status & OT_STATUS_DISARMED); /* live */
    const int told = tp.n_link_session;
    handle(announce(0x88u)); /* a forger, or a second bench */
    assert_int_equal(loop.proto.session, 0x77u);
    assert_int_equal(tp.n_link_session, told);
    assert_int_equal(loop.proto.foreign, 1u);
    handle(announce(0x77u)); /* the run's own: not foreign */
    assert_int_equal(loop.proto.foreign, 1u);
    handle(sample(0x77u, 2, 6u));
    assert_int_equal(tp.n_cmd, 3);
    assert_true(tp.cmd[2].status & OT_STATUS_FOREIGN); /* reported once, on the next reply */
    handle(sample(0x77u, 3, 9u));
    assert_false(tp.cmd[3].status & OT_STATUS_FOREIGN);
    /* a second sender trips the supervisor: disarmed, the run may be replaced again */
    handle(sample(0x77u, 3, 10u));
    handle(sample(0x77u, 4, 12u));
    assert_true(tp.cmd[tp.n_cmd - 1].status & OT_STATUS_DISARMED);
    handle(announce(0x99u));
    assert_int_equal(loop.proto.session, 0x99u);
    assert_int_equal(tp.link_session, 0x99u);
}

static void test_a_pinned_session_is_never_replaced(void **state)
{
    (void)state;
    ot_proto_set_session(&loop.proto, 0xABCDu); /* the posix builds: from the environment */
    handle(announce(0xABCDu));
    assert_int_equal(loop.proto.foreign, 0u);
    assert_int_equal(tp.n_link_session, 0);
    handle(announce(0x1111u)); /* disarmed, but pinned: foreign */
    assert_int_equal(loop.proto.session, 0xABCDu);
    assert_int_equal(loop.proto.foreign, 1u);
    assert_int_equal(tp.n_link_session, 0);
    handle(config(0x1111u));
    assert_false(loop.app.configured);
    assert_int_equal(loop.proto.foreign, 2u);
    handle(config(0xABCDu));
    assert_true(loop.app.configured);
}

static ot_can_frame_t sealed(uint16_t cmd, unsigned len, const uint8_t *payload, uint32_t session)
{
    ot_can_frame_t f;
    memset(&f, 0, sizeof f);
    f.id = ot_can_id(1u, cmd);
    f.len = (uint8_t)len;
    memcpy(f.data, payload, len);
    ot_can_e2e_seal_session(&f, session);
    return f;
}

/* A frame through the codec to the protocol, as a CAN link passes them; the link then seals and
 * checks with the session the protocol passed down. */
static int deliver(ot_can_codec_t *c, const ot_can_frame_t *f)
{
    ot_msg_t m;
    if (!ot_can_decode(c, f, &m)) {
        return 0;
    }
    handle(m);
    if (tp.n_link_session > 0) {
        c->session = (uint32_t)tp.link_session;
    }
    return 1;
}

static int configure(ot_can_codec_t *c, uint32_t session, uint8_t counter)
{
    uint8_t d[8];
    int whole = 1;
    struct ot_can_config_a_t a = { .trajectory = 2, .robust = 1, .u_limit = 1 << 20, .counter = counter };
    (void)ot_can_config_a_pack(d, &a, sizeof d);
    ot_can_frame_t f = sealed(OT_CAN_CONFIG_A_FRAME_ID, 8u, d, session);
    (void)deliver(c, &f);
    struct ot_can_config_b_t b = { .t0 = 150000000u, .counter = counter };
    (void)ot_can_config_b_pack(d, &b, sizeof d);
    f = sealed(OT_CAN_CONFIG_B_FRAME_ID, 8u, d, session);
    (void)deliver(c, &f);
    struct ot_can_config_c_t cc = { .counter = counter };
    (void)ot_can_config_c_pack(d, &cc, sizeof d);
    f = sealed(OT_CAN_CONFIG_C_FRAME_ID, 8u, d, session);
    (void)deliver(c, &f);
    struct ot_can_config_d_t dd = { .tag = 5, .counter = counter };
    (void)ot_can_config_d_pack(d, &dd, sizeof d);
    f = sealed(OT_CAN_CONFIG_D_FRAME_ID, 8u, d, session);
    (void)deliver(c, &f);
    struct ot_can_arm_t arm = { .tag = 5, .counter = counter };
    (void)ot_can_arm_pack(d, &arm, sizeof d);
    f = sealed(OT_CAN_ARM_FRAME_ID, 4u, d, session);
    whole = deliver(c, &f);
    return whole;
}

static void test_a_session_frame_through_the_codec(void **state)
{
    (void)state;
    ot_can_codec_t codec;
    ot_can_codec_init(&codec, 1u, 10u, 1000u); /* an MCU image: session 0 from its start */
    /* the run's configuration, sealed under a session the board has not heard of: refused */
    assert_int_equal(configure(&codec, 0xC0FFEE01u, 1u), 0);
    assert_false(loop.app.configured);
    assert_int_equal(codec.refused_by[OT_CAN_REFUSED_CRC], 5);
    /* SESSION first, as the bench sends it: then the same configuration arms */
    uint8_t d[8];
    struct ot_can_session_t s = { .session = 0xC0FFEE01u, .counter = 1 };
    (void)ot_can_session_pack(d, &s, sizeof d);
    ot_can_frame_t f = sealed(OT_CAN_SESSION_FRAME_ID, 6u, d, 0xC0FFEE01u);
    assert_int_equal(deliver(&codec, &f), 1);
    assert_int_equal(codec.session, 0xC0FFEE01u);
    assert_int_equal(configure(&codec, 0xC0FFEE01u, 2u), 1);
    assert_true(loop.app.configured);
    assert_int_equal(loop.proto.session, 0xC0FFEE01u);
    /* its replies are sealed under it too, so the bench can check them */
    ot_can_frame_t out;
    ot_can_encode_bridges(&codec, &loop.app.out.cmd, 4096u, &out);
    assert_true(ot_can_e2e_intact_session(&out, 0xC0FFEE01u));
}

/* Each configuration of the run's session while disarmed is answered with the build's facts (a
 * lost answer is sent again with the bench's next repeat); none once the run is live. */
static void test_a_configuration_is_answered_with_the_build_s_facts_while_disarmed(void **state)
{
    (void)state;
    tp.pwm_period = 8400u;
    handle(announce(0x99u));
    assert_int_equal(tp.n_facts, 0);
    handle(config(0x99u));
    assert_int_equal(tp.n_facts, 1);
    assert_string_equal(tp.facts.board, "test");
    assert_int_equal(tp.facts.board_id, 0xafd071e5u); /* FNV-1a of "test", computed apart */
    assert_int_equal(tp.facts.pwm_period_counts, 8400u);
    assert_int_equal(tp.facts.control_period_us, ot_gains_compiled.control_period_us);
    assert_string_equal(tp.facts.robot_sha256, ot_gains_compiled.robot_sha256);
    handle(config(0x99u)); /* the bench's repeat */
    assert_int_equal(tp.n_facts, 2);
    handle(sample(0x99u, 0, 0u));
    handle(sample(0x99u, 1, 3u));
    assert_false(tp.cmd[1].status & OT_STATUS_DISARMED); /* live */
    handle(config(0x99u));
    handle(config(0x98u)); /* another session's: foreign while live */
    assert_int_equal(tp.n_facts, 2);
}

static void test_the_facts_hash_is_read_from_hex_digits_only(void **state)
{
    (void)state;
    assert_int_equal(ot_facts_sha32("254535f86d8d3129"), 0x254535f8u);
    assert_int_equal(ot_facts_sha32("0000000a"), 0x0000000au);
    assert_int_equal(ot_facts_sha32("2545"), 0u);     /* too short: it stops at the NUL */
    assert_int_equal(ot_facts_sha32("2545G5f8"), 0u); /* not hex */
    assert_int_equal(ot_facts_sha32("254535F8"), 0u); /* the header writes lower case */
    assert_int_equal(ot_facts_sha32(NULL), 0u);
    assert_int_equal(ot_facts_board_id(""), 0x811c9dc5u); /* FNV-1a's offset basis */
    assert_int_equal(ot_facts_board_id("posix"), 0x48e77808u);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_an_announced_session_is_adopted_while_disarmed, setup),
        cmocka_unit_test_setup(test_an_announced_session_is_refused_while_live, setup),
        cmocka_unit_test_setup(test_a_pinned_session_is_never_replaced, setup),
        cmocka_unit_test_setup(test_a_session_frame_through_the_codec, setup),
        cmocka_unit_test_setup(test_a_configuration_is_answered_with_the_build_s_facts_while_disarmed, setup),
        cmocka_unit_test_setup(test_the_facts_hash_is_read_from_hex_digits_only, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
