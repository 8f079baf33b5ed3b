/* native_repr: Python's repr() of a float, for messages (model.h).
 *
 * The digits are the fewest (1 to 17) that read back as x; the layout is repr's: fixed
 * notation with at least one decimal for decimal exponents -4 to 15, else d.ddde+XX. The
 * decimal point of the C locale may differ in a host that set another locale, so any
 * character of snprintf's output that is not a digit, a sign or the exponent is read as
 * the point.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "model.h"

void native_repr(double x, char out[32])
{
    char buf[40], digits[20];
    int nd = 0, exponent = 0, p;
    size_t o = 0;
    if (isnan(x)) { strcpy(out, "nan"); return; }
    if (isinf(x)) { strcpy(out, x > 0 ? "inf" : "-inf"); return; }
    if (x == 0.0) { strcpy(out, signbit(x) ? "-0.0" : "0.0"); return; }
    for (p = 1; p < 17; p++) {
        snprintf(buf, sizeof buf, "%.*e", p - 1, x);
        if (strtod(buf, NULL) == x)
            break;
    }
    snprintf(buf, sizeof buf, "%.*e", p - 1, x);
    const char *s = buf;
    if (*s == '-') { out[o++] = '-'; s++; }
    for (; *s && *s != 'e'; s++)
        if (*s >= '0' && *s <= '9') digits[nd++] = *s;
    if (*s == 'e') exponent = atoi(s + 1);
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
