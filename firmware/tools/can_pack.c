/* can_pack.c: omnitrack-can-pack packs and unpacks DBC frames with the generated C codec, one
 * request per line, so a test can compare it with cantools byte for byte.
 *   pack NAME v1 v2 ...      -> the frame's bytes in hex (values in the DBC's signal order)
 *   unpack NAME HEX          -> the raw signal values                                        */
#define _POSIX_C_SOURCE 200809L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "ot_can_table.h"

static const ot_can_msg_desc_t *find(const char *name)
{
    for (unsigned i = 0; i < ot_can_table_n; i++) {
        if (strcmp(ot_can_table[i].name, name) == 0) {
            return &ot_can_table[i];
        }
    }
    return NULL;
}

static void store(unsigned char *base, const ot_can_sig_desc_t *s, long long v)
{
    unsigned char *p = base + s->offset;
    switch (s->size) {
    case 1: {
        const uint8_t x = (uint8_t)v;
        memcpy(p, &x, 1);
        break;
    }
    case 2: {
        const uint16_t x = (uint16_t)v;
        memcpy(p, &x, 2);
        break;
    }
    case 4: {
        const uint32_t x = (uint32_t)v;
        memcpy(p, &x, 4);
        break;
    }
    default: {
        const uint64_t x = (uint64_t)v;
        memcpy(p, &x, 8);
        break;
    }
    }
}

static long long load(const unsigned char *base, const ot_can_sig_desc_t *s)
{
    const unsigned char *p = base + s->offset;
    switch (s->size) {
    case 1: {
        uint8_t x;
        memcpy(&x, p, 1);
        return s->is_signed ? (long long)(int8_t)x : (long long)x;
    }
    case 2: {
        uint16_t x;
        memcpy(&x, p, 2);
        return s->is_signed ? (long long)(int16_t)x : (long long)x;
    }
    case 4: {
        uint32_t x;
        memcpy(&x, p, 4);
        return s->is_signed ? (long long)(int32_t)x : (long long)x;
    }
    default: {
        uint64_t x;
        memcpy(&x, p, 8);
        return s->is_signed ? (long long)(int64_t)x : (long long)x;
    }
    }
}

int main(void)
{
    char line[1024];
    unsigned char obj[256];
    while (fgets(line, sizeof line, stdin) != NULL) {
        char *save = NULL;
        const char *verb = strtok_r(line, " \n", &save);
        const char *name = strtok_r(NULL, " \n", &save);
        const ot_can_msg_desc_t *m = (name != NULL) ? find(name) : NULL;
        if ((verb == NULL) || (m == NULL) || (m->struct_size > sizeof obj)) {
            fprintf(stderr, "error: expected 'pack|unpack NAME ...' with a DBC message name\n");
            return 2;
        }
        memset(obj, 0, sizeof obj);
        if (strcmp(verb, "pack") == 0) {
            for (unsigned k = 0; k < m->n_signals; k++) {
                const char *v = strtok_r(NULL, " \n", &save);
                if (v == NULL) {
                    fprintf(stderr, "error: %s needs %u values\n", m->name, m->n_signals);
                    return 2;
                }
                store(obj, &m->signals[k], strtoll(v, NULL, 10));
            }
            uint8_t data[8] = { 0 };
            if (m->pack(data, obj, sizeof data) != (int)m->length) {
                fprintf(stderr, "error: %s did not pack\n", m->name);
                return 1;
            }
            for (unsigned k = 0; k < m->length; k++) {
                printf("%02x", data[k]);
            }
            printf("\n");
        } else {
            const char *hex = strtok_r(NULL, " \n", &save);
            uint8_t data[8] = { 0 };
            const size_t n = (hex != NULL) ? strlen(hex) / 2u : 0u;
            for (size_t k = 0; (k < n) && (k < 8u); k++) {
                char byte[3] = { hex[2u * k], hex[2u * k + 1u], '\0' };
                data[k] = (uint8_t)strtoul(byte, NULL, 16);
            }
            if (m->unpack(obj, data, n) != 0) {
                fprintf(stderr, "error: %s did not unpack\n", m->name);
                return 1;
            }
            for (unsigned k = 0; k < m->n_signals; k++) {
                printf("%s%lld", (k == 0u) ? "" : " ", load(obj, &m->signals[k]));
            }
            printf("\n");
        }
        fflush(stdout);
    }
    return 0;
}
