/* test_ot_odometry.c: counter wrap-around for 16- and 32-bit counters, straight-line and
 * pure-rotation motion against geometry, the error paths, and the update against the formula
 * it replaced, bit for bit. */
#include <string.h>

#include "ot_test_util.h"
#include "ot_fixed.h"
#include "ot_kinematics.h"
#include "ot_odometry.h"
#include "ot_trig.h"

static double m_per_count(void)
{
    return t_frac(*ot_gains_compiled.wheel_m_per_count, ot_gains_compiled.wheel_frac);
}

/* Counts per period that move the robot by body displacement d (m, m, rad) per period. */
static void counts_for(const double d[3], double c[3])
{
    for (int i = 0; i < 3; i++) {
        double v = 0;
        for (int j = 0; j < 3; j++) {
            v += t_m3(ot_gains_compiled.kin, ot_gains_compiled.kin_frac, i, j) * d[j];
        }
        c[i] = v / m_per_count();
    }
}

static void run_u32(ot_odom_t *o, uint32_t start, const int32_t step[3], int n)
{
    uint32_t c[3] = { start, start, start };
    assert_int_equal(ot_odom_update_u32(o, c), OT_OK);
    for (int k = 0; k < n; k++) {
        for (int i = 0; i < 3; i++) {
            c[i] += (uint32_t)step[i];
        } /* unsigned: wraps */
        assert_int_equal(ot_odom_update_u32(o, c), OT_OK);
    }
}

/* The update as it was written before it was made cheaper (int64 roundings, a division by 24 in
 * int64, the window's second product always formed), on the same state; the primitives it
 * calls have tests of their own against their old formulas. */
static int64_t ref_rshift_round_i64(int64_t x, unsigned s)
{
    const int64_t half = (int64_t)1 << (s - 1u);
    if (x > INT64_MAX - half) {
        x = INT64_MAX - half;
    }
    x += half;
    return (x < 0) ? ~(~x >> s) : (x >> s);
}

static int32_t ref_sat(int64_t x)
{
    return (x > INT32_MAX) ? INT32_MAX : ((x < INT32_MIN) ? INT32_MIN : (int32_t)x);
}

static int32_t ref_counter_delta(uint32_t now, uint32_t before, unsigned bits)
{
    const uint32_t mask = (bits >= 32u) ? 0xFFFFFFFFu : ((1u << bits) - 1u);
    const uint32_t d = (now - before) & mask;
    const uint32_t half = (bits >= 32u) ? 0x80000000u : (1u << (bits - 1u));
    if (d < half) {
        return (int32_t)d;
    }
    return -(int32_t)(mask - d) - 1;
}

static int32_t ref_travel_q32(const ot_gains_t *g, int32_t counts, int *ovf)
{
    int64_t p = (int64_t)counts * *g->wheel_m_per_count;
    if (g->wheel_frac >= 32u) {
        p = (g->wheel_frac > 32u) ? ref_rshift_round_i64(p, g->wheel_frac - 32u) : p;
    } else {
        const int64_t lim = (int64_t)1 << 38;
        p = (p > lim) ? lim : ((p < -lim) ? -lim : p);
        p *= (int64_t)1 << (32u - g->wheel_frac);
    }
    const int32_t t = ref_sat(p);
    if (ot_at_rail_i32(t)) {
        *ovf = 1;
    }
    return t;
}

static int64_t ref_clamp_pos(int64_t p, int *ovf)
{
    const int64_t lim = (int64_t)2047 << 32;
    if (p > lim) {
        *ovf = 1;
        return lim;
    }
    if (p < -lim) {
        *ovf = 1;
        return -lim;
    }
    return p;
}

static ot_err_t ref_integrate(ot_odom_t *o, const int32_t dcount[3])
{
    const ot_gains_t *g = o->g;
    const int64_t turns_per_rad_q32 = 683565276;
    int ovf = 0;
    int32_t ds[3];
    int32_t body[3];
    for (unsigned i = 0; i < 3u; i++) {
        ds[i] = ref_travel_q32(g, dcount[i], &ovf);
    }
    ot_mat3_vec_i32(g->kin_inv, g->kin_inv_frac, ds, body);
    for (unsigned i = 0; i < 3u; i++) {
        if (ot_at_rail_i32(body[i])) {
            ovf = 1;
        }
    }
    const int64_t dth = body[2];
    const int64_t dturn = dth * turns_per_rad_q32;
    const uint64_t mid = o->th_turn64 + (uint64_t)((dturn < 0) ? ~(~dturn >> 1) : (dturn >> 1));
    q1_30_t s;
    q1_30_t c;
    ot_sincos_turn_q30((uq0_32_t)(mid >> 32), &s, &c);
    const int64_t shrink = ref_rshift_round_i64(dth * dth, 32u) / 24;
    body[0] = (int32_t)(body[0] - ref_rshift_round_i64((int64_t)body[0] * shrink, 32u));
    body[1] = (int32_t)(body[1] - ref_rshift_round_i64((int64_t)body[1] * shrink, 32u));
    const int64_t bx = body[0];
    const int64_t by = body[1];
    const int32_t world0 = ref_sat(ref_rshift_round_i64(c * bx - s * by, 30u));
    const int32_t world1 = ref_sat(ref_rshift_round_i64(s * bx + c * by, 30u));
    o->x_q32 = ref_clamp_pos(o->x_q32 + world0, &ovf);
    o->y_q32 = ref_clamp_pos(o->y_q32 + world1, &ovf);
    o->th_turn64 += (uint64_t)dturn;
    for (unsigned i = 0; i < 3u; i++) {
        o->sum_q32[i] += (int64_t)ds[i] - o->hist_q32[o->head][i];
        o->hist_q32[o->head][i] = ds[i];
    }
    o->head = (uint8_t)((o->head + 1u) % o->window);
    int32_t sum32[3];
    q11_20_t wheel_v[3];
    for (unsigned i = 0; i < 3u; i++) {
        sum32[i] = ref_sat(o->sum_q32[i]);
        wheel_v[i] = ref_sat(ref_rshift_round_i64((int64_t)sum32[i] * o->rate_q16, 28u));
    }
    int32_t win_body[3];
    ot_mat3_vec_i32(g->kin_inv, g->kin_inv_frac, sum32, win_body);
    const int64_t half_turn32 = ref_rshift_round_i64((int64_t)win_body[2] * turns_per_rad_q32, 33u);
    const uq0_32_t th_c = (uq0_32_t)((o->th_turn64 >> 32) - (uint64_t)half_turn32);
    q11_20_t vb[3];
    ot_mat3_vec_i32(g->kin_inv, g->kin_inv_frac, wheel_v, vb);
    ot_sincos_turn_q30(th_c, &s, &c);
    const int64_t vx = vb[0];
    const int64_t vy = vb[1];
    o->vel[0] = ref_sat(ref_rshift_round_i64(c * vx - s * vy, 30u));
    o->vel[1] = ref_sat(ref_rshift_round_i64(s * vx + c * vy, 30u));
    o->vel[2] = vb[2];
    return ovf ? OT_ERR_OVERFLOW : OT_OK;
}

static ot_err_t ref_update(ot_odom_t *o, const uint32_t counts[3], unsigned bits)
{
    if (!o->primed) {
        for (unsigned i = 0; i < 3u; i++) {
            o->last[i] = counts[i];
        }
        o->primed = 1;
        return OT_OK;
    }
    int32_t d[3];
    for (unsigned i = 0; i < 3u; i++) {
        d[i] = ref_counter_delta(counts[i], o->last[i], bits);
        o->last[i] = counts[i];
    }
    return ref_integrate(o, d);
}

static int same_state(const ot_odom_t *a, const ot_odom_t *b)
{
    return (a->x_q32 == b->x_q32) && (a->y_q32 == b->y_q32) && (a->th_turn64 == b->th_turn64)
           && (memcmp(a->hist_q32, b->hist_q32, sizeof a->hist_q32) == 0)
           && (memcmp(a->sum_q32, b->sum_q32, sizeof a->sum_q32) == 0)
           && (memcmp(a->vel, b->vel, sizeof a->vel) == 0) && (memcmp(a->last, b->last, sizeof a->last) == 0)
           && (a->head == b->head) && (a->primed == b->primed);
}

/* Wheel counts per period of a random kind: still, slow, fast (near the 0.5 m a period that
 * saturates), turning in place, or arbitrary, each wheel of its own sign. */
static int32_t rand_step(uint64_t *rng, unsigned kind)
{
    const uint64_t r = t_rand_u64(rng);
    const int32_t sign = ((r >> 63) != 0u) ? -1 : 1;
    switch (kind % 5u) {
    case 0:
        return (int32_t)(r % 3u) - 1;
    case 1:
        return sign * (int32_t)(r % 200u);
    case 2:
        return sign * (int32_t)(30000u + r % 20000u);
    case 3:
        return sign * (int32_t)(r % 40000u);
    default:
        return ot_asr_i32(ot_i32_of_bits((uint32_t)r), (unsigned)((r >> 59) & 31u));
    }
}

static void test_update_matches_reference(void **state)
{
    (void)state;
    /* The compiled gains, and variants whose travel per count takes the other two branches of
     * the conversion (a format of 32 and one below 32 bits). */
    ot_gains_t gains[4];
    gains[0] = ot_gains_compiled;
    gains[1] = ot_gains_compiled;
    gains[1].wheel_frac = 32;
    static const int32_t per_count_q32 = 56000;
    gains[1].wheel_m_per_count = &per_count_q32;
    gains[2] = ot_gains_compiled;
    gains[2].wheel_frac = 24;
    static const int32_t per_count_q24 = 219;
    gains[2].wheel_m_per_count = &per_count_q24;
    /* An inverse kinematics entry beyond 2^30: the product that keeps the clamp. */
    static int32_t big_kin_inv[3][3];
    for (int i = 0; i < 9; i++) {
        big_kin_inv[i / 3][i % 3] = ot_gains_compiled.kin_inv[i / 3][i % 3];
    }
    big_kin_inv[1][1] = (1 << 30) + 12345;
    gains[3] = ot_gains_compiled;
    gains[3].kin_inv = (const int32_t(*)[3])big_kin_inv;
    uint64_t rng = 77;
    unsigned bad = 0;
    for (unsigned run = 0; run < 600u; run++) {
        const ot_gains_t *g = &gains[run % 4u];
        const uint8_t window = (uint8_t)(1u + (run / 3u) % OT_ODOM_WINDOW_MAX);
        const unsigned bits = ((run / 7u) % 3u == 0u) ? 16u : 32u;
        ot_odom_t a;
        assert_int_equal(ot_odom_init(&a, g, window), OT_OK);
        const ot_pose_q_t x0 = { (q11_20_t)(t_rand_u64(&rng) % (1u << 31)) - (1 << 30),
                                 (q11_20_t)(t_rand_u64(&rng) % (1u << 31)) - (1 << 30),
                                 (q3_28_t)(t_rand_u64(&rng) % 1686629712u) - 843314856 };
        ot_odom_reset(&a, (run % 4u == 0u) ? NULL : &x0);
        ot_odom_t b = a;
        uint32_t c[3] = { (uint32_t)t_rand_u64(&rng), (uint32_t)t_rand_u64(&rng),
                          (uint32_t)t_rand_u64(&rng) };
        const unsigned kind = (unsigned)(t_rand_u64(&rng) % 5u);
        for (unsigned k = 0; k < 400u; k++) {
            const unsigned kk = ((k % 50u) == 49u) ? (unsigned)(t_rand_u64(&rng) % 5u) : kind;
            for (int i = 0; i < 3; i++) {
                c[i] += (uint32_t)rand_step(&rng, kk);
            }
            ot_err_t ea;
            ot_err_t eb;
            if (bits == 16u) {
                const uint16_t c16[3] = { (uint16_t)c[0], (uint16_t)c[1], (uint16_t)c[2] };
                const uint32_t w[3] = { c16[0], c16[1], c16[2] };
                ea = ot_odom_update_u16(&a, c16);
                eb = ref_update(&b, w, 16u);
            } else {
                ea = ot_odom_update_u32(&a, c);
                eb = ref_update(&b, c, 32u);
            }
            bad += (ea != eb) || !same_state(&a, &b);
            /* The pose as the state's rounding formed it before. */
            ot_pose_q_t pa;
            ot_odom_pose_q20(&a, &pa);
            bad += (pa.x != (q11_20_t)ref_rshift_round_i64(b.x_q32, 12u))
                   || (pa.y != (q11_20_t)ref_rshift_round_i64(b.y_q32, 12u));
        }
    }
    assert_int_equal(bad, 0);
}

/* Inverse kinematics outside the contract, where the rounding's clamp does act: a row whose sum
 * with travels at the rails lands within 2^29 of INT64_MAX. The update must keep the clamped
 * product of ot_mat3_vec_i32 there, as before. */
static void test_kin_inv_clamp_corner(void **state)
{
    (void)state;
    static const int32_t one_q32 = 1; /* one count is 2^-32 m: travel = counts */
    static int32_t kin_inv[3][3];
    for (int i = 0; i < 9; i++) {
        kin_inv[i / 3][i % 3] = ot_gains_compiled.kin_inv[i / 3][i % 3];
    }
    kin_inv[0][0] = INT32_MIN;
    kin_inv[0][1] = INT32_MAX;
    kin_inv[0][2] = 4;
    ot_gains_t g = ot_gains_compiled;
    g.wheel_frac = 32;
    g.wheel_m_per_count = &one_q32;
    g.kin_inv = (const int32_t(*)[3])kin_inv;
    ot_odom_t a;
    assert_int_equal(ot_odom_init(&a, &g, 1), OT_OK);
    ot_odom_t b = a;
    const uint32_t c0[3] = { 0u, 0u, 0u };
    const uint32_t c1[3] = { 0x80000000u, 0x7FFFFFFFu, (1u << 30) - (1u << 27) };
    assert_int_equal(ot_odom_update_u32(&a, c0), ref_update(&b, c0, 32u));
    assert_int_equal(ot_odom_update_u32(&a, c1), ref_update(&b, c1, 32u));
    assert_true(same_state(&a, &b));
}

static void test_32bit_wrap_is_invisible(void **state)
{
    (void)state;
    const int32_t step[3] = { 137, -251, 59 };
    ot_odom_t a;
    ot_odom_t b;
    assert_int_equal(ot_odom_init(&a, &ot_gains_compiled, 4), OT_OK);
    assert_int_equal(ot_odom_init(&b, &ot_gains_compiled, 4), OT_OK);
    run_u32(&a, 1000000u, step, 3000);
    run_u32(&b, 0xFFFFFFFFu - 150000u, step, 3000); /* crosses 0 on the way */
    ot_odom_t c;
    assert_int_equal(ot_odom_init(&c, &ot_gains_compiled, 4), OT_OK);
    run_u32(&c, 0x7FFFFFFFu - 200000u, step, 3000); /* crosses 2^31 (int32 sign) */
    ot_pose_q_t pa;
    ot_pose_q_t pb;
    ot_pose_q_t pc;
    ot_odom_pose_q20(&a, &pa);
    ot_odom_pose_q20(&b, &pb);
    ot_odom_pose_q20(&c, &pc);
    assert_int_equal(pa.x, pb.x);
    assert_int_equal(pa.y, pb.y);
    assert_int_equal(pa.th, pb.th);
    assert_int_equal(pa.x, pc.x);
    assert_int_equal(pa.th, pc.th);
    assert_true(abs(pa.x) + abs(pa.y) > 1000); /* it moved */
}

static void test_16bit_wrap_and_largest_step(void **state)
{
    (void)state;
    ot_odom_t a;
    ot_odom_t b;
    assert_int_equal(ot_odom_init(&a, &ot_gains_compiled, 1), OT_OK);
    assert_int_equal(ot_odom_init(&b, &ot_gains_compiled, 1), OT_OK);
    /* +32767 is the largest forward step half the 16-bit range allows; -32768 the largest back. */
    const int32_t steps[3] = { 32767, -32768, 1 };
    uint16_t c16[3] = { 65530u, 3u, 32768u };
    uint32_t c32[3] = { 65530u, 3u, 32768u };
    assert_int_equal(ot_odom_update_u16(&a, c16), OT_OK);
    assert_int_equal(ot_odom_update_u32(&b, c32), OT_OK);
    for (int k = 0; k < 7; k++) {
        for (int i = 0; i < 3; i++) {
            c16[i] = (uint16_t)(c16[i] + (uint16_t)steps[i]);
            c32[i] += (uint32_t)steps[i];
        }
        assert_int_equal(ot_odom_update_u16(&a, c16), OT_OK);
        assert_int_equal(ot_odom_update_u32(&b, c32), OT_OK);
    }
    ot_pose_q_t pa;
    ot_pose_q_t pb;
    ot_odom_pose_q20(&a, &pa);
    ot_odom_pose_q20(&b, &pb);
    assert_int_equal(pa.x, pb.x);
    assert_int_equal(pa.y, pb.y);
    assert_int_equal(pa.th, pb.th);
    assert_true(abs(pa.x) + abs(pa.y) > 1000);
}

static void test_straight_line_and_rotation(void **state)
{
    (void)state;
    /* 0.5 m/s along body x for 2 s at a heading of 0.7 rad, from (1, 2). */
    const double dt = ot_gains_compiled.control_period_us * 1e-6;
    const double d[3] = { 0.5 * dt, 0.0, 0.0 };
    double c[3];
    counts_for(d, c);
    ot_odom_t o;
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, 8), OT_OK);
    const ot_pose_q_t x0 = { t_to_q20(1.0), t_to_q20(2.0), t_to_q28(0.7) };
    ot_odom_reset(&o, &x0);
    const int n = (int)(2.0 / dt);
    uint32_t cnt[3] = { 0, 0, 0 };
    assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
    for (int k = 1; k <= n; k++) {
        for (int i = 0; i < 3; i++) {
            cnt[i] = (uint32_t)(int32_t)floor(c[i] * k);
        }
        assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
    }
    ot_pose_q_t p;
    q11_20_t v[3];
    ot_odom_pose_q20(&o, &p);
    ot_odom_velocity_q20(&o, v);
    assert_true(fabs(t_q20(p.x) - (1.0 + cos(0.7))) < 1e-4);
    assert_true(fabs(t_q20(p.y) - (2.0 + sin(0.7))) < 1e-4);
    assert_true(fabs(t_q28(p.th) - 0.7) < 1e-4);
    assert_true(fabs(t_q20(v[0]) - 0.5 * cos(0.7)) < 5e-3);
    assert_true(fabs(t_q20(v[1]) - 0.5 * sin(0.7)) < 5e-3);

    /* Spin in place at 3 rad/s for 3 s: 9 rad, the heading passes +-pi and stays wrapped. */
    const double r[3] = { 0.0, 0.0, 3.0 * dt };
    counts_for(r, c);
    for (int i = 0; i < 3; i++) {
        cnt[i] = 0;
    }
    ot_odom_reset(&o, &x0);
    assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
    for (int k = 1; k <= (int)(3.0 / dt); k++) {
        for (int i = 0; i < 3; i++) {
            cnt[i] = (uint32_t)(int32_t)floor(c[i] * k);
        }
        assert_int_equal(ot_odom_update_u32(&o, cnt), OT_OK);
        ot_odom_pose_q20(&o, &p);
        assert_true((p.th >= -OT_PI_Q28) && (p.th < OT_PI_Q28));
    }
    ot_odom_velocity_q20(&o, v);
    assert_true(fabs(t_wrap(t_q28(p.th) - (0.7 + 9.0))) < 1e-4);
    assert_true(fabs(t_q20(p.x) - 1.0) < 1e-5);
    assert_true(fabs(t_q20(p.y) - 2.0) < 1e-5);
    assert_true(fabs(t_q20(v[2]) - 3.0) < 5e-3);
}

static void test_errors(void **state)
{
    (void)state;
    ot_odom_t o;
    assert_int_equal(ot_odom_init(NULL, &ot_gains_compiled, 4), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, NULL, 4), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, 0), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, OT_ODOM_WINDOW_MAX + 1), OT_ERR_ARG);
    assert_int_equal(ot_odom_init(&o, &ot_gains_compiled, OT_ODOM_WINDOW_MAX), OT_OK);
    assert_int_equal(ot_odom_update_u32(&o, NULL), OT_ERR_ARG);
    /* A jump of 2^30 counts in one period (14 km) is reported, and saturated. */
    uint32_t c[3] = { 0, 0, 0 };
    assert_int_equal(ot_odom_update_u32(&o, c), OT_OK);
    c[0] = 1u << 30;
    assert_int_equal(ot_odom_update_u32(&o, c), OT_ERR_OVERFLOW);
    ot_pose_q_t p;
    ot_odom_pose_q20(&o, &p);
    assert_true(abs(p.x) < t_to_q20(2.0) && abs(p.y) < t_to_q20(2.0));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_32bit_wrap_is_invisible),    cmocka_unit_test(test_16bit_wrap_and_largest_step),
        cmocka_unit_test(test_straight_line_and_rotation), cmocka_unit_test(test_errors),
        cmocka_unit_test(test_update_matches_reference),   cmocka_unit_test(test_kin_inv_clamp_corner),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
