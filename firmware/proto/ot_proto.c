/* ot_proto.c: the protocol layer, written once for every link. */
#include "ot_proto.h"

#include "ot_board.h"
#include "ot_facts.h"
#include "ot_link.h"
#include "ot_trig.h"
#include "ot_verify.h"

ot_err_t ot_proto_init(ot_proto_t *p, ot_app_t *app)
{
    OT_VERIFY_PTR(p);
    OT_VERIFY_PTR(app);
    p->app = app;
    p->have_config = 0;
    p->staging = 0;
    p->staged_bad = 0;
    p->staged_n = 0;
    p->staged_next = 0;
    ot_path_clear(&p->staged);
    ot_plan_clear(&p->plan_staged);
    p->plan_n = 0;
    p->plan_next = 0;
    p->plan_staging = 0;
    p->plan_bad = 0;
    p->have_last = 0;
    p->last_seq = 0;
    p->last_utime_us = 0;
    p->session = 0u;
    p->session_pinned = 0;
    p->have_session = 0;
    p->foreign = 0u;
    p->stale = 0u;
    p->foreign_since = 0;
    p->configurations = 0u;
    p->heartbeat_contact = 0;
    p->samples_refused = 0;
    return OT_OK;
}

void ot_proto_set_session(ot_proto_t *p, uint64_t session)
{
    p->session = session;
    p->session_pinned = 1;
    p->have_session = 1;
}

static void count_foreign(ot_proto_t *p)
{
    p->foreign = (p->foreign < UINT32_MAX) ? (p->foreign + 1u) : p->foreign;
    p->foreign_since = 1;
}

/* Live: the last reply drove the bridges. Only then is a change of configuration or path refused. */
static int live(const ot_proto_t *p)
{
    return p->have_last && ((p->last_cmd.status & OT_STATUS_DISARMED) == 0u);
}

void ot_proto_config_to_app(const ot_msg_config_t *m, ot_app_config_t *cfg)
{
    cfg->robust = (m->robust != 0) ? 1u : 0u;
    cfg->trajectory = m->trajectory; /* the core refuses an unknown code */
    cfg->t0_us = m->t0_us;
    cfg->start_us = m->start_us;
    cfg->u_limit = m->u_limit; /* the core refuses a limit outside (0, 2047] */
    cfg->x0.x = m->x0.x;
    cfg->x0.y = m->x0.y;
    cfg->x0.th = ot_wrap_q28(m->x0.th);
    cfg->options_refused = (uint8_t)ot_run_options_to_app(&m->options, &cfg->options);
}

static int same_config(const ot_msg_config_t *a, const ot_msg_config_t *b)
{
    return (a->tag == b->tag) && (a->steps == b->steps) && (a->robust == b->robust)
           && (a->trajectory == b->trajectory) && (a->t0_us == b->t0_us) && (a->start_us == b->start_us)
           && (a->u_limit == b->u_limit) && (a->x0.x == b->x0.x) && (a->x0.y == b->x0.y)
           && (a->x0.th == b->x0.th) && ot_run_options_same(&a->options, &b->options);
}

/* Each configuration of the run's session while disarmed is answered with the build's facts and
 * the timing plan it holds, which the bench checks against the board, the design and the plan it
 * was given before it starts the run; the bench repeats its configuration until then, so a lost
 * answer is sent again, and a plan that arrives later is reported with the next. */
static void send_facts(const ot_proto_t *p)
{
    ot_msg_facts_t f;
    ot_facts_get(&f);
    const ot_plan_t *plan = &p->app->plan;
    f.plan_knots = plan->n;
    f.plan_crc32 = (plan->n > 0u) ? ot_plan_crc32(plan) : 0u;
    f.plan_refused = p->app->plan_refused;
    ot_link_send_facts(&f);
}

static void on_config(ot_proto_t *p, const ot_msg_config_t *m)
{
    if (live(p)) {
        if (!(p->have_config && same_config(m, &p->last_config))) {
            count_foreign(p); /* a run is changed only while disarmed */
        }
        return;
    }
    send_facts(p);
    if (p->have_config && same_config(m, &p->last_config)) {
        return; /* the bench repeats its configuration until the run starts */
    }
    p->last_config = *m;
    p->have_config = 1;
    ot_app_config_t cfg;
    ot_proto_config_to_app(m, &cfg);
    ot_app_configure(p->app, &cfg);
    p->configurations++;
    p->have_last = 0;
}

static void on_path_begin(ot_proto_t *p, const ot_msg_path_begin_t *m)
{
    if (live(p)) {
        count_foreign(p); /* the path of a live run is not replaced */
        p->staging = 0;
        return;
    }
    ot_path_clear(&p->staged);
    p->staging = 1;
    p->staged_next = 0;
    p->staged_n = m->n_segments;
    /* An oversized or empty upload becomes an empty path, which a path run then refuses. */
    p->staged_bad = ((m->n_segments < 1) || (m->n_segments > (int32_t)OT_PATH_MAX_SEGMENTS)) ? 1u : 0u;
}

static void on_path_segment(ot_proto_t *p, const ot_msg_path_segment_t *m)
{
    if (!p->staging || p->staged_bad) {
        return;
    }
    if ((m->index != p->staged_next) || (m->index >= p->staged_n) || (m->duration_us < 0)
        || (m->duration_us > (int64_t)UINT32_MAX)) {
        p->staged_bad = 1;
        return;
    }
    ot_path_segment_t seg;
    seg.duration_us = (uint32_t)m->duration_us;
    for (unsigned k = 0; k < 3u; k++) {
        for (unsigned j = 0; j < OT_PATH_COEFFS; j++) {
            seg.coeff[k][j] = m->coeff[k][j];
        }
    }
    if (ot_path_append(&p->staged, &seg) != OT_OK) { /* the core checks duration and count */
        p->staged_bad = 1;
        return;
    }
    p->staged_next++;
}

static void on_path_end(ot_proto_t *p, const ot_msg_path_end_t *m)
{
    if (!p->staging) {
        return;
    }
    p->staging = 0;
    if (p->staged_bad || !m->intact || (p->staged_next != p->staged_n)) {
        ot_path_clear(&p->staged); /* all or nothing: a partial path is not the path */
    }
    ot_app_set_path(p->app, &p->staged);
    if (ot_app_runs_path(p->app)) {
        p->have_last = 0; /* a repeated sample is computed afresh with the new path */
    }
}

/* A timing plan, like a path: only while no run is live, in order, whole or not at all. */
static void on_plan_begin(ot_proto_t *p, const ot_msg_plan_begin_t *m)
{
    if (live(p)) {
        count_foreign(p); /* the timing of a live run is not replaced */
        p->plan_staging = 0;
        return;
    }
    ot_plan_clear(&p->plan_staged);
    p->plan_staging = 1;
    p->plan_next = 0;
    p->plan_n = m->n_knots;
    const int count_ok =
        (m->n_knots == 0) || ((m->n_knots >= 2) && (m->n_knots <= (int32_t)OT_PLAN_MAX_KNOTS));
    const int knot_ok =
        (m->n_knots == 0)
        || ((m->knot_us >= (int64_t)OT_PLAN_MIN_KNOT_US) && (m->knot_us <= (int64_t)OT_PLAN_MAX_KNOT_US));
    p->plan_bad = (count_ok && knot_ok) ? 0u : 1u;
    if (!p->plan_bad) {
        p->plan_staged.knot_us = (uint32_t)m->knot_us;
    }
}

static void on_plan_chunk(ot_proto_t *p, const ot_msg_plan_chunk_t *m)
{
    if (!p->plan_staging || p->plan_bad) {
        return;
    }
    if ((m->index != p->plan_next) || (m->count < 1u) || (m->count > OT_PLAN_CHUNK_RATES)
        || ((int64_t)m->index + (int64_t)m->count > (int64_t)p->plan_n)) {
        p->plan_bad = 1;
        return;
    }
    for (uint32_t k = 0; k < m->count; k++) {
        const int32_t r = m->rate[k];
        if ((r < 0) || (r > (int32_t)OT_PLAN_RATE_ONE)) {
            p->plan_bad = 1;
            return;
        }
        p->plan_staged.rate[(uint32_t)m->index + k] = (uint16_t)r;
    }
    p->plan_next += (int32_t)m->count;
}

static void on_plan_end(ot_proto_t *p, const ot_msg_plan_end_t *m)
{
    if (!p->plan_staging) {
        return;
    }
    p->plan_staging = 0;
    p->plan_staged.n = (uint32_t)((p->plan_bad || (p->plan_n < 0)) ? 0 : p->plan_n);
    if (p->plan_bad || !m->intact || (p->plan_next != p->plan_n)
        || (ot_plan_crc32(&p->plan_staged) != m->crc32)) {
        ot_app_refuse_plan(p->app); /* all or nothing: a damaged plan is no plan, and no run */
    } else {
        ot_app_set_plan(p->app, &p->plan_staged);
    }
    p->have_last = 0; /* a repeated sample is computed afresh with the new timing */
}

static int same_counters(const uint32_t a[3], const uint32_t b[3])
{
    return (a[0] == b[0]) && (a[1] == b[1]) && (a[2] == b[2]);
}

static void reply(ot_proto_t *p)
{
    if (p->foreign_since) {
        p->last_cmd.status |= OT_STATUS_FOREIGN;
        p->last_tel.status |= OT_STATUS_FOREIGN;
        p->foreign_since = 0;
    }
    ot_link_send_bridges(&p->last_cmd);
    ot_link_send_telemetry(&p->last_tel);
}

static void on_sample(ot_proto_t *p, const ot_msg_sample_t *s)
{
    if (!ot_app_configured(p->app)) {
        return; /* nothing to answer before a configuration */
    }
    if (p->have_last && (s->seq == p->last_seq)) {
        if (!same_counters(s->encoder, p->last_encoder)) {
            /* Two different samples for one step: someone else speaks for the plant. */
            count_foreign(p);
            ot_app_trip(p->app, OT_STATUS_FAULT_CONFLICT, ot_board_time_us());
            return;
        }
        /* The plant asked again (a reply was lost): answer identically, compute nothing. */
        ot_app_contact(p->app, ot_board_time_us());
        reply(p);
        return;
    }
    if (p->have_last && (s->seq < p->last_seq)) {
        p->stale = (p->stale < UINT32_MAX) ? (p->stale + 1u) : p->stale;
        return;
    }
    ot_board_time_follow(s->utime_us);
    ot_app_contact(p->app, ot_board_time_us());
    /* A skipped sample is reported but does not disarm: the counters are absolute. */
    const uint32_t seq_gap =
        (p->have_last && ((int64_t)s->seq != (int64_t)p->last_seq + 1)) ? OT_STATUS_ERR_SEQ : 0u;
    const ot_app_out_t *o = ot_app_step(p->app, s->encoder, s->utime_us);
    p->last_cmd = o->cmd;
    p->last_tel = o->tel;
    p->last_cmd.seq = s->seq;
    p->last_tel.seq = s->seq;
    p->last_cmd.status |= seq_gap;
    p->last_tel.status |= seq_gap;
    p->last_seq = s->seq;
    p->last_utime_us = s->utime_us;
    for (unsigned i = 0; i < 3u; i++) {
        p->last_encoder[i] = s->encoder[i];
    }
    p->have_last = 1;
    if ((p->last_config.steps > 0) && (s->seq >= p->last_config.steps - 1)) {
        ot_app_expect_silence(p->app); /* the run's last step: the silence until the stop */
    }
    reply(p);
}

/* The bridges as the board now drives them, as a command that answers no sample; a foreign
 * message since the last reply is reported in it, once. A repeat of the last sample still
 * gets its stored reply. */
static void send_unsolicited(ot_proto_t *p, int64_t utime_us)
{
    ot_msg_bridges_t cmd = *ot_app_command(p->app);
    cmd.seq = OT_ACTUATORS_UNSOLICITED_SEQ;
    cmd.utime_us = utime_us;
    if (p->foreign_since) {
        cmd.status |= OT_STATUS_FOREIGN;
        p->foreign_since = 0;
    }
    ot_link_send_bridges(&cmd);
}

/* A clock tick: the board's time moves on without a reading. The watchdog looks, and the
 * tick is answered with the bridges as the board now drives them, the safe state after a trip. */
static void on_tick(ot_proto_t *p, const ot_msg_tick_t *t)
{
    ot_board_time_follow(t->utime_us);
    (void)ot_app_poll(p->app, ot_board_time_us());
    send_unsolicited(p, t->utime_us);
}

void ot_proto_poll(ot_proto_t *p)
{
    ot_app_t *app = p->app;
    const uint64_t now = ot_board_time_us();
    const uint64_t since = now - ot_app_last_contact_us(app);
    if (!ot_app_poll(app, now)) {
        return;
    }
    /* The time the firmware's clock reached since the last sample, in the samples' time base;
     * saturated, since a sample's time is whatever the link delivered. */
    const int64_t later = (int64_t)((since > (uint64_t)INT32_MAX) ? (uint64_t)INT32_MAX : since);
    send_unsolicited(p, (p->last_utime_us > INT64_MAX - later) ? INT64_MAX : p->last_utime_us + later);
}

void ot_proto_set_own_counters(ot_proto_t *p, int counters)
{
    p->heartbeat_contact = counters ? 1u : 0u;
    p->samples_refused = counters ? 1u : 0u;
}

int ot_proto_refuses_samples(const ot_proto_t *p)
{
    return p->samples_refused ? 1 : 0;
}

void ot_proto_ticked(ot_proto_t *p, const ot_msg_bridges_t *cmd, int configured)
{
    p->last_cmd = *cmd;
    p->have_last = configured ? 1u : 0u;
}

uint32_t ot_proto_configurations(const ot_proto_t *p)
{
    return p->configurations;
}

/* The run's session becomes `session`; the link hears of a change, so a link whose frames carry
 * the session only in their CRCs (CAN) checks and seals the next ones with it. */
static void adopt_session(ot_proto_t *p, uint64_t session)
{
    const int changed = !p->have_session || (session != p->session);
    p->session = session;
    p->have_session = 1;
    if (changed) {
        ot_link_session(session);
    }
}

/* A session the bench announces (CAN's SESSION frame, for a board that cannot be told it in
 * advance): adopted by the rule a configuration's is, unpinned and while the run is not live;
 * another session is then foreign. The run's own session again changes nothing. */
static int on_session(ot_proto_t *p, uint64_t session)
{
    if (p->have_session && (session == p->session)) {
        return 1;
    }
    if (p->session_pinned || live(p)) {
        count_foreign(p);
        return 0;
    }
    adopt_session(p, session);
    return 1;
}

static int session_ok(ot_proto_t *p, const ot_msg_t *m)
{
    if (m->kind == OT_MSG_NONE) {
        return 1;
    }
    if (m->kind == OT_MSG_SESSION) {
        return on_session(p, m->u.session.session);
    }
    if (p->have_session) {
        if (m->session == p->session) {
            return 1;
        }
        /* Unpinned, a configuration while disarmed may open a new session (an MCU's re-arm). */
        if (!p->session_pinned && (m->kind == OT_MSG_CONFIG) && !live(p)) {
            adopt_session(p, m->session);
            return 1;
        }
        count_foreign(p);
        return 0;
    }
    if (m->kind == OT_MSG_CONFIG) {
        adopt_session(p, m->session);
        return 1;
    }
    return 1; /* no session yet: only a configuration can start a run, and it sets one */
}

ot_proto_result_t ot_proto_handle(ot_proto_t *p, const ot_msg_t *m)
{
    if (!session_ok(p, m)) {
        return OT_PROTO_CONTINUE;
    }
    switch (m->kind) {
    case OT_MSG_CONFIG:
        on_config(p, &m->u.config);
        break;
    case OT_MSG_PATH_BEGIN:
        on_path_begin(p, &m->u.path_begin);
        break;
    case OT_MSG_PATH_SEGMENT:
        on_path_segment(p, &m->u.path_segment);
        break;
    case OT_MSG_PATH_END:
        on_path_end(p, &m->u.path_end);
        break;
    case OT_MSG_PLAN_BEGIN:
        on_plan_begin(p, &m->u.plan_begin);
        break;
    case OT_MSG_PLAN_CHUNK:
        on_plan_chunk(p, &m->u.plan_chunk);
        break;
    case OT_MSG_PLAN_END:
        on_plan_end(p, &m->u.plan_end);
        break;
    case OT_MSG_SAMPLE:
        if (p->samples_refused) {
            count_foreign(p);
        } else {
            on_sample(p, &m->u.sample);
        }
        break;
    case OT_MSG_HEARTBEAT:
        if (p->heartbeat_contact) {
            ot_app_contact(p->app, ot_board_time_us());
        }
        break;
    case OT_MSG_TICK:
        if (p->samples_refused) {
            count_foreign(p);
        } else {
            on_tick(p, &m->u.tick);
        }
        break;
    case OT_MSG_STOP:
        ot_board_bridges_off();
        return OT_PROTO_STOP;
    case OT_MSG_NONE:
    default:
        break;
    }
    return OT_PROTO_CONTINUE;
}
