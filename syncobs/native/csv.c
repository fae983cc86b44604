/* syncobs native core: the measurement file of docs/design.md §8 (csv.h) — reader with validation, and writer.
 *
 * The reader reads the file in blocks into one buffer and parses it in place: one pass over the rows,
 * no allocation per value. Line numbers in messages are physical lines. The order of the checks: the
 * header (empty, duplicate names, then the families of SO_CSV_COLUMNS in order: t, F, chi,
 * collisions…, t_collision…, q1…qn with the expected n, u1…un); then line by line, the count of values,
 * numbers, finiteness; no data line, one data line; over all rows: time increases, then time uniform;
 * chi 0 or 1; collisions whole, >= 0 and <= 2^31 - 1 (an FMI Integer), then non-decreasing;
 * t_collision <= t, then non-decreasing (each in row order, then in the order of the contacts).
 *
 * Numbers: the grammar is checked here. The common magnitudes are converted exactly in 128-bit
 * integer arithmetic (no tables); the rest by the C library: strtod_l (_strtod_l on Windows) in a "C"
 * locale object made for each call, correctly rounded in glibc, macOS's libc and the UCRT, and
 * snprintf("%.17g"), correctly rounded digits, the radix of the host's numeric locale, if it is not
 * '.', written '.'. Why both: benchmarks/README.md (bench_csv.py). The module expects IEEE binary64 doubles and is compiled with
 * floating-point contraction off (-ffp-contract=off; for clang also the pragma below), so that the
 * uniformity test rounds exactly as numpy's.
 */
#if defined(__linux__) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200809L   /* locale_t, newlocale */
#endif
#include "csv.h"

#include <errno.h>
#include <float.h>
#include <locale.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#ifndef WIN32_LEAN_AND_MEAN
#define WIN32_LEAN_AND_MEAN
#endif
#include <windows.h>
#include <wchar.h>
typedef _locale_t so_locale;
#define so_c_locale() _create_locale(LC_NUMERIC, "C")
#define so_free_locale _free_locale
#define so_strtod _strtod_l
#else
#ifdef __APPLE__
#include <xlocale.h>
#endif
#if defined(__GLIBC__) && !defined(__USE_GNU)
extern double strtod_l(const char *nptr, char **endptr, locale_t loc);   /* glibc's, declared for _GNU_SOURCE only */
#endif
typedef locale_t so_locale;
#define so_c_locale() newlocale(LC_NUMERIC_MASK, "C", (locale_t)0)
#define so_free_locale freelocale
#define so_strtod strtod_l
#endif

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#define SO_TRY(x) do { int so_rc_ = (x); if (so_rc_) { rc = so_rc_; goto done; } } while (0)
#define SO_DIGIT(c) ((unsigned)(unsigned char)(c) - 48u)
#define SO_BLANK(c) ((c) == ' ' || (c) == '\t' || (c) == '\r' || (c) == '\v' || (c) == '\f')

/* ======================================================================== the columns */

enum { SO_ONE, SO_FAMILY, SO_INDEXED, SO_PARTNER };

/* X(name, count, naming, partner, required, integer, flag). name: the so_measurement array and the
   header's base name; count: the member giving the width (rows for t: one column); naming — SO_ONE: the
   name alone; SO_FAMILY: the name alone if present, else every name<digits> sorted by number (written:
   alone when the count is 1); SO_INDEXED: name1…name<count>, exactly; SO_PARTNER: one per column of the
   family partner, with its suffix. required: must be there (a partner: whenever its partner is);
   otherwise present when any column of it is. integer: written as "%d"; flag: the member that says
   the family is present, or rows (always, when its count is not 0). */
#define SO_CSV_COLUMNS(X) \
    X(t,           rows, SO_ONE,      t,   1, 0, rows) \
    X(F,           r,    SO_FAMILY,   F,   1, 0, rows) \
    X(chi,         m,    SO_FAMILY,   chi, 1, 1, rows) \
    X(collisions,  m,    SO_PARTNER,  chi, 0, 1, has_collisions) \
    X(t_collision, m,    SO_PARTNER,  chi, 0, 0, has_t_collision) \
    X(q,           n,    SO_INDEXED,  q,   0, 0, rows) \
    X(u,           n,    SO_PARTNER,  q,   1, 0, rows)

enum {
#define SO_X(name, count, naming, partner, required, integer, flag) SO_COL_##name,
    SO_CSV_COLUMNS(SO_X)
#undef SO_X
    SO_NCOL
};

typedef struct {
    const char *name, *count;
    size_t array, width, flag;   /* offsets in so_measurement */
    int naming, partner, required, integer;
} so_column;

static const so_column so_columns[SO_NCOL] = {
#define SO_X(name, count, naming, partner, required, integer, flag) \
    {#name, #count, offsetof(so_measurement, name), offsetof(so_measurement, count), \
     offsetof(so_measurement, flag), naming, SO_COL_##partner, required, integer},
    SO_CSV_COLUMNS(SO_X)
#undef SO_X
};

static double **col_array(so_measurement *M, int f) { return (double **)((char *)M + so_columns[f].array); }

static int64_t col_width(const so_measurement *M, int f)
{
    if (so_columns[f].width == offsetof(so_measurement, rows)) return 1;
    return *(const int32_t *)((const char *)M + so_columns[f].width);
}

static int col_present(const so_measurement *M, int f)
{
    if (so_columns[f].flag != offsetof(so_measurement, rows) && !*(const int32_t *)((const char *)M + so_columns[f].flag))
        return 0;
    return col_width(M, f) > 0;
}

const char *so_csv_column(int32_t i, const char **count)
{
    if (i < 0 || i >= SO_NCOL) return NULL;
    if (count) *count = so_columns[i].width == offsetof(so_measurement, rows) ? "" : so_columns[i].count;
    return so_columns[i].name;
}

/* ======================================================================== messages */

typedef struct {
    char *buf;     /* NULL when there is no room at all */
    size_t cap;    /* bytes available, NUL included */
    size_t len;
} so_msg;

static void msg_init(so_msg *m, char *buf, size_t cap)
{
    m->buf = (buf && cap) ? buf : NULL;
    m->cap = m->buf ? cap : 0;
    m->len = 0;
    if (m->buf) m->buf[0] = '\0';
}

static void msg_put(so_msg *m, const char *s, size_t n)
{
    size_t room;
    if (!m->buf || m->len + 1 >= m->cap) return;
    room = m->cap - 1 - m->len;
    if (n > room) n = room;
    memcpy(m->buf + m->len, s, n);
    m->len += n;
    m->buf[m->len] = '\0';
}

static void msg_str(so_msg *m, const char *s) { msg_put(m, s, strlen(s)); }

static void msg_i64(so_msg *m, int64_t v)
{
    char tmp[24];
    snprintf(tmp, sizeof tmp, "%lld", (long long)v);
    msg_str(m, tmp);
}

/* Python's repr() of a str (the bytes taken as UTF-8 text; non-ASCII bytes passed through). */
static void msg_repr_text(so_msg *m, const char *s, size_t n)
{
    static const char hex[] = "0123456789abcdef";
    char quote = '\'';
    size_t i;
    if (memchr(s, '\'', n) && !memchr(s, '"', n)) quote = '"';
    msg_put(m, &quote, 1);
    for (i = 0; i < n; i++) {
        unsigned char c = (unsigned char)s[i];
        char e[4];
        if (c == (unsigned char)quote || c == '\\') { e[0] = '\\'; e[1] = (char)c; msg_put(m, e, 2); }
        else if (c == '\t') msg_put(m, "\\t", 2);
        else if (c == '\n') msg_put(m, "\\n", 2);
        else if (c == '\r') msg_put(m, "\\r", 2);
        else if (c < 0x20 || c == 0x7f) {
            e[0] = '\\'; e[1] = 'x'; e[2] = hex[c >> 4]; e[3] = hex[c & 15]; msg_put(m, e, 4);
        } else msg_put(m, (const char *)&s[i], 1);
    }
    msg_put(m, &quote, 1);
}

/* ======================================================================== numbers */

/* snprintf(fmt, p, x) for a finite x, fmt one of "%.*e", "%.*g": the digits of the C library, the
   radix of the numeric locale written '.'. Returns the length (out: 40 bytes). */
static size_t format_double(char *out, const char *fmt, int p, double x)
{
    char tmp[48];
    int i, n = snprintf(tmp, sizeof tmp, fmt, p, x);
    size_t k = 0;
    for (i = 0; i < n && i < (int)sizeof tmp - 1; i++) {
        char c = tmp[i];
        if (SO_DIGIT(c) < 10u || c == '-' || c == '+' || c == 'e') out[k++] = c;
        else if (k && out[k - 1] != '.') out[k++] = '.';   /* the radix: one or more bytes */
    }
    out[k] = '\0';
    return k;
}

/* The fast paths: exact integer arithmetic where 128 bits hold every product, the C library for the
   rest. Their reason is benchmarks/README.md; their check, tests/test_measurement.py against Python's
   own (independent) conversions. */
#if defined(__SIZEOF_INT128__)
__extension__ typedef unsigned __int128 so_u128;
#define SO_E16 UINT64_C(10000000000000000)

static uint64_t pow5(int k)   /* k <= 27 */
{
    uint64_t r = 1, b = 5;
    for (; k; k >>= 1, b *= b)
        if (k & 1) r *= b;
    return r;
}

/* The sign of w / 10^K - c 2^e (c < 2^56, K <= 27, p5 = 5^K): w against c 5^K 2^(e+K); 2 when 128 bits
   do not hold it. */
static int cmp_scaled(uint64_t w, int K, uint64_t p5, uint64_t c, int e)
{
    so_u128 a = w, b = (so_u128)c * p5;
    int s = e + K;
    if (s > 8 || s < -63) return 2;
    if (s >= 0) b <<= s;
    else a <<= -s;
    return a < b ? -1 : a > b;
}

static const double so_pow10[23] = {1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13,
                                    1e14, 1e15, 1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* w 10^q correctly rounded (w < 2^64), or 0 when left to strtod: w <= 2^53 and |q| <= 22 is one
   rounding of exact operands (Clinger); for -27 <= q < 0 a close guess is moved to the double whose
   rounding interval holds w 10^q, by exact comparisons with the midpoints on either side. */
static int decimal_fast(uint64_t w, int64_t q, double *out)
{
    uint64_t bits, p5;
    double d;
    int K, step;
    if (w == 0) { *out = 0.0; return 1; }
    if (FLT_EVAL_METHOD != 0 || q > 22 || q < -27) return 0;
    if (w <= (UINT64_C(1) << 53) && q >= -22) {
        *out = q < 0 ? (double)w / so_pow10[-q] : (double)w * so_pow10[q];
        return 1;
    }
    if (q >= 0) return 0;
    K = (int)-q;
    p5 = pow5(K);
    d = K <= 22 ? (double)w / so_pow10[K] : (double)w / so_pow10[22] / so_pow10[K - 22];
    memcpy(&bits, &d, sizeof bits);
    for (step = 0; step < 4 && (bits >> 52) > 1; step++) {
        uint64_t D = (bits & ((UINT64_C(1) << 52) - 1)) | (UINT64_C(1) << 52);
        int F = (int)(bits >> 52) - 1075;
        int up = cmp_scaled(w, K, p5, 2 * D + 1, F - 1);
        int down = D == (UINT64_C(1) << 52) ? cmp_scaled(w, K, p5, 4 * D - 1, F - 2) : cmp_scaled(w, K, p5, 2 * D - 1, F - 1);
        if (up == 2 || down == 2) return 0;
        if (up > 0 || (up == 0 && (D & 1))) bits++;
        else if (down < 0 || (down == 0 && (D & 1))) bits--;
        else { memcpy(out, &bits, sizeof bits); return 1; }
    }
    return 0;
}

/* "%.17g" of |x| (normal, about 1e-11 <= |x| < 1e17: 10^p with 0 <= p <= 27 scales it to 17 digits)
   into o: N = round(|x| 10^p), exact from |x| = M 2^E as (M 5^p) 2^(E+p), ties to even. Returns the
   length, or 0 when left to snprintf. */
static size_t format_17g_fast(double x, char *o)
{
    uint64_t bits, M, N;
    so_u128 P = 0;
    int E, k, p, i, nd = 17;
    char d[17];
    size_t n = 0;
    memcpy(&bits, &x, sizeof bits);
    if (((bits >> 52) & 0x7ff) == 0) return 0;
    M = (bits & ((UINT64_C(1) << 52) - 1)) | (UINT64_C(1) << 52);
    E = (int)((bits >> 52) & 0x7ff) - 1075;
    k = E + 52 >= 0 ? ((E + 52) * 78913) >> 18 : -((-(E + 52) * 78913 + 262143) >> 18);   /* floor(log10 2^(E+52)) */
    for (i = 0; i < 2; i++, k++) {   /* k is floor(log10 |x|) or one less */
        int s;
        p = 16 - k;
        if (p < 0 || p > 27) return 0;
        P = (so_u128)M * pow5(p);
        s = E + p;
        if (s >= 0) {
            if (s > 8) return 0;
            P <<= s;
        } else {
            so_u128 rem = P & (((so_u128)1 << -s) - 1), half = (so_u128)1 << (-s - 1);
            P >>= -s;
            if (rem > half || (rem == half && (P & 1))) P++;
        }
        if (P <= 10 * SO_E16) break;
    }
    if (P > 10 * SO_E16 || P < SO_E16) return 0;
    N = (uint64_t)P;
    if (N == 10 * SO_E16) { N = SO_E16; k++; }
    if (k > 16) return 0;   /* 1e+17: exponent notation, left to snprintf */
    for (i = 16; i >= 0; i--, N /= 10) d[i] = (char)('0' + (int)(N % 10));
    while (nd > 1 && d[nd - 1] == '0') nd--;
    if (x < 0) o[n++] = '-';
    if (k < -4) {   /* only down to 1e-11 here: a two-digit exponent */
        o[n++] = d[0];
        if (nd > 1) { o[n++] = '.'; memcpy(o + n, d + 1, (size_t)nd - 1); n += (size_t)nd - 1; }
        o[n++] = 'e'; o[n++] = '-'; o[n++] = (char)('0' + -k / 10); o[n++] = (char)('0' + -k % 10);
    } else if (k >= 0) {
        memcpy(o + n, d, (size_t)k + 1);
        n += (size_t)k + 1;
        if (nd > k + 1) { o[n++] = '.'; memcpy(o + n, d + k + 1, (size_t)(nd - k - 1)); n += (size_t)(nd - k - 1); }
    } else {
        o[n++] = '0'; o[n++] = '.';
        for (i = 0; i < -k - 1; i++) o[n++] = '0';
        memcpy(o + n, d, (size_t)nd);
        n += (size_t)nd;
    }
    return n;
}
#else
static int decimal_fast(uint64_t w, int64_t q, double *out) { (void)w; (void)q; (void)out; return 0; }
static size_t format_17g_fast(double x, char *o) { (void)x; (void)o; return 0; }
#endif

/* x as C's (and Python's) "%.17g"; "nan" for every NaN. Returns the length (out: 40 bytes). */
static size_t format_17g(double x, char *out)
{
    size_t n;
    if (x != x) { memcpy(out, "nan", 4); return 3; }
    if (x == HUGE_VAL) { memcpy(out, "inf", 4); return 3; }
    if (x == -HUGE_VAL) { memcpy(out, "-inf", 5); return 4; }
    if (x == 0.0 && signbit(x)) { memcpy(out, "-0", 3); return 2; }
    if (x == 0.0) { memcpy(out, "0", 2); return 1; }
    n = format_17g_fast(x, out);
    return n ? n : format_double(out, "%.*g", 17, x);
}

/* Python's "%d" % x for a float: int(x) (truncation). Returns the length, or 0 for a NaN or infinity
   (out: 400 bytes). */
static size_t format_int(double x, char *out)
{
    double t;
    int n;
    if (!isfinite(x)) return 0;
    t = x < 0 ? ceil(x) : floor(x);
    if (t == 0.0) t = 0.0;   /* -0.0 is written 0 */
    if (t > -9.2e18 && t < 9.2e18) {
        char tmp[24];
        int64_t v = (int64_t)t;
        uint64_t u = v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
        size_t k = 0, len = 0;
        do { tmp[k++] = (char)('0' + (int)(u % 10u)); u /= 10u; } while (u);
        if (v < 0) out[len++] = '-';
        while (k) out[len++] = tmp[--k];
        return len;
    }
    n = snprintf(out, 400, "%.0f", t);   /* a whole double: exact digits, no radix */
    return n > 0 ? (size_t)n : 0;
}

enum { SO_NUM_OK = 0, SO_NUM_NONFINITE = 1, SO_NUM_BAD = -1 };

static int lower_is(const char *p, const char *word)
{
    for (; *word; p++, word++)
        if (*p != *word && *p != (char)(*word - 32)) return 0;
    return 1;
}

/* Parses one number at p (Python's float() grammar for decimals) and returns the end of it; kind
   SO_NUM_BAD (and p) when there is none. What follows is for the caller to check. The text must end
   in a byte that is not part of a number (a NUL at the latest). */
static char *parse_number(char *p, so_locale loc, double *out, int *kind)
{
    char *start = p, *digits, *end;
    size_t nd = 0;
    uint64_t w = 0;
    int64_t ex = 0, nfrac = 0;
    int nsig = 0, neg = *p == '-', eneg = 0;
    if (*p == '-' || *p == '+') p++;
    digits = p;
    for (; SO_DIGIT(*p) < 10u; p++, nd++)
        if ((w || *p != '0') && ++nsig <= 19) w = w * 10u + SO_DIGIT(*p);
    if (*p == '.')
        for (p++; SO_DIGIT(*p) < 10u; p++, nd++, nfrac++)
            if ((w || *p != '0') && ++nsig <= 19) w = w * 10u + SO_DIGIT(*p);
    if (nd == 0) {
        *kind = SO_NUM_NONFINITE;
        if (lower_is(digits, "infinity")) { *out = neg ? -HUGE_VAL : HUGE_VAL; return digits + 8; }
        if (lower_is(digits, "inf")) { *out = neg ? -HUGE_VAL : HUGE_VAL; return digits + 3; }
        if (lower_is(digits, "nan")) { *out = NAN; return digits + 3; }
        *kind = SO_NUM_BAD;
        return start;
    }
    if (*p == 'e' || *p == 'E') {
        char *x = p + 1;
        if (*x == '-' || *x == '+') eneg = *x++ == '-';
        if (SO_DIGIT(*x) < 10u) {
            for (; SO_DIGIT(*x) < 10u; x++)
                if (ex < 100000) ex = ex * 10 + (int64_t)SO_DIGIT(*x);
            p = x;
        }   /* else "1e": p stays at the 'e', which the caller refuses */
    }
    if (nsig <= 19 && decimal_fast(w, (eneg ? -ex : ex) - nfrac, out)) {
        if (neg) *out = -*out;
        *kind = SO_NUM_OK;
        return p;
    }
    *out = so_strtod(start, &end, loc);
    if (end != p) { *kind = SO_NUM_BAD; return start; }   /* strtod read on: "0x1p3" */
    *kind = isfinite(*out) ? SO_NUM_OK : SO_NUM_NONFINITE;
    return p;
}

/* The p significant digits of x (> 0, finite): ds (p chars) and the decimal exponent of the first. */
static int dec_digits(double x, int p, char *ds, int *exp10)
{
    char tmp[40];
    int i, k = 0, n = (int)format_double(tmp, "%.*e", p - 1, x);
    for (i = 0; i < n && tmp[i] != 'e'; i++)
        if (SO_DIGIT(tmp[i]) < 10u) ds[k++] = tmp[i];
    if (k != p || i >= n) return -1;
    *exp10 = atoi(tmp + i + 1);
    return 0;
}

static int digits_read_back(const char *ds, int p, int exp10, double x, so_locale loc)
{
    char tmp[48];
    snprintf(tmp, sizeof tmp, "%c.%.*se%d", ds[0], p - 1, ds + 1, exp10);
    return so_strtod(tmp, NULL, loc) == x;
}

/* ds (p digits) plus or minus one unit in its last place; the exponent follows a carry. */
static int digits_step(char *ds, int p, int *exp10, int up)
{
    int i;
    if (up) {
        for (i = p - 1; i >= 0 && ds[i] == '9'; i--) ds[i] = '0';
        if (i < 0) { ds[0] = '1'; (*exp10)++; } else ds[i]++;
        return 0;
    }
    for (i = p - 1; i >= 0 && ds[i] == '0'; i--) ds[i] = '9';
    if (i < 0) return -1;
    ds[i]--;
    return ds[0] == '0' ? -1 : 0;   /* 1000… - 1: fewer digits, found by a shorter p already */
}

/* The shortest digits of x (> 0, finite) that read back, the closest of those: Python's repr. At a
   power of two the closest 16 digits may miss where a neighbour reads back. Returns p, or 0. */
static int shortest_digits(double x, char *ds, int *e, so_locale loc)
{
    int p, up;
    for (p = 1; p <= 17; p++) {
        if (dec_digits(x, p, ds, e)) return 0;
        if (digits_read_back(ds, p, *e, x, loc)) return p;
        for (up = 0; p == 16 && up < 2; up++) {
            char alt[20];
            int ea = *e;
            memcpy(alt, ds, (size_t)p);
            if (!digits_step(alt, p, &ea, up) && digits_read_back(alt, p, ea, x, loc)) {
                memcpy(ds, alt, (size_t)p);
                *e = ea;
                return p;
            }
        }
    }
    return 0;
}

/* Python's repr() of a float: fixed-point with ".0" for -4 <= exponent < 16, else d.ddde±XX. */
static void msg_repr_double(so_msg *m, double x)
{
    char ds[20], out[48];
    int e = 0, nd, i;
    size_t n = 0;
    so_locale loc;
    if (x != x) { msg_str(m, "nan"); return; }
    if (x == HUGE_VAL || x == -HUGE_VAL) { msg_str(m, x > 0 ? "inf" : "-inf"); return; }
    if (x == 0.0) { msg_str(m, signbit(x) ? "-0.0" : "0.0"); return; }
    if (x < 0) { out[n++] = '-'; x = -x; }
    loc = so_c_locale();
    nd = loc ? shortest_digits(x, ds, &e, loc) : 0;
    if (loc) so_free_locale(loc);
    if (!nd) {   /* no locale object: the 17 digits, which always read back */
        msg_put(m, out, n);
        n = format_17g(x, out);
        msg_put(m, out, n);
        return;
    }
    while (nd > 1 && ds[nd - 1] == '0') nd--;
    if (e >= 16 || e < -4) {
        int ae = e < 0 ? -e : e;
        out[n++] = ds[0];
        if (nd > 1) { out[n++] = '.'; for (i = 1; i < nd; i++) out[n++] = ds[i]; }
        n += (size_t)snprintf(out + n, sizeof out - n, "e%c%02d", e < 0 ? '-' : '+', ae);
    } else if (e >= 0) {
        for (i = 0; i <= e; i++) out[n++] = i < nd ? ds[i] : '0';
        out[n++] = '.';
        if (nd > e + 1) for (i = e + 1; i < nd; i++) out[n++] = ds[i];
        else out[n++] = '0';
    } else {
        out[n++] = '0'; out[n++] = '.';
        for (i = 0; i < -e - 1; i++) out[n++] = '0';
        for (i = 0; i < nd; i++) out[n++] = ds[i];
    }
    msg_put(m, out, n);
}

/* Python's repr() of a double into out (at least 32 bytes): for messages elsewhere in the core. */
const char *so_repr_double(double x, char *out, size_t len)
{
    so_msg m;
    msg_init(&m, out, len);
    msg_repr_double(&m, x);
    return out;
}

double so_strtod_c(const char *s, char **end)
{
    so_locale loc = so_c_locale();
    double v = loc ? so_strtod(s, end, loc) : strtod(s, end);
    if (loc) so_free_locale(loc);
    return v;
}

static void msg_g9(so_msg *m, double x)
{
    char tmp[40];
    format_double(tmp, "%.*g", 9, x);
    msg_str(m, tmp);
}

/* "{path}, line {L}, column {j} ({name}): " */
static void msg_at(so_msg *m, const char *path, int64_t line, int64_t col, const char *name, size_t name_len)
{
    msg_str(m, path);
    msg_str(m, ", line ");
    msg_i64(m, line);
    if (col > 0) {
        msg_str(m, ", column ");
        msg_i64(m, col);
        msg_str(m, " (");
        msg_put(m, name, name_len);
        msg_str(m, ")");
    }
    msg_str(m, ": ");
}

/* ======================================================================== files */

#ifdef _WIN32
static wchar_t *so_widen(const char *s)
{
    wchar_t *w;
    int n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, s, -1, NULL, 0);
    if (n <= 0) return NULL;
    w = (wchar_t *)malloc((size_t)n * sizeof(wchar_t));
    if (w) MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, s, -1, w, n);
    return w;
}
#endif

static FILE *so_fopen(const char *path, const char *mode)
{
#ifdef _WIN32
    wchar_t wmode[8], *w = so_widen(path);
    FILE *f = NULL;
    int i;
    for (i = 0; mode[i] && i < 7; i++) wmode[i] = (wchar_t)mode[i];
    wmode[i] = 0;
    if (w) f = _wfopen(w, wmode);
    free(w);
    return f;
#else
    return fopen(path, mode);
#endif
}

static void so_remove(const char *path)
{
#ifdef _WIN32
    wchar_t *w = so_widen(path);
    if (w) { _wremove(w); free(w); }
#else
    remove(path);
#endif
}

static int so_replace(const char *from, const char *to)
{
#ifdef _WIN32
    int ok = 0;
    wchar_t *wf = so_widen(from), *wt = so_widen(to);
    if (wf && wt) ok = MoveFileExW(wf, wt, MOVEFILE_REPLACE_EXISTING) != 0;
    free(wf);
    free(wt);
    return ok ? 0 : -1;
#else
    return rename(from, to) == 0 ? 0 : -1;
#endif
}

/* The file, read in blocks of SO_BLOCK bytes into one reused buffer (grown only for a longer line):
   [pos, len) holds the bytes not yet consumed, followed by a NUL and SO_PAD zero bytes. */
#ifndef SO_BLOCK
#define SO_BLOCK ((size_t)8 << 20)   /* may be set smaller to test the block boundaries */
#endif
#define SO_PAD 16

typedef struct {
    FILE *f;
    char *buf;
    size_t cap, len, pos;
    int eof;
    long size;      /* the file size from ftell, or -1 */
} so_stream;

static int out_of_memory(so_msg *msg, const char *path)
{
    msg->len = 0;
    if (msg->buf) msg->buf[0] = '\0';
    msg_str(msg, path);
    msg_str(msg, ": out of memory");
    return SO_CSV_ENOMEM;
}

static int stream_open(so_stream *S, const char *path, so_msg *msg)
{
    memset(S, 0, sizeof *S);
    S->size = -1;
    S->f = so_fopen(path, "rb");
    if (!S->f) {
        msg_str(msg, path);
        msg_str(msg, ": no such file");
        return SO_CSV_ENOFILE;
    }
    if (fseek(S->f, 0, SEEK_END) == 0) S->size = ftell(S->f);   /* a hint (long: -1 beyond 2 GB on Windows) */
    if (fseek(S->f, 0, SEEK_SET) != 0) rewind(S->f);
    S->cap = SO_BLOCK;
    if (S->size >= 0 && (unsigned long)S->size < (unsigned long)SO_BLOCK) S->cap = (size_t)S->size + 64;
    S->buf = (char *)malloc(S->cap + 1 + SO_PAD);
    if (!S->buf) return out_of_memory(msg, path);
    memset(S->buf, 0, 1 + SO_PAD);
    return 0;
}

/* Reads more: keeps [pos, len), moved to the front; grows the buffer when it is full. */
static int stream_fill(so_stream *S, const char *path, so_msg *msg)
{
    size_t got;
    if (S->pos) {
        memmove(S->buf, S->buf + S->pos, S->len - S->pos);
        S->len -= S->pos;
        S->pos = 0;
    }
    if (S->len == S->cap) {
        char *nb = S->cap <= ((size_t)-1 - 1 - SO_PAD) / 2 ? (char *)realloc(S->buf, 2 * S->cap + 1 + SO_PAD) : NULL;
        if (!nb) return out_of_memory(msg, path);
        S->buf = nb;
        S->cap *= 2;
    }
    got = fread(S->buf + S->len, 1, S->cap - S->len, S->f);
    S->len += got;
    memset(S->buf + S->len, 0, 1 + SO_PAD);
    if (got == 0) {
        if (ferror(S->f)) {
            int e = errno;
            msg_str(msg, path);
#ifdef EISDIR
            if (e == EISDIR) { msg_str(msg, ": no such file"); return SO_CSV_ENOFILE; }
#endif
            (void)e;
            msg_str(msg, ": read error");
            return SO_CSV_EIO;
        }
        S->eof = 1;
    }
    return 0;
}

/* ======================================================================== the header */

typedef struct {
    const char *s;     /* the stripped name (in the names buffer) */
    size_t len;
    int32_t col;       /* 0-based header position */
} so_name;

static int cmp_name(const void *a, const void *b)
{
    const so_name *x = (const so_name *)a, *y = (const so_name *)b;
    size_t n = x->len < y->len ? x->len : y->len;
    int c = memcmp(x->s, y->s, n);
    if (c) return c;
    if (x->len != y->len) return x->len < y->len ? -1 : 1;
    return x->col < y->col ? -1 : x->col > y->col;
}

/* Sort key of a family member: the number of its digit suffix, ties by header position. */
static int cmp_suffix(const void *a, const void *b)
{
    const so_name *x = (const so_name *)a, *y = (const so_name *)b;   /* s, len: the digits */
    const char *p = x->s, *q = y->s;
    size_t n = x->len, m = y->len;
    int c;
    while (n > 1 && *p == '0') { p++; n--; }
    while (m > 1 && *q == '0') { q++; m--; }
    if (n != m) return n < m ? -1 : 1;
    c = memcmp(p, q, n);
    if (c) return c;
    return x->col < y->col ? -1 : x->col > y->col;
}

static int32_t find_name(const so_name *sorted, int32_t c, const char *s, size_t len)
{
    int32_t lo = 0, hi = c;
    while (lo < hi) {
        int32_t mid = lo + (hi - lo) / 2;
        so_name key;
        int cmp;
        key.s = s; key.len = len; key.col = sorted[mid].col;
        cmp = cmp_name(&sorted[mid], &key);
        if (cmp < 0) lo = mid + 1;
        else if (cmp > 0) hi = mid;
        else return sorted[mid].col;
    }
    return -1;
}

static int is_member(const so_name *nm, const char *base, size_t plen)   /* base<digits> */
{
    size_t i;
    if (nm->len <= plen || memcmp(nm->s, base, plen) != 0) return 0;
    for (i = plen; i < nm->len; i++)
        if (SO_DIGIT(nm->s[i]) >= 10u) return 0;
    return 1;
}

static int is_blank_byte(unsigned char c) { return c == ' ' || (c >= 9 && c <= 13) || (c >= 0x1c && c <= 0x1f); }

/* ======================================================================== the reader */

typedef struct {
    const char *path;
    so_msg *msg;
    so_locale loc;
    so_stream S;
    char *names;                /* the stripped header names */
    so_name *cols, *sorted, *tmp;
    int32_t c;                  /* header columns */
    int32_t *idx[SO_NCOL];      /* per family: the header positions of its columns (c each) */
    double **dst;               /* per column: where its next value goes */
    int32_t *fam;               /* per column: its family, or -1 (ignored) */
    size_t *off, *stride;       /* per column: place in the row, row width */
    double sink;                /* the values of ignored columns */
    size_t cap_rows;
    int64_t rows, line;         /* data lines so far; the physical line being read */
    int64_t *gaps;              /* (row, line) pairs: row k is at line gap.line + k - gap.row */
    size_t ngaps, cap_gaps;
    so_measurement meas;
} so_reader;

static int header_error(so_reader *R, const char *what, const char *name, size_t len)
{
    msg_str(R->msg, R->path);
    msg_str(R->msg, ", line 1: ");
    msg_str(R->msg, what);
    if (name) {
        msg_str(R->msg, "'");
        msg_put(R->msg, name, len);
        msg_str(R->msg, "'");
    }
    return SO_CSV_EFORMAT;
}

/* The fields of the header line, as Python's csv.reader splits them (quotes, "" inside quotes), then
   stripped: R->cols, R->c. */
static int split_header(so_reader *R, char *p, char *hend)
{
    char *q, *w;
    int32_t c = 1, k = 0;
    for (q = p; q < hend; q++) c += (*q == ',');   /* an upper bound */
    R->names = (char *)malloc((size_t)(hend - p) + 1);
    R->cols = (so_name *)calloc((size_t)c, sizeof(so_name));
    R->sorted = (so_name *)calloc((size_t)c, sizeof(so_name));
    R->tmp = (so_name *)calloc((size_t)c, sizeof(so_name));
    for (k = 0; k < SO_NCOL; k++) R->idx[k] = (int32_t *)calloc((size_t)c, sizeof(int32_t));
    for (k = 0; k < SO_NCOL && R->idx[k]; k++) {}
    if (!R->names || !R->cols || !R->sorted || !R->tmp || k < SO_NCOL) return out_of_memory(R->msg, R->path);
    q = p;
    w = R->names;
    for (k = 0; k < c;) {
        char *fs = w, *a, *b;
        int state = 0;   /* 0 start, 1 unquoted, 2 quoted, 3 quote in quoted */
        while (q < hend) {
            char ch = *q++;
            if (state == 2) { if (ch == '"') state = 3; else *w++ = ch; continue; }
            if (state == 3) {
                if (ch == '"') { *w++ = '"'; state = 2; continue; }
                if (ch == ',') break;
                *w++ = ch; state = 1; continue;
            }
            if (ch == ',') break;
            if (state == 0 && ch == '"') { state = 2; continue; }
            *w++ = ch;
            state = 1;
        }
        for (a = fs, b = w; a < b && is_blank_byte((unsigned char)*a);) a++;
        while (b > a && is_blank_byte((unsigned char)b[-1])) b--;
        R->cols[k].s = a;
        R->cols[k].len = (size_t)(b - a);
        R->cols[k].col = k;
        k++;
        if (q >= hend) break;
    }
    R->c = k;
    return 0;
}

/* The columns of family f into R->idx[f]; their count, or -1 after an error. */
static int32_t find_family(so_reader *R, int f, int32_t expect_n)
{
    const so_column *col = &so_columns[f];
    const char *base = col->name;
    size_t bl = strlen(base);
    int32_t j, k = 0, c = R->c, *idx = R->idx[f];
    char nm[64];
    if (col->naming == SO_ONE || col->naming == SO_FAMILY) {
        int32_t at = find_name(R->sorted, c, base, bl);
        if (at >= 0) { idx[0] = at; return 1; }
        if (col->naming == SO_ONE) return header_error(R, "missing column ", base, bl), -1;
    }
    if (col->naming == SO_PARTNER) {
        const so_column *of = &so_columns[col->partner];
        int32_t np = col_width(&R->meas, col->partner);
        size_t ol = strlen(of->name);
        int present = col->required && np > 0;
        for (j = 0; j < c && !present; j++)
            present = (R->cols[j].len == bl && !memcmp(R->cols[j].s, base, bl)) || is_member(&R->cols[j], base, bl);
        for (k = 0; present && k < np; k++) {   /* base + the suffix of the partner's column */
            const so_name *pn = &R->cols[R->idx[col->partner][k]];
            size_t len = bl + pn->len - ol;
            if (len >= sizeof nm) len = sizeof nm - 1;
            memcpy(nm, base, bl);
            memcpy(nm + bl, pn->s + ol, len - bl);
            if ((idx[k] = find_name(R->sorted, c, nm, len)) < 0) return header_error(R, "missing column ", nm, len), -1;
        }
        if (present && col->flag != offsetof(so_measurement, rows)) *(int32_t *)((char *)&R->meas + col->flag) = 1;
        return k;
    }
    for (j = 0; j < c; j++)   /* base<digits>, sorted by number */
        if (is_member(&R->cols[j], base, bl)) {
            R->tmp[k].s = R->cols[j].s + bl;
            R->tmp[k].len = R->cols[j].len - bl;
            R->tmp[k].col = j;
            k++;
        }
    if (k > 1) qsort(R->tmp, (size_t)k, sizeof *R->tmp, cmp_suffix);
    for (j = 0; j < k; j++) idx[j] = R->tmp[j].col;
    if (k == 0 && col->required) return header_error(R, "missing column ", base, bl), -1;
    if (col->naming != SO_INDEXED) return k;
    if (expect_n >= 0 && k != 0 && k != expect_n) {
        msg_str(R->msg, R->path);
        msg_str(R->msg, ", line 1: expected columns ");
        snprintf(nm, sizeof nm, "%s1\xE2\x80\xA6%s%ld, found [", base, base, (long)expect_n);
        msg_str(R->msg, nm);
        for (j = 0; j < k; j++) {
            if (j) msg_str(R->msg, ", ");
            msg_repr_text(R->msg, R->cols[idx[j]].s, R->cols[idx[j]].len);
        }
        msg_str(R->msg, "]");
        return -1;
    }
    for (j = 0; j < k; j++) {   /* exactly base1…base<k> */
        int len = snprintf(nm, sizeof nm, "%s%ld", base, (long)(j + 1));
        if ((idx[j] = find_name(R->sorted, c, nm, (size_t)len)) < 0) return header_error(R, "missing column ", nm, (size_t)len), -1;
    }
    return k;
}

static int parse_header(so_reader *R, char *p, char *eol, int32_t expect_n)
{
    char *hend = eol;
    int32_t j, c;
    int f, rc;
    if (eol - p >= 3 && (unsigned char)p[0] == 0xEF && (unsigned char)p[1] == 0xBB && (unsigned char)p[2] == 0xBF)
        p += 3;
    if (hend > p && hend[-1] == '\r') hend--;
    if ((rc = split_header(R, p, hend)) != 0) return rc;
    c = R->c;
    if (c == 1 && R->cols[0].len == 0)
        return header_error(R, "empty file, expected the header t,F,chi,\xE2\x80\xA6", NULL, 0);
    memcpy(R->sorted, R->cols, (size_t)c * sizeof(so_name));
    qsort(R->sorted, (size_t)c, sizeof(so_name), cmp_name);
    for (j = 1; j < c; j++)
        if (R->sorted[j].len == R->sorted[j - 1].len && !memcmp(R->sorted[j].s, R->sorted[j - 1].s, R->sorted[j].len)) {
            while (p < hend && is_blank_byte((unsigned char)*p)) p++;
            while (hend > p && is_blank_byte((unsigned char)hend[-1])) hend--;
            msg_str(R->msg, R->path);
            msg_str(R->msg, ", line 1: a column name appears twice in ");
            msg_repr_text(R->msg, p, (size_t)(hend - p));
            return SO_CSV_EFORMAT;
        }
    for (f = 0; f < SO_NCOL; f++) {
        int32_t k = find_family(R, f, expect_n);
        if (k < 0) return SO_CSV_EFORMAT;
        if (so_columns[f].naming != SO_PARTNER && so_columns[f].width != offsetof(so_measurement, rows))
            *(int32_t *)((char *)&R->meas + so_columns[f].width) = k;
    }
    return 0;
}

/* The physical line of data row k. */
static int64_t line_of_row(const so_reader *R, int64_t k)
{
    size_t lo = 0, hi = R->ngaps;
    while (lo < hi) {   /* the last gap with row <= k */
        size_t mid = lo + (hi - lo) / 2;
        if (R->gaps[2 * mid] <= k) lo = mid + 1;
        else hi = mid;
    }
    if (lo == 0) return k + 2;
    return R->gaps[2 * (lo - 1) + 1] + (k - R->gaps[2 * (lo - 1)]);
}

/* A line was skipped: the next data row (R->rows) is at line R->line. */
static int note_gap(so_reader *R)
{
    if (R->ngaps && R->gaps[2 * (R->ngaps - 1)] == R->rows) {
        R->gaps[2 * (R->ngaps - 1) + 1] = R->line;
        return 0;
    }
    if (R->ngaps == R->cap_gaps) {
        size_t nc = R->cap_gaps ? 2 * R->cap_gaps : 64;
        int64_t *ng = nc < ((size_t)-1 / 32) ? (int64_t *)realloc(R->gaps, nc * 2 * sizeof(int64_t)) : NULL;
        if (!ng) return out_of_memory(R->msg, R->path);
        R->gaps = ng;
        R->cap_gaps = nc;
    }
    R->gaps[2 * R->ngaps] = R->rows;
    R->gaps[2 * R->ngaps + 1] = R->line;
    R->ngaps++;
    return 0;
}

/* A data line the fast loop did not take: the first error of it, in Python's order (the count of
   values, then a value that is not a number, then one not finite). */
static int diagnose_line(so_reader *R, char *ls, char *end, int64_t line)
{
    char *le = (char *)memchr(ls, '\n', (size_t)(end - ls)), *ce, *fs;
    int64_t count = 1;
    int32_t j;
    int pass;
    if (!le) le = end;
    ce = (char *)memchr(ls, '#', (size_t)(le - ls));
    if (!ce) ce = le;
    for (fs = ls; fs < ce; fs++) count += (*fs == ',');
    if (count != R->c) {
        msg_at(R->msg, R->path, line, 0, NULL, 0);
        msg_i64(R->msg, count);
        msg_str(R->msg, " values, the header has ");
        msg_i64(R->msg, R->c);
        msg_str(R->msg, " columns");
        return SO_CSV_EFORMAT;
    }
    for (pass = 0; pass < 2; pass++) {
        fs = ls;
        for (j = 0; j < R->c; j++) {
            char *fe = (char *)memchr(fs, ',', (size_t)(ce - fs)), *a, *b, *after;
            double v = 0.0;
            int kind = SO_NUM_BAD;
            if (!fe) fe = ce;
            a = fs; b = fe;
            while (a < b && SO_BLANK(*a)) a++;
            while (b > a && SO_BLANK(b[-1])) b--;
            after = a < b ? parse_number(a, R->loc, &v, &kind) : a;
            if (pass == 0 && (kind == SO_NUM_BAD || after != b)) {
                msg_at(R->msg, R->path, line, j + 1, R->cols[j].s, R->cols[j].len);
                msg_repr_text(R->msg, a, (size_t)(b - a));
                msg_str(R->msg, " is not a number");
                return SO_CSV_EFORMAT;
            }
            if (pass == 1 && kind == SO_NUM_NONFINITE) {
                msg_at(R->msg, R->path, line, j + 1, R->cols[j].s, R->cols[j].len);
                msg_str(R->msg, v != v ? "nan" : v > 0 ? "inf" : "-inf");
                msg_str(R->msg, " is not finite");
                return SO_CSV_EFORMAT;
            }
            fs = fe + 1;
        }
    }
    msg_str(R->msg, R->path);   /* not reached: the fast loop stops only at an error */
    msg_str(R->msg, ", line ");
    msg_i64(R->msg, line);
    msg_str(R->msg, ": cannot be read as numbers");
    return SO_CSV_EFORMAT;
}

/* Room for rows rows in every array present; dst[j]: where the next value of column j goes. */
static int reserve_rows(so_reader *R, size_t rows)
{
    so_measurement *M = &R->meas;
    int f;
    int32_t j;
    if (rows <= R->cap_rows) return 0;
    for (f = 0; f < SO_NCOL; f++) {
        double **a = col_array(M, f), *p;
        size_t w = (size_t)col_width(M, f);
        if (!col_present(M, f)) continue;
        if (rows > ((size_t)-1 / sizeof(double)) / w) return out_of_memory(R->msg, R->path);
        if (!(p = (double *)realloc(*a, rows * w * sizeof(double)))) return out_of_memory(R->msg, R->path);
        *a = p;
    }
    R->cap_rows = rows;
    for (j = 0; j < R->c; j++)
        R->dst[j] = R->fam[j] < 0 ? &R->sink : *col_array(M, R->fam[j]) + (size_t)R->rows * R->stride[j] + R->off[j];
    return 0;
}

/* The data lines in [p, end): whole lines (end just after a '\n'), or the last line of the file
   (*end is then the NUL after it). */
static int parse_block(so_reader *R, char *p, char *end)
{
    double **dst = R->dst;
    const size_t *stride = R->stride;
    const int32_t c = R->c;
    int64_t line = R->line, rows = R->rows;
    int32_t j;
    int rc = 0;
    while (p < end) {
        char *ls = p;
        while (SO_BLANK(*p)) p++;
        if (*p == '\n' || *p == '#' || p >= end) {   /* a white or comment line */
            p = (char *)memchr(p, '\n', (size_t)(end - p));
            line++;
            R->line = line;
            R->rows = rows;
            if ((rc = note_gap(R)) != 0) return rc;
            if (!p) break;
            p++;
            continue;
        }
        if ((size_t)rows == R->cap_rows) {
            size_t more = R->cap_rows / 2 > 4096 ? R->cap_rows / 2 : 4096;
            R->rows = rows;
            if ((rc = reserve_rows(R, R->cap_rows + more)) != 0) return rc;
        }
        for (j = 0;; j++) {
            double v;
            int kind;
            char *q;
            while (SO_BLANK(*p)) p++;
            q = parse_number(p, R->loc, &v, &kind);
            if (kind != SO_NUM_OK) return diagnose_line(R, ls, end, line);
            while (SO_BLANK(*q)) q++;
            *dst[j] = v;
            if (j + 1 < c) {
                if (*q != ',') return diagnose_line(R, ls, end, line);
                p = q + 1;
                continue;
            }
            if (*q == '\n') p = q + 1;
            else if (q >= end) p = end;
            else if (*q == '#') {
                p = (char *)memchr(q, '\n', (size_t)(end - q));
                p = p ? p + 1 : end;
            } else return diagnose_line(R, ls, end, line);
            break;
        }
        for (j = 0; j < c; j++) dst[j] += stride[j];
        rows++;
        line++;
    }
    R->line = line;
    R->rows = rows;
    return 0;
}

static int parse_rows(so_reader *R)
{
    so_measurement *M = &R->meas;
    so_stream *S = &R->S;
    int32_t j, c = R->c;
    int f, rc;
    size_t est;
    R->dst = (double **)malloc((size_t)c * sizeof(double *));
    R->fam = (int32_t *)malloc((size_t)c * sizeof(int32_t));
    R->off = (size_t *)calloc((size_t)c, sizeof(size_t));
    R->stride = (size_t *)calloc((size_t)c, sizeof(size_t));
    if (!R->dst || !R->fam || !R->off || !R->stride) return out_of_memory(R->msg, R->path);
    for (j = 0; j < c; j++) R->fam[j] = -1;
    for (f = 0; f < SO_NCOL; f++)
        for (j = 0; col_present(M, f) && j < col_width(M, f); j++) {
            int32_t at = R->idx[f][j];
            R->fam[at] = f;
            R->off[at] = (size_t)j;
            R->stride[at] = (size_t)col_width(M, f);
        }
    /* the first guess of the row count: the file size over the mean length of the lines in hand */
    {
        size_t lines = 0, bytes = S->len - S->pos;
        const char *q = S->buf + S->pos, *e = S->buf + S->len;
        while ((q = (const char *)memchr(q, '\n', (size_t)(e - q))) != NULL) { lines++; q++; }
        if (S->eof) est = lines + 1;
        else if (S->size > 0 && lines > 0) est = (size_t)((double)S->size / (double)bytes * (double)lines * 1.125) + 16;
        else est = 65536;
    }
    if ((rc = reserve_rows(R, est)) != 0) return rc;
    for (;;) {
        char *b = S->buf + S->pos, *e = S->buf + S->len;
        while (e > b && e[-1] != '\n') e--;   /* whole lines only */
        if (e > b) {
            if ((rc = parse_block(R, b, e)) != 0) return rc;
            S->pos = (size_t)(e - S->buf);
        }
        if (S->eof) {
            if (S->pos < S->len && (rc = parse_block(R, S->buf + S->pos, S->buf + S->len)) != 0) return rc;
            break;
        }
        if ((rc = stream_fill(S, R->path, R->msg)) != 0) return rc;
    }
    M->rows = R->rows;
    for (f = 0; R->rows > 0 && (size_t)R->rows < R->cap_rows && f < SO_NCOL; f++) {   /* the spare rows back */
        double **a = col_array(M, f), *p;
        if (*a && (p = (double *)realloc(*a, (size_t)R->rows * (size_t)col_width(M, f) * sizeof(double))) != NULL) *a = p;
    }
    return 0;
}

static int value_error(so_reader *R, int64_t row, int32_t col)
{
    msg_at(R->msg, R->path, line_of_row(R, row), col + 1, R->cols[col].s, R->cols[col].len);
    return SO_CSV_EFORMAT;
}

/* A collision count or time that goes down from row k - 1 to row k (its family f, contact i). */
static int decreases(so_reader *R, int f, int64_t k, int32_t i)
{
    const double *c = *col_array(&R->meas, f);
    int32_t m = R->meas.m;
    char a[400], b[400];
    so_msg tmp;
    value_error(R, k, R->idx[f][i]);
    msg_str(R->msg, so_columns[f].name);
    msg_str(R->msg, " decreases from ");
    if (so_columns[f].integer) {
        a[format_int(c[(k - 1) * m + i], a)] = '\0';
        b[format_int(c[k * m + i], b)] = '\0';
    } else {
        msg_init(&tmp, a, sizeof a);
        msg_repr_double(&tmp, c[(k - 1) * m + i]);
        msg_init(&tmp, b, sizeof b);
        msg_repr_double(&tmp, c[k * m + i]);
    }
    msg_str(R->msg, a);
    msg_str(R->msg, " to ");
    msg_str(R->msg, b);
    return SO_CSV_EFORMAT;
}

static int check_rows(so_reader *R)
{
    so_measurement *M = &R->meas;
    const double *t = M->t;
    int64_t N = M->rows, k;
    int32_t i, m = M->m;
    double h, rel;
    if (N < 2) {
        msg_str(R->msg, R->path);
        msg_str(R->msg, N ? ": only one data line; at least two are needed for the sample period"
                          : ": no data lines after the header");
        return SO_CSV_EFORMAT;
    }
    for (k = 1; k < N; k++)
        if (t[k] - t[k - 1] <= 0.0) {
            value_error(R, k, R->idx[SO_COL_t][0]);
            msg_str(R->msg, "time ");
            msg_repr_double(R->msg, t[k]);
            msg_str(R->msg, " does not increase (previous ");
            msg_repr_double(R->msg, t[k - 1]);
            msg_str(R->msg, ")");
            return SO_CSV_EFORMAT;
        }
    h = (t[N - 1] - t[0]) / (double)(N - 1);
    rel = 1e-6 * h;
    for (k = 1; k < N; k++) {
        double dt = t[k] - t[k - 1], at = fabs(t[k]);
        double tol = rel + 4.0 * (nextafter(at, HUGE_VAL) - at);   /* numpy.spacing */
        if (fabs(dt - h) > tol) {
            value_error(R, k, R->idx[SO_COL_t][0]);
            msg_str(R->msg, "not uniformly sampled (step ");
            msg_g9(R->msg, dt);
            msg_str(R->msg, " s, mean step ");
            msg_g9(R->msg, h);
            msg_str(R->msg, " s)");
            return SO_CSV_EFORMAT;
        }
    }
    M->h = h;
    for (k = 0; k < N; k++)
        for (i = 0; i < m; i++) {
            double v = M->chi[k * m + i];
            if (v != 0.0 && v != 1.0) {
                value_error(R, k, R->idx[SO_COL_chi][i]);
                msg_str(R->msg, "chi must be 0 or 1, got ");
                msg_repr_double(R->msg, v);
                return SO_CSV_EFORMAT;
            }
        }
    if (M->has_collisions) {
        const double *c = M->collisions;
        for (k = 0; k < N; k++)
            for (i = 0; i < m; i++) {
                double v = c[k * m + i];
                if (!(v >= 0.0) || v != floor(v)) {
                    value_error(R, k, R->idx[SO_COL_collisions][i]);
                    msg_str(R->msg, "collisions must be a whole number >= 0, got ");
                    msg_repr_double(R->msg, v);
                    return SO_CSV_EFORMAT;
                }
                if (v > 2147483647.0) {
                    char a[400];
                    value_error(R, k, R->idx[SO_COL_collisions][i]);
                    a[format_int(v, a)] = '\0';
                    msg_str(R->msg, "collisions ");
                    msg_str(R->msg, a);
                    msg_str(R->msg, " is beyond 2147483647, the largest count an FMU's Integer holds");
                    return SO_CSV_EFORMAT;
                }
            }
        for (k = 1; k < N; k++)
            for (i = 0; i < m; i++)
                if (c[k * m + i] < c[(k - 1) * m + i]) return decreases(R, SO_COL_collisions, k, i);
    }
    if (M->has_t_collision) {
        const double *c = M->t_collision;
        for (k = 0; k < N; k++) {
            double limit = t[k] + 1e-9 * (fabs(t[k]) > 1.0 ? fabs(t[k]) : 1.0);
            for (i = 0; i < m; i++)
                if (c[k * m + i] > limit) {
                    value_error(R, k, R->idx[SO_COL_t_collision][i]);
                    msg_str(R->msg, "t_collision ");
                    msg_repr_double(R->msg, c[k * m + i]);
                    msg_str(R->msg, " is later than t = ");
                    msg_repr_double(R->msg, t[k]);
                    return SO_CSV_EFORMAT;
                }
        }
        for (k = 1; k < N; k++)
            for (i = 0; i < m; i++)
                if (c[k * m + i] < c[(k - 1) * m + i]) return decreases(R, SO_COL_t_collision, k, i);
    }
    return 0;
}

void so_measurement_free(so_measurement *meas)
{
    int f;
    if (!meas) return;
    for (f = 0; f < SO_NCOL; f++) free(*col_array(meas, f));
    memset(meas, 0, sizeof *meas);
}

int so_csv_read(const char *path, int32_t expect_n, so_measurement *out, char *err, size_t errlen)
{
    so_msg msg;
    so_reader R;
    int rc = 0, f;
    msg_init(&msg, err, errlen);
    if (out) memset(out, 0, sizeof *out);
    if (!out || !path) {
        msg_str(&msg, "so_csv_read: NULL argument");
        return SO_CSV_EINVAL;
    }
    memset(&R, 0, sizeof R);
    R.path = path;
    R.msg = &msg;
    R.line = 2;
    R.loc = so_c_locale();
    if (!R.loc) return out_of_memory(&msg, path);
    SO_TRY(stream_open(&R.S, path, &msg));
    for (;;) {   /* the header line */
        char *eol = (char *)memchr(R.S.buf, '\n', R.S.len);
        if (eol || R.S.eof) {
            if (!eol) eol = R.S.buf + R.S.len;
            SO_TRY(parse_header(&R, R.S.buf, eol, expect_n));
            R.S.pos = eol < R.S.buf + R.S.len ? (size_t)(eol + 1 - R.S.buf) : R.S.len;
            break;
        }
        SO_TRY(stream_fill(&R.S, path, &msg));
    }
    SO_TRY(parse_rows(&R));
    SO_TRY(check_rows(&R));
    *out = R.meas;
    memset(&R.meas, 0, sizeof R.meas);
done:
    so_measurement_free(&R.meas);
    if (R.S.f) fclose(R.S.f);
    free(R.S.buf);
    so_free_locale(R.loc);
    free(R.names);
    free(R.cols);
    free(R.sorted);
    free(R.tmp);
    for (f = 0; f < SO_NCOL; f++) free(R.idx[f]);
    free(R.dst);
    free(R.fam);
    free(R.off);
    free(R.stride);
    free(R.gaps);
    return rc;
}

/* ======================================================================== the writer */

int64_t so_csv_header(const so_measurement *meas, char *out, size_t outlen)
{
    so_msg msg;
    int f;
    int64_t i, total = 0;
    msg_init(&msg, out, outlen);
    if (!meas || meas->r < 1 || meas->m < 1 || meas->n < 0) return -1;
    for (f = 0; f < SO_NCOL; f++) {
        const so_column *col = &so_columns[f];
        int64_t w = col_width(meas, f);
        int alone = col->naming == SO_ONE || (col->naming != SO_INDEXED && w == 1 &&
                    (col->naming == SO_FAMILY || so_columns[col->partner].naming != SO_INDEXED));
        for (i = 0; col_present(meas, f) && i < w; i++) {
            char tmp[48];
            int n = snprintf(tmp, sizeof tmp, "%s%s", total ? "," : "", col->name);
            if (!alone) n += snprintf(tmp + n, sizeof tmp - (size_t)n, "%lld", (long long)(i + 1));
            msg_str(&msg, tmp);
            total += n;
        }
    }
    return total;
}

typedef struct {
    FILE *f;
    char *buf;
    size_t len, cap;
    int failed;
} so_out;

static void out_flush(so_out *o)
{
    if (o->len && !o->failed && fwrite(o->buf, 1, o->len, o->f) != o->len) o->failed = 1;
    o->len = 0;
}

int so_csv_write(const char *path, const so_measurement *meas, char *err, size_t errlen)
{
    so_msg msg;
    so_out o;
    char *tmp = NULL;
    size_t plen;
    int rc = 0, f, bad_f = -1;
    int64_t N, k, i, hlen, bad_i = 0;
    const char *bad = NULL;
    msg_init(&msg, err, errlen);
    memset(&o, 0, sizeof o);
    if (!path || !meas) {
        msg_str(&msg, "so_csv_write: NULL argument");
        return SO_CSV_EINVAL;
    }
    N = meas->rows;
    if (N < 0 || meas->r < 1 || meas->m < 1 || meas->n < 0) bad = "rows >= 0, r >= 1, m >= 1 and n >= 0";
    for (f = 0; !bad && N > 0 && f < SO_NCOL; f++)
        if (col_present(meas, f) && !*col_array((so_measurement *)meas, f)) bad = "every array of its columns";
    if (bad) {
        msg_str(&msg, path);
        msg_str(&msg, ": cannot write the measurement: it needs ");
        msg_str(&msg, bad);
        return SO_CSV_EINVAL;
    }
    plen = strlen(path);
    hlen = so_csv_header(meas, NULL, 0);
    tmp = (char *)malloc(plen + 6);
    o.cap = ((size_t)1 << 20) + (size_t)hlen + 2;
    o.buf = (char *)malloc(o.cap);
    if (!tmp || !o.buf) {
        rc = out_of_memory(&msg, path);
        goto done;
    }
    memcpy(tmp, path, plen);
    memcpy(tmp + plen, ".part", 6);
    o.f = so_fopen(tmp, "wb");
    if (!o.f) {
        msg_str(&msg, tmp);
        msg_str(&msg, ": cannot be created");
        rc = SO_CSV_EIO;
        goto done;
    }
    o.len = (size_t)so_csv_header(meas, o.buf, o.cap);
    o.buf[o.len++] = '\n';
    for (k = 0; k < N && bad_f < 0; k++) {
        for (f = 0; f < SO_NCOL && bad_f < 0; f++) {
            const double *a = *col_array((so_measurement *)meas, f);
            int64_t w = col_width(meas, f);
            for (i = 0; col_present(meas, f) && i < w; i++) {
                size_t len;
                if (o.cap - o.len < 440) out_flush(&o);
                len = (so_columns[f].integer ? format_int : format_17g)(a[k * w + i], o.buf + o.len);
                if (!len) { bad_f = f; bad_i = i; break; }
                o.len += len;
                o.buf[o.len++] = ',';
            }
        }
        o.buf[o.len - 1] = '\n';
    }
    if (bad_f >= 0) {
        msg_str(&msg, path);
        msg_str(&msg, ": sample ");
        msg_i64(&msg, k - 1);
        msg_str(&msg, ", ");
        msg_str(&msg, so_columns[bad_f].name);
        if (meas->m > 1) msg_i64(&msg, bad_i + 1);
        msg_str(&msg, " = ");
        msg_repr_double(&msg, (*col_array((so_measurement *)meas, bad_f))[(k - 1) * col_width(meas, bad_f) + bad_i]);
        msg_str(&msg, " cannot be written as an integer");
        rc = SO_CSV_EINVAL;
        goto done;
    }
    out_flush(&o);
    if (fclose(o.f) != 0) o.failed = 1;
    o.f = NULL;
    if (o.failed) {
        msg_str(&msg, tmp);
        msg_str(&msg, ": write error");
        rc = SO_CSV_EIO;
        goto done;
    }
    if (so_replace(tmp, path) != 0) {
        msg_str(&msg, path);
        msg_str(&msg, ": cannot be replaced by ");
        msg_str(&msg, tmp);
        rc = SO_CSV_EIO;
        goto done;
    }
done:
    if (o.f) fclose(o.f);
    if (rc && tmp && o.buf) so_remove(tmp);
    free(tmp);
    free(o.buf);
    return rc;
}
