/* What the fuzz targets share: the input, read front to back as bytes and doubles (a short input
 * reads as zeros), so every byte string is a valid input. */
#ifndef FUZZ_INPUT_H
#define FUZZ_INPUT_H

#include <stddef.h>
#include <stdint.h>
#include <string.h>

typedef struct {
    const uint8_t *data;
    size_t size;
} Input;

static inline uint8_t takeByte(Input *in)
{
    uint8_t b = 0;
    if (in->size > 0) {
        b = in->data[0];
        in->data++;
        in->size--;
    }
    return b;
}

static inline double takeDouble(Input *in)
{
    double x = 0.0;
    if (in->size >= sizeof(x)) {
        memcpy(&x, in->data, sizeof(x));
        in->data += sizeof(x);
        in->size -= sizeof(x);
    } else {
        in->size = 0;
    }
    return x;
}

#endif /* FUZZ_INPUT_H */
