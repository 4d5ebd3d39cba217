/* ot_proto.c: the protocol layer, written once for every link. */
#include "ot_proto.h"

#include "ot_board.h"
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
    p->have_last = 0;
    p->last_seq = 0;
    return OT_OK;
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
}

static int same_config(const ot_msg_config_t *a, const ot_msg_config_t *b)
{
    return (a->tag == b->tag) && (a->steps == b->steps) && (a->robust == b->robust)
           && (a->trajectory == b->trajectory) && (a->t0_us == b->t0_us) && (a->start_us == b->start_us)
           && (a->u_limit == b->u_limit) && (a->x0.x == b->x0.x) && (a->x0.y == b->x0.y)
           && (a->x0.th == b->x0.th);
}

static void on_config(ot_proto_t *p, const ot_msg_config_t *m)
{
    if (p->have_config && same_config(m, &p->last_config)) {
        return; /* the bench repeats its configuration until the run starts */
    }
    p->last_config = *m;
    p->have_config = 1;
    ot_app_config_t cfg;
    ot_proto_config_to_app(m, &cfg);
    ot_app_configure(p->app, &cfg);
    p->have_last = 0;
}

static void on_path_begin(ot_proto_t *p, const ot_msg_path_begin_t *m)
{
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
    if (p->app->configured && (p->app->config.trajectory == OT_TRAJ_PATH)) {
        p->have_last = 0; /* a repeated sample is computed afresh with the new path */
    }
}

static void on_sample(ot_proto_t *p, const ot_msg_sample_t *s)
{
    if (!p->app->configured) {
        return; /* nothing to answer before a configuration */
    }
    if (p->have_last && (s->seq == p->last_seq)) {
        /* The plant asked again (a reply was lost): answer identically, compute nothing. */
        ot_link_send_bridges(&p->last_cmd);
        ot_link_send_telemetry(&p->last_tel);
        return;
    }
    if (p->have_last && (s->seq < p->last_seq)) {
        return; /* stale */
    }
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
    p->have_last = 1;
    ot_link_send_bridges(&p->last_cmd);
    ot_link_send_telemetry(&p->last_tel);
}

ot_proto_result_t ot_proto_handle(ot_proto_t *p, const ot_msg_t *m)
{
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
    case OT_MSG_SAMPLE:
        on_sample(p, &m->u.sample);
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
