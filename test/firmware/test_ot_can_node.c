/* test_ot_can_node.c: what every CAN link keeps for its node (ot_can_node.h): HEARTBEAT's state
 * through a run (idle, configured, running, stopped, failsafe), the heartbeat owed after a stop,
 * a trip and a command that answers no sample, the link-refused flag raised once per new refusal,
 * and the timed heartbeat on any clock, backwards and at the ends of its range. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_can.h"
#include "ot_can_e2e.h"
#include "ot_can_node.h"
#include "ot_protocol.h"

static ot_can_node_t node;
static ot_can_codec_t codec;

static int setup(void **state)
{
    (void)state;
    ot_can_node_init(&node);
    ot_can_codec_init(&codec, 3u, 10u, 1000u);
    codec.session = 0x0BADCAFEu;
    return 0;
}

static ot_msg_t msg(ot_msg_kind_t kind)
{
    ot_msg_t m;
    memset(&m, 0, sizeof m);
    m.kind = kind;
    return m;
}

/* The heartbeat the node would send now, unpacked after its CRC is checked. */
static struct ot_can_heartbeat_t heartbeat(void)
{
    ot_can_frame_t f;
    ot_can_node_heartbeat(&node, &codec, &f);
    assert_int_equal(f.id, ot_can_id(3u, OT_CAN_HEARTBEAT_FRAME_ID));
    assert_true(ot_can_e2e_intact_session(&f, 0x0BADCAFEu));
    struct ot_can_heartbeat_t h;
    assert_int_equal(ot_can_heartbeat_unpack(&h, f.data, f.len), 0);
    return h;
}

static ot_msg_bridges_t bridges(int32_t seq, uint32_t status)
{
    ot_msg_bridges_t b;
    memset(&b, 0, sizeof b);
    b.seq = seq;
    b.status = status;
    return b;
}

static ot_msg_telemetry_t telemetry(uint32_t status)
{
    ot_msg_telemetry_t t;
    memset(&t, 0, sizeof t);
    t.status = status;
    return t;
}

static void test_state_follows_the_run(void **state)
{
    (void)state;
    assert_int_equal(heartbeat().state, OT_CAN_STATE_IDLE);
    static const ot_msg_kind_t quiet[] = { OT_MSG_NONE,         OT_MSG_HEARTBEAT,  OT_MSG_TICK,
                                           OT_MSG_SESSION,      OT_MSG_PATH_BEGIN, OT_MSG_PATH_END,
                                           OT_MSG_FAULT_TRIGGER };
    for (unsigned k = 0; k < sizeof quiet / sizeof quiet[0]; k++) {
        assert_int_equal(ot_can_node_note(&node, &(ot_msg_t){ .kind = quiet[k] }), 0);
        assert_int_equal(heartbeat().state, OT_CAN_STATE_IDLE); /* none moves the state */
    }
    ot_msg_t m = msg(OT_MSG_CONFIG);
    assert_int_equal(ot_can_node_note(&node, &m), 0);
    assert_int_equal(heartbeat().state, OT_CAN_STATE_CONFIGURED);
    m = msg(OT_MSG_SAMPLE);
    assert_int_equal(ot_can_node_note(&node, &m), 0);
    assert_int_equal(heartbeat().state, OT_CAN_STATE_RUNNING);
    m = msg(OT_MSG_STOP);
    assert_int_equal(ot_can_node_note(&node, &m), 1); /* the bench hears of the stop at once */
    assert_int_equal(heartbeat().state, OT_CAN_STATE_STOPPED);
    m = msg(OT_MSG_CONFIG); /* the next run */
    assert_int_equal(ot_can_node_note(&node, &m), 0);
    assert_int_equal(heartbeat().state, OT_CAN_STATE_CONFIGURED);
}

static void test_a_trip_and_an_unsolicited_command_are_followed_by_a_heartbeat(void **state)
{
    (void)state;
    ot_msg_t m = msg(OT_MSG_SAMPLE);
    (void)ot_can_node_note(&node, &m);
    ot_msg_bridges_t b = bridges(7, OT_STATUS_ROBUST);
    assert_int_equal(ot_can_node_bridges(&node, &b), 0);
    struct ot_can_heartbeat_t h = heartbeat();
    assert_int_equal(h.state, OT_CAN_STATE_RUNNING);
    assert_int_equal(h.status, OT_STATUS_ROBUST);
    /* a clock tick's answer has no TEL_STEP: its status follows in a heartbeat */
    b = bridges(OT_ACTUATORS_UNSOLICITED_SEQ, OT_STATUS_ROBUST);
    assert_int_equal(ot_can_node_bridges(&node, &b), 1);
    /* the trip: once, with the state the bench reads as "failsafe" and the cause in status */
    const uint32_t tripped = OT_STATUS_FAILSAFE | OT_STATUS_FAULT_LINK | OT_STATUS_DISARMED;
    b = bridges(8, tripped);
    assert_int_equal(ot_can_node_bridges(&node, &b), 1);
    h = heartbeat();
    assert_int_equal(h.state, OT_CAN_STATE_FAILSAFE);
    assert_int_equal(h.status, (uint16_t)tripped);
    b = bridges(9, tripped);
    assert_int_equal(ot_can_node_bridges(&node, &b), 0); /* still tripped: nothing new */
    ot_msg_telemetry_t t = telemetry(tripped);
    assert_int_equal(ot_can_node_telemetry(&node, &t, 0u), 0);
    /* re-armed: the state is the run's again; a timer board's tick shows a trip in its
     * telemetry first (it sends no bridge command), and that too is followed by a heartbeat */
    t = telemetry(OT_STATUS_ROBUST);
    assert_int_equal(ot_can_node_telemetry(&node, &t, 0u), 0);
    assert_int_equal(heartbeat().state, OT_CAN_STATE_RUNNING);
    t = telemetry(OT_STATUS_FAILSAFE | OT_STATUS_FAULT_STALL);
    assert_int_equal(ot_can_node_telemetry(&node, &t, 0u), 1);
    h = heartbeat();
    assert_int_equal(h.state, OT_CAN_STATE_FAILSAFE);
    assert_int_equal(h.status, (uint16_t)(OT_STATUS_FAILSAFE | OT_STATUS_FAULT_STALL)); /* 16 bits */
}

static void test_link_refused_is_flagged_once_per_new_refusal(void **state)
{
    (void)state;
    ot_msg_telemetry_t t = telemetry(OT_STATUS_ROBUST);
    (void)ot_can_node_telemetry(&node, &t, 0u);
    assert_int_equal(t.status, OT_STATUS_ROBUST);
    t = telemetry(OT_STATUS_ROBUST);
    (void)ot_can_node_telemetry(&node, &t, 3u); /* three refused since */
    assert_int_equal(t.status, OT_STATUS_ROBUST | OT_STATUS_LINK_REFUSED);
    assert_int_equal(heartbeat().status, OT_STATUS_ROBUST | OT_STATUS_LINK_REFUSED);
    t = telemetry(OT_STATUS_ROBUST);
    (void)ot_can_node_telemetry(&node, &t, 3u); /* none new */
    assert_int_equal(t.status, OT_STATUS_ROBUST);
    t = telemetry(0u);
    (void)ot_can_node_telemetry(&node, &t, 0u); /* a counter that wrapped is still a change */
    assert_int_equal(t.status, OT_STATUS_LINK_REFUSED);
}

static void test_timed_heartbeat_on_any_clock(void **state)
{
    (void)state;
    assert_int_equal(ot_can_node_heartbeat_due(&node, 0), 0);
    assert_int_equal(ot_can_node_heartbeat_due(&node, OT_CAN_HEARTBEAT_US - 1), 0);
    assert_int_equal(ot_can_node_heartbeat_due(&node, OT_CAN_HEARTBEAT_US), 1);
    assert_int_equal(ot_can_node_heartbeat_due(&node, OT_CAN_HEARTBEAT_US), 0);
    assert_int_equal(ot_can_node_heartbeat_due(&node, 150000), 0);
    assert_int_equal(ot_can_node_heartbeat_due(&node, 10000), 0); /* an older sample's time */
    assert_int_equal(ot_can_node_heartbeat_due(&node, 199999), 0);
    assert_int_equal(ot_can_node_heartbeat_due(&node, 200000), 1);
    assert_int_equal(ot_can_node_heartbeat_due(&node, 10 * OT_CAN_HEARTBEAT_US), 1); /* a gap: one */
    assert_int_equal(ot_can_node_heartbeat_due(&node, 10 * OT_CAN_HEARTBEAT_US + 1), 0);
    /* the ends of the range, as a hostile sample's time could be: no overflow, and the rule holds */
    ot_can_node_init(&node);
    assert_int_equal(ot_can_node_heartbeat_due(&node, INT64_MIN), 0);
    assert_int_equal(ot_can_node_heartbeat_due(&node, INT64_MAX), 1);
    assert_int_equal(ot_can_node_heartbeat_due(&node, INT64_MIN), 0);
    assert_int_equal(ot_can_node_heartbeat_due(&node, INT64_MAX), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup(test_state_follows_the_run, setup),
        cmocka_unit_test_setup(test_a_trip_and_an_unsolicited_command_are_followed_by_a_heartbeat, setup),
        cmocka_unit_test_setup(test_link_refused_is_flagged_once_per_new_refusal, setup),
        cmocka_unit_test_setup(test_timed_heartbeat_on_any_clock, setup),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
