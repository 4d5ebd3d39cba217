/* ot_gains.c: the one translation unit that includes the generated gains header. */
#include "ot_gains.h"
#include "ot_verify.h"

#include OT_GAINS_HEADER

#define OT_GAINS_STR_(x) #x
#define OT_GAINS_STR(x)  OT_GAINS_STR_(x)
/* What the executable says of its gains, found in its file by the bench, which refuses a run
 * of another design or control period (host/omnitrack/hil/compiled.py). */
__attribute__((used)) const char ot_gains_facts[] = "omnitrack-gains control_period_us=" OT_GAINS_STR(
    OT_GAINS_CONTROL_PERIOD_US) " robot_sha256=" OT_GAINS_ROBOT_SHA256;

const ot_gains_t ot_gains_compiled = {
    .kp = OT_KP,
    .kd = OT_KD,
    .kh = OT_KH,
    .m1 = OT_M1,
    .m2v = OT_M2V,
    .m2w = OT_M2W,
    .kin = OT_KIN,
    .kin_inv = OT_KIN_INV,
    .wheel_m_per_count = &OT_WHEEL_M_PER_COUNT,
    .kp_frac = OT_KP_FRAC,
    .kd_frac = OT_KD_FRAC,
    .kh_frac = OT_KH_FRAC,
    .m1_frac = OT_M1_FRAC,
    .m2v_frac = OT_M2V_FRAC,
    .m2w_frac = OT_M2W_FRAC,
    .kin_frac = OT_KIN_FRAC,
    .kin_inv_frac = OT_KIN_INV_FRAC,
    .wheel_frac = OT_WHEEL_M_PER_COUNT_FRAC,
    .control_period_us = OT_GAINS_CONTROL_PERIOD_US,
    .encoder_cpr = OT_GAINS_ENCODER_CPR,
    .robot_sha256 = OT_GAINS_ROBOT_SHA256,
    .tool_version = OT_GAINS_TOOL_VERSION,
};

static int frac_ok(unsigned f)
{
    return (f >= 8u) && (f <= 46u);
}

static int all_within(const int32_t *v, unsigned n)
{
    for (unsigned i = 0; i < n; i++) {
        if ((v[i] > (1 << 30)) || (v[i] < -(1 << 30))) {
            return 0;
        }
    }
    return 1;
}

ot_err_t ot_gains_check(const ot_gains_t *g)
{
    OT_VERIFY_PTR(g);
    OT_VERIFY_PTR(g->kp);
    OT_VERIFY_PTR(g->kd);
    OT_VERIFY_PTR(g->kh);
    OT_VERIFY_PTR(g->m1);
    OT_VERIFY_PTR(g->m2v);
    OT_VERIFY_PTR(g->m2w);
    OT_VERIFY_PTR(g->kin);
    OT_VERIFY_PTR(g->kin_inv);
    OT_VERIFY_PTR(g->wheel_m_per_count);
    OT_VERIFY(frac_ok(g->kp_frac) && frac_ok(g->kd_frac) && frac_ok(g->kh_frac) && frac_ok(g->m1_frac)
                  && frac_ok(g->m2v_frac) && frac_ok(g->m2w_frac) && frac_ok(g->kin_frac)
                  && frac_ok(g->kin_inv_frac) && frac_ok(g->wheel_frac),
              OT_ERR_RANGE);
    OT_VERIFY(all_within(g->kp, 3u) && all_within(g->kd, 3u) && all_within(&g->kh[0][0], 18u)
                  && all_within(&g->m1[0][0], 9u) && all_within(&g->m2v[0][0], 9u) && all_within(g->m2w, 3u)
                  && all_within(&g->kin[0][0], 9u) && all_within(&g->kin_inv[0][0], 9u)
                  && all_within(g->wheel_m_per_count, 1u),
              OT_ERR_RANGE);
    OT_VERIFY(g->control_period_us > 0u, OT_ERR_RANGE);
    return OT_OK;
}
