/* ot_verify.h: the one check-and-return macro family used by the core (TU_VERIFY style).
 * No formats: each macro returns an ot_err_t from the calling function when its check fails. */
#ifndef OT_VERIFY_H
#define OT_VERIFY_H

#include "ot_types.h"

/* Return err from the calling function unless cond holds. */
#define OT_VERIFY(cond, err)                                                                                 \
    do {                                                                                                     \
        if (!(cond)) {                                                                                       \
            return (err);                                                                                    \
        }                                                                                                    \
    } while (0)

/* Return OT_ERR_ARG unless the pointer is non-null. */
#define OT_VERIFY_PTR(p) OT_VERIFY((p) != 0, OT_ERR_ARG)

/* Evaluate a call returning ot_err_t and pass any failure up. */
#define OT_VERIFY_OK(call)                                                                                   \
    do {                                                                                                     \
        ot_err_t ot_verify_err_ = (call);                                                                    \
        if (ot_verify_err_ != OT_OK) {                                                                       \
            return ot_verify_err_;                                                                           \
        }                                                                                                    \
    } while (0)

#endif /* OT_VERIFY_H */
