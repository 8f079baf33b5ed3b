/* native_repr: Python's repr() of a float, for messages (model.h).
 *
 * The digits are the fewest (1 to 17) that read back as x, the nearest of those; the
 * layout is repr's: fixed notation with at least one decimal for decimal exponents -4
 * to 15, else d.ddde+XX. The
 * decimal point of the C locale may differ in a host that set another locale, so any
 * character of snprintf's output that is not a digit, a sign or the exponent is read as
 * the point.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

/* The fewest digits that read back as ``ax`` (> 0, finite), the nearest of them to it:
 * their count, the digits, and the decimal exponent of the first. snprintf gives the
 * nearest p digits; at a power of two the values that read back as ax reach less far
 * below it than above, so where the nearest p digits miss, the next p digits up (or
 * down) may hit, and repr takes them (7.120236347223045e-307 is 2^-1017). */
static int shortest(double ax, char digits[24], int *exponent)
{
    char buf[40], candidate[40];
    for (int p = 1; p <= 17; p++) {
        unsigned long long m = 0;
        int nd = 0;
        const char *s = buf;
        snprintf(buf, sizeof buf, "%.*e", p - 1, ax);
        for (; *s && *s != 'e'; s++)
            if (*s >= '0' && *s <= '9') {
                m = 10 * m + (unsigned long long)(*s - '0');
                digits[nd++] = *s;
            }
        const int e = *s == 'e' ? atoi(s + 1) : 0;
        if (strtod(buf, NULL) == ax) {
            *exponent = e;
            return nd;
        }
        for (int step = -1; step <= 1; step += 2) {
            const unsigned long long c = step < 0 ? m - 1 : m + 1;
            snprintf(candidate, sizeof candidate, "%llue%d", c, e - (p - 1));
            if (strtod(candidate, NULL) == ax) {
                const int n = snprintf(digits, 24, "%llu", c);
                *exponent = e - (p - 1) + (n - 1);
                return n;
            }
        }
    }
    return 0;                             /* not reached: 17 digits always read back */
}

void native_repr(double x, char out[32])
{
    char digits[24];
    int nd, exponent = 0;
    size_t o = 0;
    if (isnan(x)) { strcpy(out, "nan"); return; }
    if (isinf(x)) { strcpy(out, x > 0 ? "inf" : "-inf"); return; }
    if (x == 0.0) { strcpy(out, signbit(x) ? "-0.0" : "0.0"); return; }
    if (x < 0) out[o++] = '-';
    nd = shortest(fabs(x), digits, &exponent);
    while (nd > 1 && digits[nd - 1] == '0') nd--;
    if (exponent >= -4 && exponent < 16) {
        if (exponent < 0) {
            out[o++] = '0'; out[o++] = '.';
            for (int k = 0; k < -exponent - 1; k++) out[o++] = '0';
            for (int k = 0; k < nd; k++) out[o++] = digits[k];
        } else {
            for (int k = 0; k <= exponent; k++) out[o++] = k < nd ? digits[k] : '0';
            out[o++] = '.';
            if (nd > exponent + 1)
                for (int k = exponent + 1; k < nd; k++) out[o++] = digits[k];
            else
                out[o++] = '0';
        }
        out[o] = '\0';
        return;
    }
    out[o++] = digits[0];
    if (nd > 1) {
        out[o++] = '.';
        for (int k = 1; k < nd; k++) out[o++] = digits[k];
    }
    snprintf(out + o, 32 - o, "e%c%02d", exponent < 0 ? '-' : '+', abs(exponent));
}
