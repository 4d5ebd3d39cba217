/* ot_safety.c: the safety supervisor, shared by every board and link. */
#include "ot_safety.h"

#include "ot_verify.h"

ot_err_t ot_safety_init(ot_safety_t *s, const ot_safety_config_t *cfg)
{
    OT_VERIFY_PTR(s);
    OT_VERIFY_PTR(cfg);
    OT_VERIFY((cfg->safe_state == OT_SAFE_COAST) || (cfg->safe_state == OT_SAFE_BRAKE)
                  || (cfg->safe_state == OT_SAFE_HOLD),
              OT_ERR_ARG);
    OT_VERIFY(cfg->track_error_limit >= 0, OT_ERR_ARG);
    s->cfg = *cfg;
    ot_safety_rearm(s);
    return OT_OK;
}

void ot_safety_rearm(ot_safety_t *s)
{
    s->tripped = 0u;
    s->watching = 0u;
    s->on_path = 0u;
    s->last_contact_us = 0u;
    s->trip_us = 0u;
    for (unsigned i = 0; i < 3u; i++) {
        s->still_us[i] = 0u;
    }
    s->hold.x = 0;
    s->hold.y = 0;
    s->hold.th = 0;
}

void ot_safety_contact(ot_safety_t *s, uint64_t now_us)
{
    s->last_contact_us = now_us;
    s->watching = 1u;
}

void ot_safety_trip(ot_safety_t *s, uint32_t cause, uint64_t now_us, const ot_pose_q_t *pose)
{
    if (s->tripped == 0u) {
        s->trip_us = now_us;
        s->hold = *pose;
    }
    s->tripped |= cause & OT_STATUS_FAULT_MASK;
}

int ot_safety_poll(ot_safety_t *s, uint64_t now_us, const ot_pose_q_t *pose)
{
    if (!s->watching || (s->cfg.link_timeout_us == 0u) || ((s->tripped & OT_STATUS_FAULT_LINK) != 0u)) {
        return 0;
    }
    /* Unsigned difference: a board clock that wrapped still gives the elapsed time. */
    if ((now_us - s->last_contact_us) < (uint64_t)s->cfg.link_timeout_us) {
        return 0;
    }
    ot_safety_trip(s, OT_STATUS_FAULT_LINK, now_us, pose);
    return 1;
}

static q11_20_t mag_q20(q11_20_t v)
{
    return (v == INT32_MIN) ? INT32_MAX : ((v < 0) ? -v : v);
}

uint32_t ot_safety_check_step(ot_safety_t *s, uint32_t sat, const int32_t step[3], const q11_20_t e[3],
                              uint32_t period_us, uint64_t now_us, const ot_pose_q_t *pose)
{
    uint32_t cause = 0u;
    static const uint32_t sat_bit[3] = { OT_STATUS_SAT_U1, OT_STATUS_SAT_U2, OT_STATUS_SAT_U3 };
    for (unsigned i = 0; i < 3u; i++) {
        const uint32_t moved = (step[i] < 0) ? (uint32_t)0 - (uint32_t)step[i] : (uint32_t)step[i];
        if (((sat & sat_bit[i]) != 0u) && (moved <= s->cfg.stall_max_counts)) {
            /* Saturating add: a wheel stalled for over an hour stays stalled. */
            s->still_us[i] =
                (s->still_us[i] > UINT32_MAX - period_us) ? UINT32_MAX : s->still_us[i] + period_us;
        } else {
            s->still_us[i] = 0u;
        }
        if ((s->cfg.stall_time_us != 0u) && (s->still_us[i] >= s->cfg.stall_time_us)) {
            cause |= OT_STATUS_FAULT_STALL;
        }
    }
    if (s->cfg.track_error_limit > 0) {
        const int beyond =
            (mag_q20(e[0]) > s->cfg.track_error_limit) || (mag_q20(e[1]) > s->cfg.track_error_limit);
        /* The start may lie off the path: the bound applies once the robot has reached it. */
        if (!beyond) {
            s->on_path = 1u;
        } else if (s->on_path) {
            cause |= OT_STATUS_FAULT_TRACKING;
        }
    }
    const uint32_t fresh = cause & ~s->tripped;
    if (cause != 0u) {
        ot_safety_trip(s, cause, now_us, pose);
    }
    return fresh;
}

int ot_safety_holding(const ot_safety_t *s)
{
    return (s->tripped != 0u) && (s->cfg.safe_state == OT_SAFE_HOLD)
           && ((s->tripped & ~OT_SAFETY_HOLDABLE) == 0u);
}

void ot_safety_bridges(const ot_safety_t *s, uint32_t pwm_period, ot_bridges_t *b)
{
    /* Hold falls back to brake when the law cannot act: the sensors are not believed. */
    const uint32_t compare = (s->cfg.safe_state == OT_SAFE_COAST) ? 0u : pwm_period;
    for (unsigned i = 0; i < 3u; i++) {
        b->compare[i] = compare;
        b->direction[i] = 0;
    }
}
