/* Numbers in messages: the shortest decimal that reads back as the same double, so a message names
 * the exact value without printing 0.1 as 0.10000000000000001. Shared by the core and the FMI
 * wrapper (a formatting helper: it knows neither physics nor FMI). */
#ifndef NUM_FORMAT_H
#define NUM_FORMAT_H

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

typedef struct { char s[32]; } num_str;

static inline num_str shortest_num(double v)
{
    num_str r;
    int prec;
    for (prec = 1; prec <= 17; prec++) {
        snprintf(r.s, sizeof r.s, "%.*g", prec, v);
        if (!isfinite(v) || strtod(r.s, NULL) == v) break;
    }
    return r;
}

#endif
