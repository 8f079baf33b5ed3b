/* csvformat.c: CSV lines of a block of doubles, each number as Python's repr() writes it.
 *
 * repr(float) writes the shortest decimal that reads back to the same double (correctly
 * rounded, ties to even), among the shortest the closest to the value (ties to an even last
 * digit); the layout is fixed notation with at least one decimal for decimal exponents -4
 * to 15, else d.ddde+XX with at least two exponent digits; nan, inf, -inf, -0.0.
 *
 * The shortest digits, for v = c 2^q (c the integer significand, q the binary exponent):
 * the doubles that read back as v are those in the rounding interval of v, from the middle
 * between v and its lower neighbour to the middle between v and its upper neighbour, its
 * ends included when c is even (ties to even on reading). The lower neighbour is a quarter
 * of an ulp below the middle at the bottom of a binade (c = 2^52, not the smallest normal
 * exponent: "irregular"), else half an ulp. With the decimal exponent
 *
 *     k = floor(log10(2^q))          (regular)     or floor(log10(3/4 2^q))   (irregular),
 *
 * the interval scaled by 10^-k has a width W in [1, 10): it holds at least one integer,
 * and at most one multiple of ten. So: if a multiple of ten lies in it, that one, with its
 * trailing zeros dropped, is the shortest (and unique); else the shortest have the digits
 * of the integers in it, of which s or s + 1 (s = floor(v 10^-k)) is the closest to v.
 *
 * The three scaled values (4 v, and 4 times both ends of the interval, times 10^-k) are
 * computed as integers "rounded to odd": floor(x) with its last bit set when x is not an
 * integer. On that value every comparison of x with an even integer is exact (x < m iff
 * rop(x) < m, x == m iff rop(x) == m), and every candidate (4 s, 4 s + 4, 40 floor(s/10)
 * and the midpoint 4 s + 2) is even. 10^-k is taken from a table of 126-bit significands
 * G = floor(10^-k 2^r) in [2^125, 2^126), with a flag for those that are exact; with the
 * product P = cb G (cb = 4c, or the ends' 4c - 2, 4c - 1, 4c + 2) the true value lies in
 * [P, P + cb) / 2^e, so floor(x) and whether x is an integer follow from P unless the low
 * e bits of P are within cb of 2^e (a chance near cb / 2^e < 2^-65 a value, and 126 bits
 * are believed to rule it out for every double); should it happen, an exact comparison
 * with big integers decides: the output is right by construction, not by an argument
 * about the table's precision.
 *
 * The table is computed once by csv_tables_fill() into memory the caller owns (exactly,
 * with big integers): no global mutable state, and every function is thread-safe.
 * Portable C99. Where the compiler has them: unsigned __int128 (else products of 32-bit
 * halves), words of digits stored at once on a little-endian machine (else byte by byte),
 * __builtin_clzll for the count of digits. -DCSVFORMAT_PORTABLE compiles the C99-only
 * way, as a test does.
 */
#include <stddef.h>
#include <stdint.h>
#include <string.h>

#define K_MIN (-324)            /* k of the smallest subnormal, 2^-1074 */
#define K_MAX 292               /* k of the largest binade, 2^971 */
#define N_POWERS (K_MAX - K_MIN + 1)
#define VALUE_BYTES 24          /* the longest text: -2.2250738585072014e-308 */

typedef struct {
    uint64_t hi, lo;            /* G = hi 2^64 + lo = floor(10^-k 2^r), in [2^125, 2^126) */
    int32_t r;
    int32_t exact;              /* G == 10^-k 2^r */
} power;

typedef struct {
    power pow[N_POWERS];        /* index k - K_MIN */
} tables;

/* -- 64 x 64 -> 128 bit products ------------------------------------------------------ */

static void mul64(uint64_t a, uint64_t b, uint64_t *hi, uint64_t *lo)
{
#if defined(__SIZEOF_INT128__) && !defined(CSVFORMAT_PORTABLE)
    __extension__ typedef unsigned __int128 u128;
    u128 p = (u128)a * b;
    *hi = (uint64_t)(p >> 64);
    *lo = (uint64_t)p;
#else
    uint64_t a0 = a & 0xffffffffu, a1 = a >> 32, b0 = b & 0xffffffffu, b1 = b >> 32;
    uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    uint64_t middle = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    *lo = (middle << 32) | (p00 & 0xffffffffu);
    *hi = p11 + (p01 >> 32) + (p10 >> 32) + (middle >> 32);
#endif
}

/* -- big unsigned integers (the table, and the exact comparison never needed) --------- */

#define BIG_LIMBS 48            /* 1536 bits: 5^324 2^56 and 2^750 2^60 need under 830 */

typedef struct {
    uint32_t w[BIG_LIMBS];      /* little-endian limbs, w[n..] zero */
    int n;
} big;

static void big_set(big *a, uint64_t v)
{
    memset(a, 0, sizeof *a);
    a->w[0] = (uint32_t)v;
    a->w[1] = (uint32_t)(v >> 32);
    a->n = a->w[1] ? 2 : a->w[0] ? 1 : 0;
}

static void big_mul_small(big *a, uint32_t m)
{
    uint64_t carry = 0;
    for (int i = 0; i < a->n; i++) {
        uint64_t t = (uint64_t)a->w[i] * m + carry;
        a->w[i] = (uint32_t)t;
        carry = t >> 32;
    }
    if (carry)
        a->w[a->n++] = (uint32_t)carry;
}

static void big_mul_pow5(big *a, int n)
{
    for (; n >= 13; n -= 13)
        big_mul_small(a, 1220703125u);          /* 5^13, the largest power under 2^32 */
    uint32_t m = 1;
    while (n-- > 0)
        m *= 5;
    big_mul_small(a, m);
}

static void big_shl(big *a, int bits)
{
    int words = bits / 32, shift = bits % 32;
    if (a->n == 0)
        return;
    if (shift) {
        uint32_t carry = 0;
        for (int i = 0; i < a->n; i++) {
            uint32_t w = a->w[i];
            a->w[i] = (w << shift) | carry;
            carry = w >> (32 - shift);
        }
        if (carry)
            a->w[a->n++] = carry;
    }
    if (words) {
        for (int i = a->n - 1; i >= 0; i--)
            a->w[i + words] = a->w[i];
        memset(a->w, 0, (size_t)words * sizeof a->w[0]);
        a->n += words;
    }
}

static int big_cmp(const big *a, const big *b)
{
    if (a->n != b->n)
        return a->n < b->n ? -1 : 1;
    for (int i = a->n - 1; i >= 0; i--)
        if (a->w[i] != b->w[i])
            return a->w[i] < b->w[i] ? -1 : 1;
    return 0;
}

static void big_sub(big *a, const big *b)       /* a >= b */
{
    int64_t borrow = 0;
    for (int i = 0; i < a->n; i++) {
        int64_t t = (int64_t)a->w[i] - (i < b->n ? b->w[i] : 0) - borrow;
        borrow = t < 0;
        a->w[i] = (uint32_t)(t + (borrow << 32));
    }
    while (a->n > 0 && a->w[a->n - 1] == 0)
        a->n--;
}

static int big_bitlength(const big *a)
{
    if (a->n == 0)
        return 0;
    int bits = 32 * (a->n - 1);
    for (uint32_t top = a->w[a->n - 1]; top; top >>= 1)
        bits++;
    return bits;
}

static int big_bit(const big *a, int i)
{
    return i / 32 < a->n ? (a->w[i / 32] >> (i % 32)) & 1 : 0;
}

/* -- the table of 10^-k --------------------------------------------------------------- */

/* floor(m 2^shift) of the 126 bits of m from bit `from` (m of bitlength from + 126) */
static void take_126(const big *m, int from, power *p)
{
    p->hi = p->lo = 0;
    for (int i = 125; i >= 0; i--) {
        int b = big_bit(m, from + i);
        if (i >= 64)
            p->hi |= (uint64_t)b << (i - 64);
        else
            p->lo |= (uint64_t)b << i;
    }
}

size_t csv_tables_size(void)
{
    return sizeof(tables);
}

/* Fill the table of 10^-k for k in [K_MIN, K_MAX]. Returns 0. */
int csv_tables_fill(void *memory)
{
    tables *t = memory;
    big five;                                   /* 5^m */
    big_set(&five, 1);
    for (int m = 0; m <= -K_MIN; m++) {         /* k = -m <= 0: G = 5^m 2^(m + r) */
        power *p = &t->pow[-m - K_MIN];
        int length = big_bitlength(&five);
        int from = length - 126;
        if (from >= 0) {
            take_126(&five, from, p);
            p->exact = 1;
            for (int i = 0; i < from; i++)
                if (big_bit(&five, i))
                    p->exact = 0;
        } else {
            big shifted = five;
            big_shl(&shifted, -from);
            take_126(&shifted, 0, p);
            p->exact = 1;
        }
        p->r = 126 - length - m;                /* 5^m 2^(126 - length) in [2^125, 2^126) */
        big_mul_small(&five, 5);
    }
    big_set(&five, 5);
    for (int k = 1; k <= K_MAX; k++) {          /* G = floor(2^(r - k) / 5^k), by long division */
        power *p = &t->pow[k - K_MIN];
        int length = big_bitlength(&five);
        big rest;
        big_set(&rest, 1);
        big_shl(&rest, length - 1);             /* 2^(length - 1) < 5^k */
        p->hi = p->lo = 0;
        for (int i = 0; i < 126; i++) {
            big_shl(&rest, 1);
            p->hi = (p->hi << 1) | (p->lo >> 63);
            p->lo <<= 1;
            if (big_cmp(&rest, &five) >= 0) {
                big_sub(&rest, &five);
                p->lo |= 1;
            }
        }
        p->exact = 0;                           /* 5^k never divides a power of two */
        p->r = length + 125 + k;                /* 2^(length + 125) / 5^k in (2^125, 2^126) */
        big_mul_small(&five, 5);
    }
    return 0;
}

/* -- the decimal exponent ------------------------------------------------------------- */

static int64_t floor_shift(int64_t x, int bits)        /* floor(x / 2^bits), any sign */
{
    return x >= 0 ? x >> bits : -((-x + ((int64_t)1 << bits) - 1) >> bits);
}

/* k = floor(log10(2^q)), or floor(log10(3/4 2^q)) for an irregular interval: log10(2) and
 * log10(3/4) in units of 2^-41 (tests check every q against exact arithmetic). */
static int decimal_exponent(int q, int irregular)
{
    int64_t x = (int64_t)q * INT64_C(661971961083);
    if (irregular)
        x -= INT64_C(274743187321);
    return (int)floor_shift(x, 41);
}

int csv_decimal_exponent(int q, int irregular)
{
    return decimal_exponent(q, irregular);
}

/* -- the scaled values, rounded to odd ------------------------------------------------- */

/* rop(cb 2^q 10^-k) exactly, with big integers, given that its floor is f or f + 1:
 * compare cb 2^(q-k) 5^(-k) with m, both sides made integers. */
static int compare_scaled(uint64_t cb, int q, int k, uint64_t m)
{
    big left, right;
    big_set(&left, cb);
    big_set(&right, m);
    if (k < 0)
        big_mul_pow5(&left, -k);
    else
        big_mul_pow5(&right, k);
    if (q - k > 0)
        big_shl(&left, q - k);
    else
        big_shl(&right, k - q);
    return big_cmp(&left, &right);
}

static uint64_t rop_exact(uint64_t cb, int q, int k, uint64_t f)
{
    int above = compare_scaled(cb, q, k, f + 1);
    if (above >= 0)
        return above == 0 ? f + 1 : (f + 1) | 1;
    return compare_scaled(cb, q, k, f) == 0 ? f : f | 1;
}

/* rop(cb 2^q 10^-k) with G of 10^-k, e = r - q in [65, 127] (tests check every q). */
static inline uint64_t rop(const power *p, uint64_t cb, int q, int k, int e, int exact)
{
    uint64_t h0, l0, h1, l1;
    mul64(cb, p->lo, &h0, &l0);
    mul64(cb, p->hi, &h1, &l1);
    uint64_t p0 = l0, p1 = l1 + h0;
    uint64_t p2 = h1 + (p1 < h0);
    int shift = e - 64;                         /* in [1, 63] */
    uint64_t whole = (p2 << (64 - shift)) | (p1 >> shift);
    uint64_t mask = ((uint64_t)1 << shift) - 1;
    uint64_t f1 = p1 & mask, f0 = p0;
    if (exact)
        return rop_exact(cb, q, k, whole);
    if (p->exact)
        return whole | ((f1 | f0) != 0);
    /* the true value is in [P, P + cb) / 2^e: its floor is P's unless P + cb reaches the
     * next integer */
    uint64_t sum = f0 + cb;
    if (((f1 + (sum < f0)) & ~mask) == 0)
        return whole | 1;
    return rop_exact(cb, q, k, whole);
}

/* -- the shortest digits and repr's layout --------------------------------------------- */

/* The shortest digits of c 2^q (c > 0) as digits 10^exponent10. */
static inline uint64_t shortest(const tables *t, uint64_t c, int q, int irregular,
                                int exact, int *exponent10)
{
    int k = decimal_exponent(q, irregular);
    const power *p = &t->pow[k - K_MIN];
    int e = p->r - q;
    uint64_t cb = c << 2;
    uint64_t vb = rop(p, cb, q, k, e, exact);
    uint64_t vbl = rop(p, cb - (irregular ? 1 : 2), q, k, e, exact);
    uint64_t vbr = rop(p, cb + 2, q, k, e, exact);
    int closed = (c & 1) == 0;                  /* ties to even read back as v */
    uint64_t s = vb >> 2, digits;

    uint64_t tens = s / 10, up = tens * 40, wp = up + 40;
    int uin = closed ? vbl <= up : vbl < up;
    int win = closed ? wp <= vbr : wp < vbr;
    if (uin != win) {                           /* the one multiple of ten in the interval */
        digits = uin ? tens : tens + 1;
        k += 1;
        while (digits % 10 == 0) {
            digits /= 10;
            k += 1;
        }
    } else {                                    /* no trailing zero: s or s + 1 would be */
        uint64_t u = s << 2, w = u + 4;         /* the multiple of ten found above */
        uin = closed ? vbl <= u : vbl < u;
        win = closed ? w <= vbr : w < vbr;
        if (uin && win) {                       /* both: the closer, on a tie the even */
            uint64_t middle = u + 2;
            digits = vb < middle ? s : vb > middle ? s + 1 : s + (s & 1);
        } else {
            digits = uin ? s : s + 1;
        }
    }
    *exponent10 = k;
    return digits;
}

static const uint64_t powers_of_ten[18] = {
    UINT64_C(1), UINT64_C(10), UINT64_C(100), UINT64_C(1000), UINT64_C(10000),
    UINT64_C(100000), UINT64_C(1000000), UINT64_C(10000000), UINT64_C(100000000),
    UINT64_C(1000000000), UINT64_C(10000000000), UINT64_C(100000000000),
    UINT64_C(1000000000000), UINT64_C(10000000000000), UINT64_C(100000000000000),
    UINT64_C(1000000000000000), UINT64_C(10000000000000000),
    UINT64_C(100000000000000000)};

/* The number of decimal digits of d, 1 <= d < 10^17: from the bit length b, t =
 * floor(b log10(2)) (1233 / 4096 for log10(2), exact for b <= 64) is the digits' count or
 * one less. */
static int digit_count(uint64_t d)
{
#if defined(__GNUC__) && !defined(CSVFORMAT_PORTABLE)
    int t = ((64 - __builtin_clzll(d)) * 1233) >> 12;
    return t + (d >= powers_of_ten[t]);
#else
    int n = 17;
    while (d < powers_of_ten[n - 1])
        n--;
    return n;
#endif
}

/* v < 10^8 as eight ASCII digits in one word, the first digit in the lowest byte: the
 * halves, quarters and pairs are split in lanes of one word (a / 100 = a 5243 >> 19 for
 * a < 10^4, a / 10 = a 103 >> 10 for a < 100). */
static uint64_t eight_digits(uint32_t v)
{
    uint64_t x = (v / 10000) | ((uint64_t)(v % 10000) << 32);
    uint64_t hundreds = ((x * 5243) >> 19) & UINT64_C(0x0000007F0000007F);
    uint64_t pairs = hundreds | ((x - hundreds * 100) << 16);
    uint64_t tens = ((pairs * 103) >> 10) & UINT64_C(0x000F000F000F000F);
    uint64_t digits = tens | ((pairs - tens * 10) << 8);
    return digits + UINT64_C(0x3030303030303030);
}

/* the word w as eight bytes at p, its lowest byte first: one store where the machine is
 * known to be little-endian, else byte by byte */
static void store8(char *p, uint64_t w)
{
#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) \
    && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__ && !defined(CSVFORMAT_PORTABLE)
    memcpy(p, &w, sizeof w);
#else
    for (int i = 0; i < 8; i++)
        p[i] = (char)(w >> (8 * i));
#endif
}

/* (high, low) >> bits, 0 <= bits < 128 */
static void shift_right_128(uint64_t *high, uint64_t *low, int bits)
{
    if (bits >= 64) {
        *low = *high >> (bits - 64);
        *high = 0;
    } else if (bits > 0) {
        *low = (*low >> bits) | (*high << (64 - bits));
        *high >>= bits;
    }
}

/* The text of x at out. Stores reach up to WRITE_SLACK bytes past out (words of digits
 * instead of copies of the length of the digits); the text itself is at most VALUE_BYTES. */
#define WRITE_SLACK 40

#if defined(__GNUC__)
#define ALWAYS_INLINE inline __attribute__((always_inline))
#else
#define ALWAYS_INLINE inline
#endif

static ALWAYS_INLINE char *write_double(char *out, double x, const tables *t, int exact)
{
    uint64_t bits;
    memcpy(&bits, &x, sizeof bits);
    unsigned biased = (unsigned)(bits >> 52) & 0x7ff;
    uint64_t fraction = bits & ((UINT64_C(1) << 52) - 1);
    if (biased == 0x7ff) {
        if (fraction) {
            memcpy(out, "nan", 3);
            return out + 3;
        }
        if (bits >> 63)
            *out++ = '-';
        memcpy(out, "inf", 3);
        return out + 3;
    }
    if (bits >> 63)
        *out++ = '-';
    if (biased == 0 && fraction == 0) {
        memcpy(out, "0.0", 3);
        return out + 3;
    }
    uint64_t c = biased ? fraction | (UINT64_C(1) << 52) : fraction;
    int q = biased ? (int)biased - 1075 : -1074;
    int exponent10;
    uint64_t digits = shortest(t, c, q, fraction == 0 && biased > 1, exact, &exponent10);

    /* the digits left-aligned in 17: the first, then two words of eight (zeros after) */
    int n = digit_count(digits);
    uint64_t aligned = digits * powers_of_ten[17 - n];
    uint64_t first = aligned / UINT64_C(10000000000000000);
    uint64_t rest = aligned - first * UINT64_C(10000000000000000);
    uint64_t word1 = eight_digits((uint32_t)(rest / 100000000));
    uint64_t word2 = eight_digits((uint32_t)(rest % 100000000));
    char lead = (char)('0' + first);
    int point = exponent10 + n - 1;             /* the exponent of scientific notation */

    if (point >= 0 && point < 16) {
        out[0] = lead;
        store8(out + 1, word1);
        store8(out + 9, word2);
        if (n > point + 1) {                    /* ddd.ddd: the digits from point + 1 on */
            shift_right_128(&word2, &word1, 8 * point);
            out[point + 1] = '.';
            store8(out + point + 2, word1);
            store8(out + point + 10, word2);
            return out + n + 1;
        }
        out[point + 1] = '.';                   /* ddd000.0 */
        out[point + 2] = '0';
        return out + point + 3;
    }
    if (point < 0 && point >= -4) {             /* 0.000ddd */
        store8(out, UINT64_C(0x3030303030302e30));  /* "0.000000" */
        out += 1 - point;
        out[0] = lead;
        store8(out + 1, word1);
        store8(out + 9, word2);
        return out + n;
    }
    out[0] = lead;                              /* d.ddde+XX */
    if (n > 1) {
        out[1] = '.';
        store8(out + 2, word1);
        store8(out + 10, word2);
        out += n + 1;
    } else {
        out += 1;
    }
    *out++ = 'e';
    *out++ = point < 0 ? '-' : '+';
    int magnitude = point < 0 ? -point : point;
    if (magnitude >= 100) {
        *out++ = (char)('0' + magnitude / 100);
        magnitude %= 100;
    }
    out[0] = (char)('0' + magnitude / 10);
    out[1] = (char)('0' + magnitude % 10);
    return out + 2;
}

/* -- entry points ---------------------------------------------------------------------- */

/* repr(x) into out (at least 64 bytes, NUL-terminated); exact: decide every comparison
 * with big integers (for tests). Returns the length. */
int csv_repr(double x, const void *memory, int exact, char *out)
{
    char *end = write_double(out, x, memory, exact);
    *end = '\0';
    return (int)(end - out);
}

/* The table's entry of 10^-k (for tests). */
void csv_power(const void *memory, int k, uint64_t *hi, uint64_t *lo, int *r, int *exact)
{
    const power *p = &((const tables *)memory)->pow[k - K_MIN];
    *hi = p->hi;
    *lo = p->lo;
    *r = p->r;
    *exact = p->exact;
}

/* The capacity csv_format_block needs for a block of rows x cols: each value's longest
 * text and its separator, and the room of the last value's fixed-size copies. */
size_t csv_block_bytes(size_t rows, size_t cols)
{
    return rows * cols * (VALUE_BYTES + 1) + WRITE_SLACK;
}

/* The CSV lines of the C-contiguous block values[rows][cols] into out: the values of a row
 * separated by commas, each row ended by a newline. Returns the bytes written, or 0 when
 * capacity is under csv_block_bytes(rows, cols) (or the block is empty). */
size_t csv_format_block(const double *values, size_t rows, size_t cols, const void *memory,
                        char *out, size_t capacity)
{
    if (rows == 0 || cols == 0 || cols > SIZE_MAX / (VALUE_BYTES + 1) / rows
            || capacity < csv_block_bytes(rows, cols))
        return 0;
    char *o = out;
    for (size_t i = 0; i < rows; i++) {
        const double *row = values + i * cols;
        for (size_t j = 0; j < cols; j++) {
            o = write_double(o, row[j], memory, 0);
            *o++ = ',';
        }
        o[-1] = '\n';
    }
    return (size_t)(o - out);
}
