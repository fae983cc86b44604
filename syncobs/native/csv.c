/* syncobs native core: the measurement file of DESIGN §8 — reader with validation, and writer.
 *
 * The reader loads the whole file with fread into one buffer and parses it in place (one pass over
 * the rows; no allocation per value). The messages are those of syncobs.measurement.read_csv, with
 * these deliberate differences:
 *   - line numbers are physical line numbers of the file: the Python reader numbers data rows
 *     (row k is "line k + 2") and so drifts after skipped lines; and where it skips no white or
 *     indented-comment lines (numpy.loadtxt refuses them as "1 values, …"), this reader skips them;
 *   - the first error in file order wins among the per-line errors (wrong count of values, not a
 *     number, not finite); Python reports any not-a-number before any earlier NaN;
 *   - the text of a value that is not a number is quoted stripped of surrounding blanks;
 *   - a file with one data line is refused (Python accepts it with h = NaN);
 *   - the optional collisions / t_collision columns are checked (Python ignores them);
 *   - a UTF-8 byte order mark before the header is skipped (Python then misses the column 't').
 * The order of the checks: header (empty, duplicate names, t, F, chi, the q count, q1…qn and u1…un,
 * collisions…, t_collision…); then line by line, the count of values, numbers, finiteness; no data
 * line, one data line; over all rows: time increases, then time uniform; chi 0 or 1; collisions whole,
 * >= 0 and <= 2^31 - 1 (an FMI Integer), then non-decreasing; t_collision <= t, then non-decreasing (each in row order, then in the
 * order of the contacts).
 *
 * Numbers: exact decimal -> double conversion of up to 19 significant digits (Clinger's fast path,
 * else a 64 x 128-bit product with the powers of five of Lemire's fast_float, with a margin test that
 * hands every doubtful case to strtod), and exact double -> "%.17g" (the same product, the doubtful
 * cases handed to snprintf). strtod and snprintf assume the "C" numeric locale. The module expects
 * IEEE binary64 doubles and is compiled with floating-point contraction off (-ffp-contract=off; for
 * clang also the pragma below), so that the uniformity test rounds exactly as numpy's.
 */
#include "csv.h"

#include <errno.h>
#include <float.h>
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
#endif

#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#endif

#define SO_TRY(x) do { int so_rc_ = (x); if (so_rc_) { rc = so_rc_; goto done; } } while (0)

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
    int k = 0;
    uint64_t u = v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
    char out[24];
    size_t n = 0;
    do { tmp[k++] = (char)('0' + (int)(u % 10u)); u /= 10u; } while (u);
    if (v < 0) out[n++] = '-';
    while (k) out[n++] = tmp[--k];
    msg_put(m, out, n);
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

/* The digits of x (> 0, finite) with p significant digits: ds (p chars, no NUL) and the decimal
   exponent of the first digit. Through snprintf("%.*e") (the "C" locale). */
static int dec_digits(double x, int p, char *ds, int *exp10)
{
    char tmp[40];
    int i, k = 0, n = snprintf(tmp, sizeof tmp, "%.*e", p - 1, x);
    if (n <= 0 || n >= (int)sizeof tmp) return -1;
    for (i = 0; i < n && tmp[i] != 'e' && tmp[i] != 'E'; i++)
        if (tmp[i] >= '0' && tmp[i] <= '9') ds[k++] = tmp[i];
    if (k != p || i >= n) return -1;
    *exp10 = atoi(tmp + i + 1);
    return 0;
}

static int digits_read_back(const char *ds, int p, int exp10, double x)
{
    char tmp[48];
    snprintf(tmp, sizeof tmp, "%c.%.*se%d", ds[0], p - 1, ds + 1, exp10);
    if (p == 1) snprintf(tmp, sizeof tmp, "%ce%d", ds[0], exp10);
    return strtod(tmp, NULL) == x;
}

/* ds (p digits) plus or minus one unit in its last place; the exponent follows a carry. */
static int digits_step(char *ds, int p, int *exp10, int up)
{
    int i;
    if (up) {
        for (i = p - 1; i >= 0 && ds[i] == '9'; i--) ds[i] = '0';
        if (i < 0) { ds[0] = '1'; (*exp10)++; } else ds[i]++;
    } else {
        for (i = p - 1; i >= 0 && ds[i] == '0'; i--) ds[i] = '9';
        if (i < 0) return -1;
        ds[i]--;
        if (ds[0] == '0') return -1;   /* 1000… - 1: fewer digits, found by a shorter p already */
    }
    return 0;
}

/* Python's repr() of a float: the shortest digits that read back (the closest of those), printed
   as fixed-point with ".0" for -4 <= exponent < 16, else d.ddde±XX. */
static void msg_repr_double(so_msg *m, double x)
{
    char ds[20], out[48];
    int p, e = 0, nd, found = 0;
    size_t n = 0;
    if (x != x) { msg_str(m, "nan"); return; }
    if (x == HUGE_VAL) { msg_str(m, "inf"); return; }
    if (x == -HUGE_VAL) { msg_str(m, "-inf"); return; }
    if (x == 0.0) { msg_str(m, signbit(x) ? "-0.0" : "0.0"); return; }
    if (x < 0) { out[n++] = '-'; x = -x; }
    for (p = 1; p <= 17 && !found; p++) {
        if (dec_digits(x, p, ds, &e)) break;
        if (digits_read_back(ds, p, e, x)) { found = 1; break; }
        if (p == 16) {   /* at a power of two the closest p digits may miss where a neighbour reads back */
            char alt[20];
            int ea = e;
            memcpy(alt, ds, 20);
            if (!digits_step(alt, p, &ea, 1) && digits_read_back(alt, p, ea, x)) {
                memcpy(ds, alt, 20); e = ea; found = 1; break;
            }
            memcpy(alt, ds, 20); ea = e;
            if (!digits_step(alt, p, &ea, 0) && digits_read_back(alt, p, ea, x)) {
                memcpy(ds, alt, 20); e = ea; found = 1; break;
            }
        }
    }
    if (!found) {   /* cannot happen with IEEE doubles; %.17g always reads back */
        char tmp[40];
        snprintf(tmp, sizeof tmp, "%.17g", x);
        msg_put(m, out, n);
        msg_str(m, tmp);
        return;
    }
    nd = p;
    while (nd > 1 && ds[nd - 1] == '0') nd--;
    if (e >= -4 && e < 16) {
        if (e >= 0) {
            int i;
            for (i = 0; i <= e; i++) out[n++] = i < nd ? ds[i] : '0';
            out[n++] = '.';
            if (nd > e + 1) for (i = e + 1; i < nd; i++) out[n++] = ds[i];
            else out[n++] = '0';
        } else {
            int i;
            out[n++] = '0'; out[n++] = '.';
            for (i = 0; i < -e - 1; i++) out[n++] = '0';
            for (i = 0; i < nd; i++) out[n++] = ds[i];
        }
    } else {
        int i, ae = e < 0 ? -e : e;
        out[n++] = ds[0];
        if (nd > 1) { out[n++] = '.'; for (i = 1; i < nd; i++) out[n++] = ds[i]; }
        out[n++] = 'e'; out[n++] = e < 0 ? '-' : '+';
        if (ae >= 100) out[n++] = (char)('0' + ae / 100);
        out[n++] = (char)('0' + ae / 10 % 10);
        out[n++] = (char)('0' + ae % 10);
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

static void msg_g9(so_msg *m, double x)
{
    char tmp[40];
    snprintf(tmp, sizeof tmp, "%.9g", x);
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

/* ======================================================================== 64 x 128-bit products */

typedef struct { uint64_t hi, lo; } so_u128;

#if defined(__SIZEOF_INT128__)
__extension__ typedef unsigned __int128 so_uint128_t;
static so_u128 mul64(uint64_t a, uint64_t b)
{
    so_uint128_t p = (so_uint128_t)a * b;
    so_u128 r;
    r.hi = (uint64_t)(p >> 64);
    r.lo = (uint64_t)p;
    return r;
}
#else
static so_u128 mul64(uint64_t a, uint64_t b)
{
    uint64_t a0 = a & 0xffffffffu, a1 = a >> 32, b0 = b & 0xffffffffu, b1 = b >> 32;
    uint64_t p00 = a0 * b0, p01 = a0 * b1, p10 = a1 * b0, p11 = a1 * b1;
    uint64_t mid = (p00 >> 32) + (p01 & 0xffffffffu) + (p10 & 0xffffffffu);
    so_u128 r;
    r.lo = (mid << 32) | (p00 & 0xffffffffu);
    r.hi = p11 + (p01 >> 32) + (p10 >> 32) + (mid >> 32);
    return r;
}
#endif

static int clz64(uint64_t x)   /* x != 0 */
{
#if defined(__GNUC__) || defined(__clang__)
    return __builtin_clzll(x);
#else
    int n = 0;
    while (!(x & (UINT64_C(1) << 63))) { x <<= 1; n++; }
    return n;
#endif
}

/* 128-bit approximations T of 5^q, q = -342..308 (two words each, high first), with 2^127 <= T < 2^128
   and |T - 5^q 2^-e| <= 1 for e = floor(q log2 5) - 127 (the table of fast_float, Lemire 2021). */
static const uint64_t so_pow5_128[651 * 2] = {
    UINT64_C(0xeef453d6923bd65a), UINT64_C(0x113faa2906a13b3f),
    UINT64_C(0x9558b4661b6565f8), UINT64_C(0x4ac7ca59a424c507),
    UINT64_C(0xbaaee17fa23ebf76), UINT64_C(0x5d79bcf00d2df649),
    UINT64_C(0xe95a99df8ace6f53), UINT64_C(0xf4d82c2c107973dc),
    UINT64_C(0x91d8a02bb6c10594), UINT64_C(0x79071b9b8a4be869),
    UINT64_C(0xb64ec836a47146f9), UINT64_C(0x9748e2826cdee284),
    UINT64_C(0xe3e27a444d8d98b7), UINT64_C(0xfd1b1b2308169b25),
    UINT64_C(0x8e6d8c6ab0787f72), UINT64_C(0xfe30f0f5e50e20f7),
    UINT64_C(0xb208ef855c969f4f), UINT64_C(0xbdbd2d335e51a935),
    UINT64_C(0xde8b2b66b3bc4723), UINT64_C(0xad2c788035e61382),
    UINT64_C(0x8b16fb203055ac76), UINT64_C(0x4c3bcb5021afcc31),
    UINT64_C(0xaddcb9e83c6b1793), UINT64_C(0xdf4abe242a1bbf3d),
    UINT64_C(0xd953e8624b85dd78), UINT64_C(0xd71d6dad34a2af0d),
    UINT64_C(0x87d4713d6f33aa6b), UINT64_C(0x8672648c40e5ad68),
    UINT64_C(0xa9c98d8ccb009506), UINT64_C(0x680efdaf511f18c2),
    UINT64_C(0xd43bf0effdc0ba48), UINT64_C(0x0212bd1b2566def2),
    UINT64_C(0x84a57695fe98746d), UINT64_C(0x014bb630f7604b57),
    UINT64_C(0xa5ced43b7e3e9188), UINT64_C(0x419ea3bd35385e2d),
    UINT64_C(0xcf42894a5dce35ea), UINT64_C(0x52064cac828675b9),
    UINT64_C(0x818995ce7aa0e1b2), UINT64_C(0x7343efebd1940993),
    UINT64_C(0xa1ebfb4219491a1f), UINT64_C(0x1014ebe6c5f90bf8),
    UINT64_C(0xca66fa129f9b60a6), UINT64_C(0xd41a26e077774ef6),
    UINT64_C(0xfd00b897478238d0), UINT64_C(0x8920b098955522b4),
    UINT64_C(0x9e20735e8cb16382), UINT64_C(0x55b46e5f5d5535b0),
    UINT64_C(0xc5a890362fddbc62), UINT64_C(0xeb2189f734aa831d),
    UINT64_C(0xf712b443bbd52b7b), UINT64_C(0xa5e9ec7501d523e4),
    UINT64_C(0x9a6bb0aa55653b2d), UINT64_C(0x47b233c92125366e),
    UINT64_C(0xc1069cd4eabe89f8), UINT64_C(0x999ec0bb696e840a),
    UINT64_C(0xf148440a256e2c76), UINT64_C(0xc00670ea43ca250d),
    UINT64_C(0x96cd2a865764dbca), UINT64_C(0x380406926a5e5728),
    UINT64_C(0xbc807527ed3e12bc), UINT64_C(0xc605083704f5ecf2),
    UINT64_C(0xeba09271e88d976b), UINT64_C(0xf7864a44c633682e),
    UINT64_C(0x93445b8731587ea3), UINT64_C(0x7ab3ee6afbe0211d),
    UINT64_C(0xb8157268fdae9e4c), UINT64_C(0x5960ea05bad82964),
    UINT64_C(0xe61acf033d1a45df), UINT64_C(0x6fb92487298e33bd),
    UINT64_C(0x8fd0c16206306bab), UINT64_C(0xa5d3b6d479f8e056),
    UINT64_C(0xb3c4f1ba87bc8696), UINT64_C(0x8f48a4899877186c),
    UINT64_C(0xe0b62e2929aba83c), UINT64_C(0x331acdabfe94de87),
    UINT64_C(0x8c71dcd9ba0b4925), UINT64_C(0x9ff0c08b7f1d0b14),
    UINT64_C(0xaf8e5410288e1b6f), UINT64_C(0x07ecf0ae5ee44dd9),
    UINT64_C(0xdb71e91432b1a24a), UINT64_C(0xc9e82cd9f69d6150),
    UINT64_C(0x892731ac9faf056e), UINT64_C(0xbe311c083a225cd2),
    UINT64_C(0xab70fe17c79ac6ca), UINT64_C(0x6dbd630a48aaf406),
    UINT64_C(0xd64d3d9db981787d), UINT64_C(0x092cbbccdad5b108),
    UINT64_C(0x85f0468293f0eb4e), UINT64_C(0x25bbf56008c58ea5),
    UINT64_C(0xa76c582338ed2621), UINT64_C(0xaf2af2b80af6f24e),
    UINT64_C(0xd1476e2c07286faa), UINT64_C(0x1af5af660db4aee1),
    UINT64_C(0x82cca4db847945ca), UINT64_C(0x50d98d9fc890ed4d),
    UINT64_C(0xa37fce126597973c), UINT64_C(0xe50ff107bab528a0),
    UINT64_C(0xcc5fc196fefd7d0c), UINT64_C(0x1e53ed49a96272c8),
    UINT64_C(0xff77b1fcbebcdc4f), UINT64_C(0x25e8e89c13bb0f7a),
    UINT64_C(0x9faacf3df73609b1), UINT64_C(0x77b191618c54e9ac),
    UINT64_C(0xc795830d75038c1d), UINT64_C(0xd59df5b9ef6a2417),
    UINT64_C(0xf97ae3d0d2446f25), UINT64_C(0x4b0573286b44ad1d),
    UINT64_C(0x9becce62836ac577), UINT64_C(0x4ee367f9430aec32),
    UINT64_C(0xc2e801fb244576d5), UINT64_C(0x229c41f793cda73f),
    UINT64_C(0xf3a20279ed56d48a), UINT64_C(0x6b43527578c1110f),
    UINT64_C(0x9845418c345644d6), UINT64_C(0x830a13896b78aaa9),
    UINT64_C(0xbe5691ef416bd60c), UINT64_C(0x23cc986bc656d553),
    UINT64_C(0xedec366b11c6cb8f), UINT64_C(0x2cbfbe86b7ec8aa8),
    UINT64_C(0x94b3a202eb1c3f39), UINT64_C(0x7bf7d71432f3d6a9),
    UINT64_C(0xb9e08a83a5e34f07), UINT64_C(0xdaf5ccd93fb0cc53),
    UINT64_C(0xe858ad248f5c22c9), UINT64_C(0xd1b3400f8f9cff68),
    UINT64_C(0x91376c36d99995be), UINT64_C(0x23100809b9c21fa1),
    UINT64_C(0xb58547448ffffb2d), UINT64_C(0xabd40a0c2832a78a),
    UINT64_C(0xe2e69915b3fff9f9), UINT64_C(0x16c90c8f323f516c),
    UINT64_C(0x8dd01fad907ffc3b), UINT64_C(0xae3da7d97f6792e3),
    UINT64_C(0xb1442798f49ffb4a), UINT64_C(0x99cd11cfdf41779c),
    UINT64_C(0xdd95317f31c7fa1d), UINT64_C(0x40405643d711d583),
    UINT64_C(0x8a7d3eef7f1cfc52), UINT64_C(0x482835ea666b2572),
    UINT64_C(0xad1c8eab5ee43b66), UINT64_C(0xda3243650005eecf),
    UINT64_C(0xd863b256369d4a40), UINT64_C(0x90bed43e40076a82),
    UINT64_C(0x873e4f75e2224e68), UINT64_C(0x5a7744a6e804a291),
    UINT64_C(0xa90de3535aaae202), UINT64_C(0x711515d0a205cb36),
    UINT64_C(0xd3515c2831559a83), UINT64_C(0x0d5a5b44ca873e03),
    UINT64_C(0x8412d9991ed58091), UINT64_C(0xe858790afe9486c2),
    UINT64_C(0xa5178fff668ae0b6), UINT64_C(0x626e974dbe39a872),
    UINT64_C(0xce5d73ff402d98e3), UINT64_C(0xfb0a3d212dc8128f),
    UINT64_C(0x80fa687f881c7f8e), UINT64_C(0x7ce66634bc9d0b99),
    UINT64_C(0xa139029f6a239f72), UINT64_C(0x1c1fffc1ebc44e80),
    UINT64_C(0xc987434744ac874e), UINT64_C(0xa327ffb266b56220),
    UINT64_C(0xfbe9141915d7a922), UINT64_C(0x4bf1ff9f0062baa8),
    UINT64_C(0x9d71ac8fada6c9b5), UINT64_C(0x6f773fc3603db4a9),
    UINT64_C(0xc4ce17b399107c22), UINT64_C(0xcb550fb4384d21d3),
    UINT64_C(0xf6019da07f549b2b), UINT64_C(0x7e2a53a146606a48),
    UINT64_C(0x99c102844f94e0fb), UINT64_C(0x2eda7444cbfc426d),
    UINT64_C(0xc0314325637a1939), UINT64_C(0xfa911155fefb5308),
    UINT64_C(0xf03d93eebc589f88), UINT64_C(0x793555ab7eba27ca),
    UINT64_C(0x96267c7535b763b5), UINT64_C(0x4bc1558b2f3458de),
    UINT64_C(0xbbb01b9283253ca2), UINT64_C(0x9eb1aaedfb016f16),
    UINT64_C(0xea9c227723ee8bcb), UINT64_C(0x465e15a979c1cadc),
    UINT64_C(0x92a1958a7675175f), UINT64_C(0x0bfacd89ec191ec9),
    UINT64_C(0xb749faed14125d36), UINT64_C(0xcef980ec671f667b),
    UINT64_C(0xe51c79a85916f484), UINT64_C(0x82b7e12780e7401a),
    UINT64_C(0x8f31cc0937ae58d2), UINT64_C(0xd1b2ecb8b0908810),
    UINT64_C(0xb2fe3f0b8599ef07), UINT64_C(0x861fa7e6dcb4aa15),
    UINT64_C(0xdfbdcece67006ac9), UINT64_C(0x67a791e093e1d49a),
    UINT64_C(0x8bd6a141006042bd), UINT64_C(0xe0c8bb2c5c6d24e0),
    UINT64_C(0xaecc49914078536d), UINT64_C(0x58fae9f773886e18),
    UINT64_C(0xda7f5bf590966848), UINT64_C(0xaf39a475506a899e),
    UINT64_C(0x888f99797a5e012d), UINT64_C(0x6d8406c952429603),
    UINT64_C(0xaab37fd7d8f58178), UINT64_C(0xc8e5087ba6d33b83),
    UINT64_C(0xd5605fcdcf32e1d6), UINT64_C(0xfb1e4a9a90880a64),
    UINT64_C(0x855c3be0a17fcd26), UINT64_C(0x5cf2eea09a55067f),
    UINT64_C(0xa6b34ad8c9dfc06f), UINT64_C(0xf42faa48c0ea481e),
    UINT64_C(0xd0601d8efc57b08b), UINT64_C(0xf13b94daf124da26),
    UINT64_C(0x823c12795db6ce57), UINT64_C(0x76c53d08d6b70858),
    UINT64_C(0xa2cb1717b52481ed), UINT64_C(0x54768c4b0c64ca6e),
    UINT64_C(0xcb7ddcdda26da268), UINT64_C(0xa9942f5dcf7dfd09),
    UINT64_C(0xfe5d54150b090b02), UINT64_C(0xd3f93b35435d7c4c),
    UINT64_C(0x9efa548d26e5a6e1), UINT64_C(0xc47bc5014a1a6daf),
    UINT64_C(0xc6b8e9b0709f109a), UINT64_C(0x359ab6419ca1091b),
    UINT64_C(0xf867241c8cc6d4c0), UINT64_C(0xc30163d203c94b62),
    UINT64_C(0x9b407691d7fc44f8), UINT64_C(0x79e0de63425dcf1d),
    UINT64_C(0xc21094364dfb5636), UINT64_C(0x985915fc12f542e4),
    UINT64_C(0xf294b943e17a2bc4), UINT64_C(0x3e6f5b7b17b2939d),
    UINT64_C(0x979cf3ca6cec5b5a), UINT64_C(0xa705992ceecf9c42),
    UINT64_C(0xbd8430bd08277231), UINT64_C(0x50c6ff782a838353),
    UINT64_C(0xece53cec4a314ebd), UINT64_C(0xa4f8bf5635246428),
    UINT64_C(0x940f4613ae5ed136), UINT64_C(0x871b7795e136be99),
    UINT64_C(0xb913179899f68584), UINT64_C(0x28e2557b59846e3f),
    UINT64_C(0xe757dd7ec07426e5), UINT64_C(0x331aeada2fe589cf),
    UINT64_C(0x9096ea6f3848984f), UINT64_C(0x3ff0d2c85def7621),
    UINT64_C(0xb4bca50b065abe63), UINT64_C(0x0fed077a756b53a9),
    UINT64_C(0xe1ebce4dc7f16dfb), UINT64_C(0xd3e8495912c62894),
    UINT64_C(0x8d3360f09cf6e4bd), UINT64_C(0x64712dd7abbbd95c),
    UINT64_C(0xb080392cc4349dec), UINT64_C(0xbd8d794d96aacfb3),
    UINT64_C(0xdca04777f541c567), UINT64_C(0xecf0d7a0fc5583a0),
    UINT64_C(0x89e42caaf9491b60), UINT64_C(0xf41686c49db57244),
    UINT64_C(0xac5d37d5b79b6239), UINT64_C(0x311c2875c522ced5),
    UINT64_C(0xd77485cb25823ac7), UINT64_C(0x7d633293366b828b),
    UINT64_C(0x86a8d39ef77164bc), UINT64_C(0xae5dff9c02033197),
    UINT64_C(0xa8530886b54dbdeb), UINT64_C(0xd9f57f830283fdfc),
    UINT64_C(0xd267caa862a12d66), UINT64_C(0xd072df63c324fd7b),
    UINT64_C(0x8380dea93da4bc60), UINT64_C(0x4247cb9e59f71e6d),
    UINT64_C(0xa46116538d0deb78), UINT64_C(0x52d9be85f074e608),
    UINT64_C(0xcd795be870516656), UINT64_C(0x67902e276c921f8b),
    UINT64_C(0x806bd9714632dff6), UINT64_C(0x00ba1cd8a3db53b6),
    UINT64_C(0xa086cfcd97bf97f3), UINT64_C(0x80e8a40eccd228a4),
    UINT64_C(0xc8a883c0fdaf7df0), UINT64_C(0x6122cd128006b2cd),
    UINT64_C(0xfad2a4b13d1b5d6c), UINT64_C(0x796b805720085f81),
    UINT64_C(0x9cc3a6eec6311a63), UINT64_C(0xcbe3303674053bb0),
    UINT64_C(0xc3f490aa77bd60fc), UINT64_C(0xbedbfc4411068a9c),
    UINT64_C(0xf4f1b4d515acb93b), UINT64_C(0xee92fb5515482d44),
    UINT64_C(0x991711052d8bf3c5), UINT64_C(0x751bdd152d4d1c4a),
    UINT64_C(0xbf5cd54678eef0b6), UINT64_C(0xd262d45a78a0635d),
    UINT64_C(0xef340a98172aace4), UINT64_C(0x86fb897116c87c34),
    UINT64_C(0x9580869f0e7aac0e), UINT64_C(0xd45d35e6ae3d4da0),
    UINT64_C(0xbae0a846d2195712), UINT64_C(0x8974836059cca109),
    UINT64_C(0xe998d258869facd7), UINT64_C(0x2bd1a438703fc94b),
    UINT64_C(0x91ff83775423cc06), UINT64_C(0x7b6306a34627ddcf),
    UINT64_C(0xb67f6455292cbf08), UINT64_C(0x1a3bc84c17b1d542),
    UINT64_C(0xe41f3d6a7377eeca), UINT64_C(0x20caba5f1d9e4a93),
    UINT64_C(0x8e938662882af53e), UINT64_C(0x547eb47b7282ee9c),
    UINT64_C(0xb23867fb2a35b28d), UINT64_C(0xe99e619a4f23aa43),
    UINT64_C(0xdec681f9f4c31f31), UINT64_C(0x6405fa00e2ec94d4),
    UINT64_C(0x8b3c113c38f9f37e), UINT64_C(0xde83bc408dd3dd04),
    UINT64_C(0xae0b158b4738705e), UINT64_C(0x9624ab50b148d445),
    UINT64_C(0xd98ddaee19068c76), UINT64_C(0x3badd624dd9b0957),
    UINT64_C(0x87f8a8d4cfa417c9), UINT64_C(0xe54ca5d70a80e5d6),
    UINT64_C(0xa9f6d30a038d1dbc), UINT64_C(0x5e9fcf4ccd211f4c),
    UINT64_C(0xd47487cc8470652b), UINT64_C(0x7647c3200069671f),
    UINT64_C(0x84c8d4dfd2c63f3b), UINT64_C(0x29ecd9f40041e073),
    UINT64_C(0xa5fb0a17c777cf09), UINT64_C(0xf468107100525890),
    UINT64_C(0xcf79cc9db955c2cc), UINT64_C(0x7182148d4066eeb4),
    UINT64_C(0x81ac1fe293d599bf), UINT64_C(0xc6f14cd848405530),
    UINT64_C(0xa21727db38cb002f), UINT64_C(0xb8ada00e5a506a7c),
    UINT64_C(0xca9cf1d206fdc03b), UINT64_C(0xa6d90811f0e4851c),
    UINT64_C(0xfd442e4688bd304a), UINT64_C(0x908f4a166d1da663),
    UINT64_C(0x9e4a9cec15763e2e), UINT64_C(0x9a598e4e043287fe),
    UINT64_C(0xc5dd44271ad3cdba), UINT64_C(0x40eff1e1853f29fd),
    UINT64_C(0xf7549530e188c128), UINT64_C(0xd12bee59e68ef47c),
    UINT64_C(0x9a94dd3e8cf578b9), UINT64_C(0x82bb74f8301958ce),
    UINT64_C(0xc13a148e3032d6e7), UINT64_C(0xe36a52363c1faf01),
    UINT64_C(0xf18899b1bc3f8ca1), UINT64_C(0xdc44e6c3cb279ac1),
    UINT64_C(0x96f5600f15a7b7e5), UINT64_C(0x29ab103a5ef8c0b9),
    UINT64_C(0xbcb2b812db11a5de), UINT64_C(0x7415d448f6b6f0e7),
    UINT64_C(0xebdf661791d60f56), UINT64_C(0x111b495b3464ad21),
    UINT64_C(0x936b9fcebb25c995), UINT64_C(0xcab10dd900beec34),
    UINT64_C(0xb84687c269ef3bfb), UINT64_C(0x3d5d514f40eea742),
    UINT64_C(0xe65829b3046b0afa), UINT64_C(0x0cb4a5a3112a5112),
    UINT64_C(0x8ff71a0fe2c2e6dc), UINT64_C(0x47f0e785eaba72ab),
    UINT64_C(0xb3f4e093db73a093), UINT64_C(0x59ed216765690f56),
    UINT64_C(0xe0f218b8d25088b8), UINT64_C(0x306869c13ec3532c),
    UINT64_C(0x8c974f7383725573), UINT64_C(0x1e414218c73a13fb),
    UINT64_C(0xafbd2350644eeacf), UINT64_C(0xe5d1929ef90898fa),
    UINT64_C(0xdbac6c247d62a583), UINT64_C(0xdf45f746b74abf39),
    UINT64_C(0x894bc396ce5da772), UINT64_C(0x6b8bba8c328eb783),
    UINT64_C(0xab9eb47c81f5114f), UINT64_C(0x066ea92f3f326564),
    UINT64_C(0xd686619ba27255a2), UINT64_C(0xc80a537b0efefebd),
    UINT64_C(0x8613fd0145877585), UINT64_C(0xbd06742ce95f5f36),
    UINT64_C(0xa798fc4196e952e7), UINT64_C(0x2c48113823b73704),
    UINT64_C(0xd17f3b51fca3a7a0), UINT64_C(0xf75a15862ca504c5),
    UINT64_C(0x82ef85133de648c4), UINT64_C(0x9a984d73dbe722fb),
    UINT64_C(0xa3ab66580d5fdaf5), UINT64_C(0xc13e60d0d2e0ebba),
    UINT64_C(0xcc963fee10b7d1b3), UINT64_C(0x318df905079926a8),
    UINT64_C(0xffbbcfe994e5c61f), UINT64_C(0xfdf17746497f7052),
    UINT64_C(0x9fd561f1fd0f9bd3), UINT64_C(0xfeb6ea8bedefa633),
    UINT64_C(0xc7caba6e7c5382c8), UINT64_C(0xfe64a52ee96b8fc0),
    UINT64_C(0xf9bd690a1b68637b), UINT64_C(0x3dfdce7aa3c673b0),
    UINT64_C(0x9c1661a651213e2d), UINT64_C(0x06bea10ca65c084e),
    UINT64_C(0xc31bfa0fe5698db8), UINT64_C(0x486e494fcff30a62),
    UINT64_C(0xf3e2f893dec3f126), UINT64_C(0x5a89dba3c3efccfa),
    UINT64_C(0x986ddb5c6b3a76b7), UINT64_C(0xf89629465a75e01c),
    UINT64_C(0xbe89523386091465), UINT64_C(0xf6bbb397f1135823),
    UINT64_C(0xee2ba6c0678b597f), UINT64_C(0x746aa07ded582e2c),
    UINT64_C(0x94db483840b717ef), UINT64_C(0xa8c2a44eb4571cdc),
    UINT64_C(0xba121a4650e4ddeb), UINT64_C(0x92f34d62616ce413),
    UINT64_C(0xe896a0d7e51e1566), UINT64_C(0x77b020baf9c81d17),
    UINT64_C(0x915e2486ef32cd60), UINT64_C(0x0ace1474dc1d122e),
    UINT64_C(0xb5b5ada8aaff80b8), UINT64_C(0x0d819992132456ba),
    UINT64_C(0xe3231912d5bf60e6), UINT64_C(0x10e1fff697ed6c69),
    UINT64_C(0x8df5efabc5979c8f), UINT64_C(0xca8d3ffa1ef463c1),
    UINT64_C(0xb1736b96b6fd83b3), UINT64_C(0xbd308ff8a6b17cb2),
    UINT64_C(0xddd0467c64bce4a0), UINT64_C(0xac7cb3f6d05ddbde),
    UINT64_C(0x8aa22c0dbef60ee4), UINT64_C(0x6bcdf07a423aa96b),
    UINT64_C(0xad4ab7112eb3929d), UINT64_C(0x86c16c98d2c953c6),
    UINT64_C(0xd89d64d57a607744), UINT64_C(0xe871c7bf077ba8b7),
    UINT64_C(0x87625f056c7c4a8b), UINT64_C(0x11471cd764ad4972),
    UINT64_C(0xa93af6c6c79b5d2d), UINT64_C(0xd598e40d3dd89bcf),
    UINT64_C(0xd389b47879823479), UINT64_C(0x4aff1d108d4ec2c3),
    UINT64_C(0x843610cb4bf160cb), UINT64_C(0xcedf722a585139ba),
    UINT64_C(0xa54394fe1eedb8fe), UINT64_C(0xc2974eb4ee658828),
    UINT64_C(0xce947a3da6a9273e), UINT64_C(0x733d226229feea32),
    UINT64_C(0x811ccc668829b887), UINT64_C(0x0806357d5a3f525f),
    UINT64_C(0xa163ff802a3426a8), UINT64_C(0xca07c2dcb0cf26f7),
    UINT64_C(0xc9bcff6034c13052), UINT64_C(0xfc89b393dd02f0b5),
    UINT64_C(0xfc2c3f3841f17c67), UINT64_C(0xbbac2078d443ace2),
    UINT64_C(0x9d9ba7832936edc0), UINT64_C(0xd54b944b84aa4c0d),
    UINT64_C(0xc5029163f384a931), UINT64_C(0x0a9e795e65d4df11),
    UINT64_C(0xf64335bcf065d37d), UINT64_C(0x4d4617b5ff4a16d5),
    UINT64_C(0x99ea0196163fa42e), UINT64_C(0x504bced1bf8e4e45),
    UINT64_C(0xc06481fb9bcf8d39), UINT64_C(0xe45ec2862f71e1d6),
    UINT64_C(0xf07da27a82c37088), UINT64_C(0x5d767327bb4e5a4c),
    UINT64_C(0x964e858c91ba2655), UINT64_C(0x3a6a07f8d510f86f),
    UINT64_C(0xbbe226efb628afea), UINT64_C(0x890489f70a55368b),
    UINT64_C(0xeadab0aba3b2dbe5), UINT64_C(0x2b45ac74ccea842e),
    UINT64_C(0x92c8ae6b464fc96f), UINT64_C(0x3b0b8bc90012929d),
    UINT64_C(0xb77ada0617e3bbcb), UINT64_C(0x09ce6ebb40173744),
    UINT64_C(0xe55990879ddcaabd), UINT64_C(0xcc420a6a101d0515),
    UINT64_C(0x8f57fa54c2a9eab6), UINT64_C(0x9fa946824a12232d),
    UINT64_C(0xb32df8e9f3546564), UINT64_C(0x47939822dc96abf9),
    UINT64_C(0xdff9772470297ebd), UINT64_C(0x59787e2b93bc56f7),
    UINT64_C(0x8bfbea76c619ef36), UINT64_C(0x57eb4edb3c55b65a),
    UINT64_C(0xaefae51477a06b03), UINT64_C(0xede622920b6b23f1),
    UINT64_C(0xdab99e59958885c4), UINT64_C(0xe95fab368e45eced),
    UINT64_C(0x88b402f7fd75539b), UINT64_C(0x11dbcb0218ebb414),
    UINT64_C(0xaae103b5fcd2a881), UINT64_C(0xd652bdc29f26a119),
    UINT64_C(0xd59944a37c0752a2), UINT64_C(0x4be76d3346f0495f),
    UINT64_C(0x857fcae62d8493a5), UINT64_C(0x6f70a4400c562ddb),
    UINT64_C(0xa6dfbd9fb8e5b88e), UINT64_C(0xcb4ccd500f6bb952),
    UINT64_C(0xd097ad07a71f26b2), UINT64_C(0x7e2000a41346a7a7),
    UINT64_C(0x825ecc24c873782f), UINT64_C(0x8ed400668c0c28c8),
    UINT64_C(0xa2f67f2dfa90563b), UINT64_C(0x728900802f0f32fa),
    UINT64_C(0xcbb41ef979346bca), UINT64_C(0x4f2b40a03ad2ffb9),
    UINT64_C(0xfea126b7d78186bc), UINT64_C(0xe2f610c84987bfa8),
    UINT64_C(0x9f24b832e6b0f436), UINT64_C(0x0dd9ca7d2df4d7c9),
    UINT64_C(0xc6ede63fa05d3143), UINT64_C(0x91503d1c79720dbb),
    UINT64_C(0xf8a95fcf88747d94), UINT64_C(0x75a44c6397ce912a),
    UINT64_C(0x9b69dbe1b548ce7c), UINT64_C(0xc986afbe3ee11aba),
    UINT64_C(0xc24452da229b021b), UINT64_C(0xfbe85badce996168),
    UINT64_C(0xf2d56790ab41c2a2), UINT64_C(0xfae27299423fb9c3),
    UINT64_C(0x97c560ba6b0919a5), UINT64_C(0xdccd879fc967d41a),
    UINT64_C(0xbdb6b8e905cb600f), UINT64_C(0x5400e987bbc1c920),
    UINT64_C(0xed246723473e3813), UINT64_C(0x290123e9aab23b68),
    UINT64_C(0x9436c0760c86e30b), UINT64_C(0xf9a0b6720aaf6521),
    UINT64_C(0xb94470938fa89bce), UINT64_C(0xf808e40e8d5b3e69),
    UINT64_C(0xe7958cb87392c2c2), UINT64_C(0xb60b1d1230b20e04),
    UINT64_C(0x90bd77f3483bb9b9), UINT64_C(0xb1c6f22b5e6f48c2),
    UINT64_C(0xb4ecd5f01a4aa828), UINT64_C(0x1e38aeb6360b1af3),
    UINT64_C(0xe2280b6c20dd5232), UINT64_C(0x25c6da63c38de1b0),
    UINT64_C(0x8d590723948a535f), UINT64_C(0x579c487e5a38ad0e),
    UINT64_C(0xb0af48ec79ace837), UINT64_C(0x2d835a9df0c6d851),
    UINT64_C(0xdcdb1b2798182244), UINT64_C(0xf8e431456cf88e65),
    UINT64_C(0x8a08f0f8bf0f156b), UINT64_C(0x1b8e9ecb641b58ff),
    UINT64_C(0xac8b2d36eed2dac5), UINT64_C(0xe272467e3d222f3f),
    UINT64_C(0xd7adf884aa879177), UINT64_C(0x5b0ed81dcc6abb0f),
    UINT64_C(0x86ccbb52ea94baea), UINT64_C(0x98e947129fc2b4e9),
    UINT64_C(0xa87fea27a539e9a5), UINT64_C(0x3f2398d747b36224),
    UINT64_C(0xd29fe4b18e88640e), UINT64_C(0x8eec7f0d19a03aad),
    UINT64_C(0x83a3eeeef9153e89), UINT64_C(0x1953cf68300424ac),
    UINT64_C(0xa48ceaaab75a8e2b), UINT64_C(0x5fa8c3423c052dd7),
    UINT64_C(0xcdb02555653131b6), UINT64_C(0x3792f412cb06794d),
    UINT64_C(0x808e17555f3ebf11), UINT64_C(0xe2bbd88bbee40bd0),
    UINT64_C(0xa0b19d2ab70e6ed6), UINT64_C(0x5b6aceaeae9d0ec4),
    UINT64_C(0xc8de047564d20a8b), UINT64_C(0xf245825a5a445275),
    UINT64_C(0xfb158592be068d2e), UINT64_C(0xeed6e2f0f0d56712),
    UINT64_C(0x9ced737bb6c4183d), UINT64_C(0x55464dd69685606b),
    UINT64_C(0xc428d05aa4751e4c), UINT64_C(0xaa97e14c3c26b886),
    UINT64_C(0xf53304714d9265df), UINT64_C(0xd53dd99f4b3066a8),
    UINT64_C(0x993fe2c6d07b7fab), UINT64_C(0xe546a8038efe4029),
    UINT64_C(0xbf8fdb78849a5f96), UINT64_C(0xde98520472bdd033),
    UINT64_C(0xef73d256a5c0f77c), UINT64_C(0x963e66858f6d4440),
    UINT64_C(0x95a8637627989aad), UINT64_C(0xdde7001379a44aa8),
    UINT64_C(0xbb127c53b17ec159), UINT64_C(0x5560c018580d5d52),
    UINT64_C(0xe9d71b689dde71af), UINT64_C(0xaab8f01e6e10b4a6),
    UINT64_C(0x9226712162ab070d), UINT64_C(0xcab3961304ca70e8),
    UINT64_C(0xb6b00d69bb55c8d1), UINT64_C(0x3d607b97c5fd0d22),
    UINT64_C(0xe45c10c42a2b3b05), UINT64_C(0x8cb89a7db77c506a),
    UINT64_C(0x8eb98a7a9a5b04e3), UINT64_C(0x77f3608e92adb242),
    UINT64_C(0xb267ed1940f1c61c), UINT64_C(0x55f038b237591ed3),
    UINT64_C(0xdf01e85f912e37a3), UINT64_C(0x6b6c46dec52f6688),
    UINT64_C(0x8b61313bbabce2c6), UINT64_C(0x2323ac4b3b3da015),
    UINT64_C(0xae397d8aa96c1b77), UINT64_C(0xabec975e0a0d081a),
    UINT64_C(0xd9c7dced53c72255), UINT64_C(0x96e7bd358c904a21),
    UINT64_C(0x881cea14545c7575), UINT64_C(0x7e50d64177da2e54),
    UINT64_C(0xaa242499697392d2), UINT64_C(0xdde50bd1d5d0b9e9),
    UINT64_C(0xd4ad2dbfc3d07787), UINT64_C(0x955e4ec64b44e864),
    UINT64_C(0x84ec3c97da624ab4), UINT64_C(0xbd5af13bef0b113e),
    UINT64_C(0xa6274bbdd0fadd61), UINT64_C(0xecb1ad8aeacdd58e),
    UINT64_C(0xcfb11ead453994ba), UINT64_C(0x67de18eda5814af2),
    UINT64_C(0x81ceb32c4b43fcf4), UINT64_C(0x80eacf948770ced7),
    UINT64_C(0xa2425ff75e14fc31), UINT64_C(0xa1258379a94d028d),
    UINT64_C(0xcad2f7f5359a3b3e), UINT64_C(0x096ee45813a04330),
    UINT64_C(0xfd87b5f28300ca0d), UINT64_C(0x8bca9d6e188853fc),
    UINT64_C(0x9e74d1b791e07e48), UINT64_C(0x775ea264cf55347e),
    UINT64_C(0xc612062576589dda), UINT64_C(0x95364afe032a819e),
    UINT64_C(0xf79687aed3eec551), UINT64_C(0x3a83ddbd83f52205),
    UINT64_C(0x9abe14cd44753b52), UINT64_C(0xc4926a9672793543),
    UINT64_C(0xc16d9a0095928a27), UINT64_C(0x75b7053c0f178294),
    UINT64_C(0xf1c90080baf72cb1), UINT64_C(0x5324c68b12dd6339),
    UINT64_C(0x971da05074da7bee), UINT64_C(0xd3f6fc16ebca5e04),
    UINT64_C(0xbce5086492111aea), UINT64_C(0x88f4bb1ca6bcf585),
    UINT64_C(0xec1e4a7db69561a5), UINT64_C(0x2b31e9e3d06c32e6),
    UINT64_C(0x9392ee8e921d5d07), UINT64_C(0x3aff322e62439fd0),
    UINT64_C(0xb877aa3236a4b449), UINT64_C(0x09befeb9fad487c3),
    UINT64_C(0xe69594bec44de15b), UINT64_C(0x4c2ebe687989a9b4),
    UINT64_C(0x901d7cf73ab0acd9), UINT64_C(0x0f9d37014bf60a11),
    UINT64_C(0xb424dc35095cd80f), UINT64_C(0x538484c19ef38c95),
    UINT64_C(0xe12e13424bb40e13), UINT64_C(0x2865a5f206b06fba),
    UINT64_C(0x8cbccc096f5088cb), UINT64_C(0xf93f87b7442e45d4),
    UINT64_C(0xafebff0bcb24aafe), UINT64_C(0xf78f69a51539d749),
    UINT64_C(0xdbe6fecebdedd5be), UINT64_C(0xb573440e5a884d1c),
    UINT64_C(0x89705f4136b4a597), UINT64_C(0x31680a88f8953031),
    UINT64_C(0xabcc77118461cefc), UINT64_C(0xfdc20d2b36ba7c3e),
    UINT64_C(0xd6bf94d5e57a42bc), UINT64_C(0x3d32907604691b4d),
    UINT64_C(0x8637bd05af6c69b5), UINT64_C(0xa63f9a49c2c1b110),
    UINT64_C(0xa7c5ac471b478423), UINT64_C(0x0fcf80dc33721d54),
    UINT64_C(0xd1b71758e219652b), UINT64_C(0xd3c36113404ea4a9),
    UINT64_C(0x83126e978d4fdf3b), UINT64_C(0x645a1cac083126ea),
    UINT64_C(0xa3d70a3d70a3d70a), UINT64_C(0x3d70a3d70a3d70a4),
    UINT64_C(0xcccccccccccccccc), UINT64_C(0xcccccccccccccccd),
    UINT64_C(0x8000000000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xa000000000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xc800000000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xfa00000000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0x9c40000000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xc350000000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xf424000000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0x9896800000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xbebc200000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xee6b280000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0x9502f90000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xba43b74000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xe8d4a51000000000), UINT64_C(0x0000000000000000),
    UINT64_C(0x9184e72a00000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xb5e620f480000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xe35fa931a0000000), UINT64_C(0x0000000000000000),
    UINT64_C(0x8e1bc9bf04000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xb1a2bc2ec5000000), UINT64_C(0x0000000000000000),
    UINT64_C(0xde0b6b3a76400000), UINT64_C(0x0000000000000000),
    UINT64_C(0x8ac7230489e80000), UINT64_C(0x0000000000000000),
    UINT64_C(0xad78ebc5ac620000), UINT64_C(0x0000000000000000),
    UINT64_C(0xd8d726b7177a8000), UINT64_C(0x0000000000000000),
    UINT64_C(0x878678326eac9000), UINT64_C(0x0000000000000000),
    UINT64_C(0xa968163f0a57b400), UINT64_C(0x0000000000000000),
    UINT64_C(0xd3c21bcecceda100), UINT64_C(0x0000000000000000),
    UINT64_C(0x84595161401484a0), UINT64_C(0x0000000000000000),
    UINT64_C(0xa56fa5b99019a5c8), UINT64_C(0x0000000000000000),
    UINT64_C(0xcecb8f27f4200f3a), UINT64_C(0x0000000000000000),
    UINT64_C(0x813f3978f8940984), UINT64_C(0x4000000000000000),
    UINT64_C(0xa18f07d736b90be5), UINT64_C(0x5000000000000000),
    UINT64_C(0xc9f2c9cd04674ede), UINT64_C(0xa400000000000000),
    UINT64_C(0xfc6f7c4045812296), UINT64_C(0x4d00000000000000),
    UINT64_C(0x9dc5ada82b70b59d), UINT64_C(0xf020000000000000),
    UINT64_C(0xc5371912364ce305), UINT64_C(0x6c28000000000000),
    UINT64_C(0xf684df56c3e01bc6), UINT64_C(0xc732000000000000),
    UINT64_C(0x9a130b963a6c115c), UINT64_C(0x3c7f400000000000),
    UINT64_C(0xc097ce7bc90715b3), UINT64_C(0x4b9f100000000000),
    UINT64_C(0xf0bdc21abb48db20), UINT64_C(0x1e86d40000000000),
    UINT64_C(0x96769950b50d88f4), UINT64_C(0x1314448000000000),
    UINT64_C(0xbc143fa4e250eb31), UINT64_C(0x17d955a000000000),
    UINT64_C(0xeb194f8e1ae525fd), UINT64_C(0x5dcfab0800000000),
    UINT64_C(0x92efd1b8d0cf37be), UINT64_C(0x5aa1cae500000000),
    UINT64_C(0xb7abc627050305ad), UINT64_C(0xf14a3d9e40000000),
    UINT64_C(0xe596b7b0c643c719), UINT64_C(0x6d9ccd05d0000000),
    UINT64_C(0x8f7e32ce7bea5c6f), UINT64_C(0xe4820023a2000000),
    UINT64_C(0xb35dbf821ae4f38b), UINT64_C(0xdda2802c8a800000),
    UINT64_C(0xe0352f62a19e306e), UINT64_C(0xd50b2037ad200000),
    UINT64_C(0x8c213d9da502de45), UINT64_C(0x4526f422cc340000),
    UINT64_C(0xaf298d050e4395d6), UINT64_C(0x9670b12b7f410000),
    UINT64_C(0xdaf3f04651d47b4c), UINT64_C(0x3c0cdd765f114000),
    UINT64_C(0x88d8762bf324cd0f), UINT64_C(0xa5880a69fb6ac800),
    UINT64_C(0xab0e93b6efee0053), UINT64_C(0x8eea0d047a457a00),
    UINT64_C(0xd5d238a4abe98068), UINT64_C(0x72a4904598d6d880),
    UINT64_C(0x85a36366eb71f041), UINT64_C(0x47a6da2b7f864750),
    UINT64_C(0xa70c3c40a64e6c51), UINT64_C(0x999090b65f67d924),
    UINT64_C(0xd0cf4b50cfe20765), UINT64_C(0xfff4b4e3f741cf6d),
    UINT64_C(0x82818f1281ed449f), UINT64_C(0xbff8f10e7a8921a4),
    UINT64_C(0xa321f2d7226895c7), UINT64_C(0xaff72d52192b6a0d),
    UINT64_C(0xcbea6f8ceb02bb39), UINT64_C(0x9bf4f8a69f764490),
    UINT64_C(0xfee50b7025c36a08), UINT64_C(0x02f236d04753d5b4),
    UINT64_C(0x9f4f2726179a2245), UINT64_C(0x01d762422c946590),
    UINT64_C(0xc722f0ef9d80aad6), UINT64_C(0x424d3ad2b7b97ef5),
    UINT64_C(0xf8ebad2b84e0d58b), UINT64_C(0xd2e0898765a7deb2),
    UINT64_C(0x9b934c3b330c8577), UINT64_C(0x63cc55f49f88eb2f),
    UINT64_C(0xc2781f49ffcfa6d5), UINT64_C(0x3cbf6b71c76b25fb),
    UINT64_C(0xf316271c7fc3908a), UINT64_C(0x8bef464e3945ef7a),
    UINT64_C(0x97edd871cfda3a56), UINT64_C(0x97758bf0e3cbb5ac),
    UINT64_C(0xbde94e8e43d0c8ec), UINT64_C(0x3d52eeed1cbea317),
    UINT64_C(0xed63a231d4c4fb27), UINT64_C(0x4ca7aaa863ee4bdd),
    UINT64_C(0x945e455f24fb1cf8), UINT64_C(0x8fe8caa93e74ef6a),
    UINT64_C(0xb975d6b6ee39e436), UINT64_C(0xb3e2fd538e122b44),
    UINT64_C(0xe7d34c64a9c85d44), UINT64_C(0x60dbbca87196b616),
    UINT64_C(0x90e40fbeea1d3a4a), UINT64_C(0xbc8955e946fe31cd),
    UINT64_C(0xb51d13aea4a488dd), UINT64_C(0x6babab6398bdbe41),
    UINT64_C(0xe264589a4dcdab14), UINT64_C(0xc696963c7eed2dd1),
    UINT64_C(0x8d7eb76070a08aec), UINT64_C(0xfc1e1de5cf543ca2),
    UINT64_C(0xb0de65388cc8ada8), UINT64_C(0x3b25a55f43294bcb),
    UINT64_C(0xdd15fe86affad912), UINT64_C(0x49ef0eb713f39ebe),
    UINT64_C(0x8a2dbf142dfcc7ab), UINT64_C(0x6e3569326c784337),
    UINT64_C(0xacb92ed9397bf996), UINT64_C(0x49c2c37f07965404),
    UINT64_C(0xd7e77a8f87daf7fb), UINT64_C(0xdc33745ec97be906),
    UINT64_C(0x86f0ac99b4e8dafd), UINT64_C(0x69a028bb3ded71a3),
    UINT64_C(0xa8acd7c0222311bc), UINT64_C(0xc40832ea0d68ce0c),
    UINT64_C(0xd2d80db02aabd62b), UINT64_C(0xf50a3fa490c30190),
    UINT64_C(0x83c7088e1aab65db), UINT64_C(0x792667c6da79e0fa),
    UINT64_C(0xa4b8cab1a1563f52), UINT64_C(0x577001b891185938),
    UINT64_C(0xcde6fd5e09abcf26), UINT64_C(0xed4c0226b55e6f86),
    UINT64_C(0x80b05e5ac60b6178), UINT64_C(0x544f8158315b05b4),
    UINT64_C(0xa0dc75f1778e39d6), UINT64_C(0x696361ae3db1c721),
    UINT64_C(0xc913936dd571c84c), UINT64_C(0x03bc3a19cd1e38e9),
    UINT64_C(0xfb5878494ace3a5f), UINT64_C(0x04ab48a04065c723),
    UINT64_C(0x9d174b2dcec0e47b), UINT64_C(0x62eb0d64283f9c76),
    UINT64_C(0xc45d1df942711d9a), UINT64_C(0x3ba5d0bd324f8394),
    UINT64_C(0xf5746577930d6500), UINT64_C(0xca8f44ec7ee36479),
    UINT64_C(0x9968bf6abbe85f20), UINT64_C(0x7e998b13cf4e1ecb),
    UINT64_C(0xbfc2ef456ae276e8), UINT64_C(0x9e3fedd8c321a67e),
    UINT64_C(0xefb3ab16c59b14a2), UINT64_C(0xc5cfe94ef3ea101e),
    UINT64_C(0x95d04aee3b80ece5), UINT64_C(0xbba1f1d158724a12),
    UINT64_C(0xbb445da9ca61281f), UINT64_C(0x2a8a6e45ae8edc97),
    UINT64_C(0xea1575143cf97226), UINT64_C(0xf52d09d71a3293bd),
    UINT64_C(0x924d692ca61be758), UINT64_C(0x593c2626705f9c56),
    UINT64_C(0xb6e0c377cfa2e12e), UINT64_C(0x6f8b2fb00c77836c),
    UINT64_C(0xe498f455c38b997a), UINT64_C(0x0b6dfb9c0f956447),
    UINT64_C(0x8edf98b59a373fec), UINT64_C(0x4724bd4189bd5eac),
    UINT64_C(0xb2977ee300c50fe7), UINT64_C(0x58edec91ec2cb657),
    UINT64_C(0xdf3d5e9bc0f653e1), UINT64_C(0x2f2967b66737e3ed),
    UINT64_C(0x8b865b215899f46c), UINT64_C(0xbd79e0d20082ee74),
    UINT64_C(0xae67f1e9aec07187), UINT64_C(0xecd8590680a3aa11),
    UINT64_C(0xda01ee641a708de9), UINT64_C(0xe80e6f4820cc9495),
    UINT64_C(0x884134fe908658b2), UINT64_C(0x3109058d147fdcdd),
    UINT64_C(0xaa51823e34a7eede), UINT64_C(0xbd4b46f0599fd415),
    UINT64_C(0xd4e5e2cdc1d1ea96), UINT64_C(0x6c9e18ac7007c91a),
    UINT64_C(0x850fadc09923329e), UINT64_C(0x03e2cf6bc604ddb0),
    UINT64_C(0xa6539930bf6bff45), UINT64_C(0x84db8346b786151c),
    UINT64_C(0xcfe87f7cef46ff16), UINT64_C(0xe612641865679a63),
    UINT64_C(0x81f14fae158c5f6e), UINT64_C(0x4fcb7e8f3f60c07e),
    UINT64_C(0xa26da3999aef7749), UINT64_C(0xe3be5e330f38f09d),
    UINT64_C(0xcb090c8001ab551c), UINT64_C(0x5cadf5bfd3072cc5),
    UINT64_C(0xfdcb4fa002162a63), UINT64_C(0x73d9732fc7c8f7f6),
    UINT64_C(0x9e9f11c4014dda7e), UINT64_C(0x2867e7fddcdd9afa),
    UINT64_C(0xc646d63501a1511d), UINT64_C(0xb281e1fd541501b8),
    UINT64_C(0xf7d88bc24209a565), UINT64_C(0x1f225a7ca91a4226),
    UINT64_C(0x9ae757596946075f), UINT64_C(0x3375788de9b06958),
    UINT64_C(0xc1a12d2fc3978937), UINT64_C(0x0052d6b1641c83ae),
    UINT64_C(0xf209787bb47d6b84), UINT64_C(0xc0678c5dbd23a49a),
    UINT64_C(0x9745eb4d50ce6332), UINT64_C(0xf840b7ba963646e0),
    UINT64_C(0xbd176620a501fbff), UINT64_C(0xb650e5a93bc3d898),
    UINT64_C(0xec5d3fa8ce427aff), UINT64_C(0xa3e51f138ab4cebe),
    UINT64_C(0x93ba47c980e98cdf), UINT64_C(0xc66f336c36b10137),
    UINT64_C(0xb8a8d9bbe123f017), UINT64_C(0xb80b0047445d4184),
    UINT64_C(0xe6d3102ad96cec1d), UINT64_C(0xa60dc059157491e5),
    UINT64_C(0x9043ea1ac7e41392), UINT64_C(0x87c89837ad68db2f),
    UINT64_C(0xb454e4a179dd1877), UINT64_C(0x29babe4598c311fb),
    UINT64_C(0xe16a1dc9d8545e94), UINT64_C(0xf4296dd6fef3d67a),
    UINT64_C(0x8ce2529e2734bb1d), UINT64_C(0x1899e4a65f58660c),
    UINT64_C(0xb01ae745b101e9e4), UINT64_C(0x5ec05dcff72e7f8f),
    UINT64_C(0xdc21a1171d42645d), UINT64_C(0x76707543f4fa1f73),
    UINT64_C(0x899504ae72497eba), UINT64_C(0x6a06494a791c53a8),
    UINT64_C(0xabfa45da0edbde69), UINT64_C(0x0487db9d17636892),
    UINT64_C(0xd6f8d7509292d603), UINT64_C(0x45a9d2845d3c42b6),
    UINT64_C(0x865b86925b9bc5c2), UINT64_C(0x0b8a2392ba45a9b2),
    UINT64_C(0xa7f26836f282b732), UINT64_C(0x8e6cac7768d7141e),
    UINT64_C(0xd1ef0244af2364ff), UINT64_C(0x3207d795430cd926),
    UINT64_C(0x8335616aed761f1f), UINT64_C(0x7f44e6bd49e807b8),
    UINT64_C(0xa402b9c5a8d3a6e7), UINT64_C(0x5f16206c9c6209a6),
    UINT64_C(0xcd036837130890a1), UINT64_C(0x36dba887c37a8c0f),
    UINT64_C(0x802221226be55a64), UINT64_C(0xc2494954da2c9789),
    UINT64_C(0xa02aa96b06deb0fd), UINT64_C(0xf2db9baa10b7bd6c),
    UINT64_C(0xc83553c5c8965d3d), UINT64_C(0x6f92829494e5acc7),
    UINT64_C(0xfa42a8b73abbf48c), UINT64_C(0xcb772339ba1f17f9),
    UINT64_C(0x9c69a97284b578d7), UINT64_C(0xff2a760414536efb),
    UINT64_C(0xc38413cf25e2d70d), UINT64_C(0xfef5138519684aba),
    UINT64_C(0xf46518c2ef5b8cd1), UINT64_C(0x7eb258665fc25d69),
    UINT64_C(0x98bf2f79d5993802), UINT64_C(0xef2f773ffbd97a61),
    UINT64_C(0xbeeefb584aff8603), UINT64_C(0xaafb550ffacfd8fa),
    UINT64_C(0xeeaaba2e5dbf6784), UINT64_C(0x95ba2a53f983cf38),
    UINT64_C(0x952ab45cfa97a0b2), UINT64_C(0xdd945a747bf26183),
    UINT64_C(0xba756174393d88df), UINT64_C(0x94f971119aeef9e4),
    UINT64_C(0xe912b9d1478ceb17), UINT64_C(0x7a37cd5601aab85d),
    UINT64_C(0x91abb422ccb812ee), UINT64_C(0xac62e055c10ab33a),
    UINT64_C(0xb616a12b7fe617aa), UINT64_C(0x577b986b314d6009),
    UINT64_C(0xe39c49765fdf9d94), UINT64_C(0xed5a7e85fda0b80b),
    UINT64_C(0x8e41ade9fbebc27d), UINT64_C(0x14588f13be847307),
    UINT64_C(0xb1d219647ae6b31c), UINT64_C(0x596eb2d8ae258fc8),
    UINT64_C(0xde469fbd99a05fe3), UINT64_C(0x6fca5f8ed9aef3bb),
    UINT64_C(0x8aec23d680043bee), UINT64_C(0x25de7bb9480d5854),
    UINT64_C(0xada72ccc20054ae9), UINT64_C(0xaf561aa79a10ae6a),
    UINT64_C(0xd910f7ff28069da4), UINT64_C(0x1b2ba1518094da04),
    UINT64_C(0x87aa9aff79042286), UINT64_C(0x90fb44d2f05d0842),
    UINT64_C(0xa99541bf57452b28), UINT64_C(0x353a1607ac744a53),
    UINT64_C(0xd3fa922f2d1675f2), UINT64_C(0x42889b8997915ce8),
    UINT64_C(0x847c9b5d7c2e09b7), UINT64_C(0x69956135febada11),
    UINT64_C(0xa59bc234db398c25), UINT64_C(0x43fab9837e699095),
    UINT64_C(0xcf02b2c21207ef2e), UINT64_C(0x94f967e45e03f4bb),
    UINT64_C(0x8161afb94b44f57d), UINT64_C(0x1d1be0eebac278f5),
    UINT64_C(0xa1ba1ba79e1632dc), UINT64_C(0x6462d92a69731732),
    UINT64_C(0xca28a291859bbf93), UINT64_C(0x7d7b8f7503cfdcfe),
    UINT64_C(0xfcb2cb35e702af78), UINT64_C(0x5cda735244c3d43e),
    UINT64_C(0x9defbf01b061adab), UINT64_C(0x3a0888136afa64a7),
    UINT64_C(0xc56baec21c7a1916), UINT64_C(0x088aaa1845b8fdd0),
    UINT64_C(0xf6c69a72a3989f5b), UINT64_C(0x8aad549e57273d45),
    UINT64_C(0x9a3c2087a63f6399), UINT64_C(0x36ac54e2f678864b),
    UINT64_C(0xc0cb28a98fcf3c7f), UINT64_C(0x84576a1bb416a7dd),
    UINT64_C(0xf0fdf2d3f3c30b9f), UINT64_C(0x656d44a2a11c51d5),
    UINT64_C(0x969eb7c47859e743), UINT64_C(0x9f644ae5a4b1b325),
    UINT64_C(0xbc4665b596706114), UINT64_C(0x873d5d9f0dde1fee),
    UINT64_C(0xeb57ff22fc0c7959), UINT64_C(0xa90cb506d155a7ea),
    UINT64_C(0x9316ff75dd87cbd8), UINT64_C(0x09a7f12442d588f2),
    UINT64_C(0xb7dcbf5354e9bece), UINT64_C(0x0c11ed6d538aeb2f),
    UINT64_C(0xe5d3ef282a242e81), UINT64_C(0x8f1668c8a86da5fa),
    UINT64_C(0x8fa475791a569d10), UINT64_C(0xf96e017d694487bc),
    UINT64_C(0xb38d92d760ec4455), UINT64_C(0x37c981dcc395a9ac),
    UINT64_C(0xe070f78d3927556a), UINT64_C(0x85bbe253f47b1417),
    UINT64_C(0x8c469ab843b89562), UINT64_C(0x93956d7478ccec8e),
    UINT64_C(0xaf58416654a6babb), UINT64_C(0x387ac8d1970027b2),
    UINT64_C(0xdb2e51bfe9d0696a), UINT64_C(0x06997b05fcc0319e),
    UINT64_C(0x88fcf317f22241e2), UINT64_C(0x441fece3bdf81f03),
    UINT64_C(0xab3c2fddeeaad25a), UINT64_C(0xd527e81cad7626c3),
    UINT64_C(0xd60b3bd56a5586f1), UINT64_C(0x8a71e223d8d3b074),
    UINT64_C(0x85c7056562757456), UINT64_C(0xf6872d5667844e49),
    UINT64_C(0xa738c6bebb12d16c), UINT64_C(0xb428f8ac016561db),
    UINT64_C(0xd106f86e69d785c7), UINT64_C(0xe13336d701beba52),
    UINT64_C(0x82a45b450226b39c), UINT64_C(0xecc0024661173473),
    UINT64_C(0xa34d721642b06084), UINT64_C(0x27f002d7f95d0190),
    UINT64_C(0xcc20ce9bd35c78a5), UINT64_C(0x31ec038df7b441f4),
    UINT64_C(0xff290242c83396ce), UINT64_C(0x7e67047175a15271),
    UINT64_C(0x9f79a169bd203e41), UINT64_C(0x0f0062c6e984d386),
    UINT64_C(0xc75809c42c684dd1), UINT64_C(0x52c07b78a3e60868),
    UINT64_C(0xf92e0c3537826145), UINT64_C(0xa7709a56ccdf8a82),
    UINT64_C(0x9bbcc7a142b17ccb), UINT64_C(0x88a66076400bb691),
    UINT64_C(0xc2abf989935ddbfe), UINT64_C(0x6acff893d00ea435),
    UINT64_C(0xf356f7ebf83552fe), UINT64_C(0x0583f6b8c4124d43),
    UINT64_C(0x98165af37b2153de), UINT64_C(0xc3727a337a8b704a),
    UINT64_C(0xbe1bf1b059e9a8d6), UINT64_C(0x744f18c0592e4c5c),
    UINT64_C(0xeda2ee1c7064130c), UINT64_C(0x1162def06f79df73),
    UINT64_C(0x9485d4d1c63e8be7), UINT64_C(0x8addcb5645ac2ba8),
    UINT64_C(0xb9a74a0637ce2ee1), UINT64_C(0x6d953e2bd7173692),
    UINT64_C(0xe8111c87c5c1ba99), UINT64_C(0xc8fa8db6ccdd0437),
    UINT64_C(0x910ab1d4db9914a0), UINT64_C(0x1d9c9892400a22a2),
    UINT64_C(0xb54d5e4a127f59c8), UINT64_C(0x2503beb6d00cab4b),
    UINT64_C(0xe2a0b5dc971f303a), UINT64_C(0x2e44ae64840fd61d),
    UINT64_C(0x8da471a9de737e24), UINT64_C(0x5ceaecfed289e5d2),
    UINT64_C(0xb10d8e1456105dad), UINT64_C(0x7425a83e872c5f47),
    UINT64_C(0xdd50f1996b947518), UINT64_C(0xd12f124e28f77719),
    UINT64_C(0x8a5296ffe33cc92f), UINT64_C(0x82bd6b70d99aaa6f),
    UINT64_C(0xace73cbfdc0bfb7b), UINT64_C(0x636cc64d1001550b),
    UINT64_C(0xd8210befd30efa5a), UINT64_C(0x3c47f7e05401aa4e),
    UINT64_C(0x8714a775e3e95c78), UINT64_C(0x65acfaec34810a71),
    UINT64_C(0xa8d9d1535ce3b396), UINT64_C(0x7f1839a741a14d0d),
    UINT64_C(0xd31045a8341ca07c), UINT64_C(0x1ede48111209a050),
    UINT64_C(0x83ea2b892091e44d), UINT64_C(0x934aed0aab460432),
    UINT64_C(0xa4e4b66b68b65d60), UINT64_C(0xf81da84d5617853f),
    UINT64_C(0xce1de40642e3f4b9), UINT64_C(0x36251260ab9d668e),
    UINT64_C(0x80d2ae83e9ce78f3), UINT64_C(0xc1d72b7c6b426019),
    UINT64_C(0xa1075a24e4421730), UINT64_C(0xb24cf65b8612f81f),
    UINT64_C(0xc94930ae1d529cfc), UINT64_C(0xdee033f26797b627),
    UINT64_C(0xfb9b7cd9a4a7443c), UINT64_C(0x169840ef017da3b1),
    UINT64_C(0x9d412e0806e88aa5), UINT64_C(0x8e1f289560ee864e),
    UINT64_C(0xc491798a08a2ad4e), UINT64_C(0xf1a6f2bab92a27e2),
    UINT64_C(0xf5b5d7ec8acb58a2), UINT64_C(0xae10af696774b1db),
    UINT64_C(0x9991a6f3d6bf1765), UINT64_C(0xacca6da1e0a8ef29),
    UINT64_C(0xbff610b0cc6edd3f), UINT64_C(0x17fd090a58d32af3),
    UINT64_C(0xeff394dcff8a948e), UINT64_C(0xddfc4b4cef07f5b0),
    UINT64_C(0x95f83d0a1fb69cd9), UINT64_C(0x4abdaf101564f98e),
    UINT64_C(0xbb764c4ca7a4440f), UINT64_C(0x9d6d1ad41abe37f1),
    UINT64_C(0xea53df5fd18d5513), UINT64_C(0x84c86189216dc5ed),
    UINT64_C(0x92746b9be2f8552c), UINT64_C(0x32fd3cf5b4e49bb4),
    UINT64_C(0xb7118682dbb66a77), UINT64_C(0x3fbc8c33221dc2a1),
    UINT64_C(0xe4d5e82392a40515), UINT64_C(0x0fabaf3feaa5334a),
    UINT64_C(0x8f05b1163ba6832d), UINT64_C(0x29cb4d87f2a7400e),
    UINT64_C(0xb2c71d5bca9023f8), UINT64_C(0x743e20e9ef511012),
    UINT64_C(0xdf78e4b2bd342cf6), UINT64_C(0x914da9246b255416),
    UINT64_C(0x8bab8eefb6409c1a), UINT64_C(0x1ad089b6c2f7548e),
    UINT64_C(0xae9672aba3d0c320), UINT64_C(0xa184ac2473b529b1),
    UINT64_C(0xda3c0f568cc4f3e8), UINT64_C(0xc9e5d72d90a2741e),
    UINT64_C(0x8865899617fb1871), UINT64_C(0x7e2fa67c7a658892),
    UINT64_C(0xaa7eebfb9df9de8d), UINT64_C(0xddbb901b98feeab7),
    UINT64_C(0xd51ea6fa85785631), UINT64_C(0x552a74227f3ea565),
    UINT64_C(0x8533285c936b35de), UINT64_C(0xd53a88958f87275f),
    UINT64_C(0xa67ff273b8460356), UINT64_C(0x8a892abaf368f137),
    UINT64_C(0xd01fef10a657842c), UINT64_C(0x2d2b7569b0432d85),
    UINT64_C(0x8213f56a67f6b29b), UINT64_C(0x9c3b29620e29fc73),
    UINT64_C(0xa298f2c501f45f42), UINT64_C(0x8349f3ba91b47b8f),
    UINT64_C(0xcb3f2f7642717713), UINT64_C(0x241c70a936219a73),
    UINT64_C(0xfe0efb53d30dd4d7), UINT64_C(0xed238cd383aa0110),
    UINT64_C(0x9ec95d1463e8a506), UINT64_C(0xf4363804324a40aa),
    UINT64_C(0xc67bb4597ce2ce48), UINT64_C(0xb143c6053edcd0d5),
    UINT64_C(0xf81aa16fdc1b81da), UINT64_C(0xdd94b7868e94050a),
    UINT64_C(0x9b10a4e5e9913128), UINT64_C(0xca7cf2b4191c8326),
    UINT64_C(0xc1d4ce1f63f57d72), UINT64_C(0xfd1c2f611f63a3f0),
    UINT64_C(0xf24a01a73cf2dccf), UINT64_C(0xbc633b39673c8cec),
    UINT64_C(0x976e41088617ca01), UINT64_C(0xd5be0503e085d813),
    UINT64_C(0xbd49d14aa79dbc82), UINT64_C(0x4b2d8644d8a74e18),
    UINT64_C(0xec9c459d51852ba2), UINT64_C(0xddf8e7d60ed1219e),
    UINT64_C(0x93e1ab8252f33b45), UINT64_C(0xcabb90e5c942b503),
    UINT64_C(0xb8da1662e7b00a17), UINT64_C(0x3d6a751f3b936243),
    UINT64_C(0xe7109bfba19c0c9d), UINT64_C(0x0cc512670a783ad4),
    UINT64_C(0x906a617d450187e2), UINT64_C(0x27fb2b80668b24c5),
    UINT64_C(0xb484f9dc9641e9da), UINT64_C(0xb1f9f660802dedf6),
    UINT64_C(0xe1a63853bbd26451), UINT64_C(0x5e7873f8a0396973),
    UINT64_C(0x8d07e33455637eb2), UINT64_C(0xdb0b487b6423e1e8),
    UINT64_C(0xb049dc016abc5e5f), UINT64_C(0x91ce1a9a3d2cda62),
    UINT64_C(0xdc5c5301c56b75f7), UINT64_C(0x7641a140cc7810fb),
    UINT64_C(0x89b9b3e11b6329ba), UINT64_C(0xa9e904c87fcb0a9d),
    UINT64_C(0xac2820d9623bf429), UINT64_C(0x546345fa9fbdcd44),
    UINT64_C(0xd732290fbacaf133), UINT64_C(0xa97c177947ad4095),
    UINT64_C(0x867f59a9d4bed6c0), UINT64_C(0x49ed8eabcccc485d),
    UINT64_C(0xa81f301449ee8c70), UINT64_C(0x5c68f256bfff5a74),
    UINT64_C(0xd226fc195c6a2f8c), UINT64_C(0x73832eec6fff3111),
    UINT64_C(0x83585d8fd9c25db7), UINT64_C(0xc831fd53c5ff7eab),
    UINT64_C(0xa42e74f3d032f525), UINT64_C(0xba3e7ca8b77f5e55),
    UINT64_C(0xcd3a1230c43fb26f), UINT64_C(0x28ce1bd2e55f35eb),
    UINT64_C(0x80444b5e7aa7cf85), UINT64_C(0x7980d163cf5b81b3),
    UINT64_C(0xa0555e361951c366), UINT64_C(0xd7e105bcc332621f),
    UINT64_C(0xc86ab5c39fa63440), UINT64_C(0x8dd9472bf3fefaa7),
    UINT64_C(0xfa856334878fc150), UINT64_C(0xb14f98f6f0feb951),
    UINT64_C(0x9c935e00d4b9d8d2), UINT64_C(0x6ed1bf9a569f33d3),
    UINT64_C(0xc3b8358109e84f07), UINT64_C(0x0a862f80ec4700c8),
    UINT64_C(0xf4a642e14c6262c8), UINT64_C(0xcd27bb612758c0fa),
    UINT64_C(0x98e7e9cccfbd7dbd), UINT64_C(0x8038d51cb897789c),
    UINT64_C(0xbf21e44003acdd2c), UINT64_C(0xe0470a63e6bd56c3),
    UINT64_C(0xeeea5d5004981478), UINT64_C(0x1858ccfce06cac74),
    UINT64_C(0x95527a5202df0ccb), UINT64_C(0x0f37801e0c43ebc8),
    UINT64_C(0xbaa718e68396cffd), UINT64_C(0xd30560258f54e6ba),
    UINT64_C(0xe950df20247c83fd), UINT64_C(0x47c6b82ef32a2069),
    UINT64_C(0x91d28b7416cdd27e), UINT64_C(0x4cdc331d57fa5441),
    UINT64_C(0xb6472e511c81471d), UINT64_C(0xe0133fe4adf8e952),
    UINT64_C(0xe3d8f9e563a198e5), UINT64_C(0x58180fddd97723a6),
    UINT64_C(0x8e679c2f5e44ff8f), UINT64_C(0x570f09eaa7ea7648),
};

/* floor(q log2 5), exact for -342 <= q <= 308; floor(e log10 2), exact for |e| <= 1100. */
static int floor_log2_pow5(int q) { return q >= 0 ? (q * 152170) >> 16 : -((-q * 152170 + 65535) >> 16); }
static int floor_log10_pow2(int e) { return e >= 0 ? (e * 78913) >> 18 : -((-e * 78913 + 262143) >> 18); }

/* w * T(q), the 192-bit product (p2 high). */
static void mul_pow5(uint64_t w, int q, uint64_t *p2, uint64_t *p1, uint64_t *p0)
{
    const uint64_t *T = so_pow5_128 + 2 * (q + 342);
    so_u128 lo = mul64(w, T[1]), hi = mul64(w, T[0]);
    uint64_t mid = lo.hi + hi.lo;
    *p0 = lo.lo;
    *p1 = mid;
    *p2 = hi.hi + (mid < lo.hi);
}

static double bits_to_double(uint64_t b)
{
    double d;
    memcpy(&d, &b, sizeof d);
    return d;
}

static const double so_pow10_exact[23] = {
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16,
    1e17, 1e18, 1e19, 1e20, 1e21, 1e22};

/* w * 10^q correctly rounded (w < 2^64). Returns 0 and leaves the doubtful cases (a margin around
   every halfway point, subnormal and overflowing results, q outside the table) to the caller. */
static int decimal_to_double(uint64_t w, int64_t q64, int neg, double *out)
{
    uint64_t p2, p1, p0, sig54, low, lowmask, mant;
    int lz, top, s, q, E;
    if (w == 0) { *out = neg ? -0.0 : 0.0; return 1; }
#if defined(FLT_EVAL_METHOD) && FLT_EVAL_METHOD == 0
    if (w <= (UINT64_C(1) << 53) && q64 >= -22 && q64 <= 22) {   /* Clinger: one exact rounding */
        double d = (double)w;
        d = q64 < 0 ? d / so_pow10_exact[-q64] : d * so_pow10_exact[q64];
        *out = neg ? -d : d;
        return 1;
    }
#endif
    if (q64 < -342 || q64 > 308) return 0;
    q = (int)q64;
    lz = clz64(w);
    mul_pow5(w << lz, q, &p2, &p1, &p0);
    /* value = P 2^(q + e_q - lz), e_q = floor(q log2 5) - 127; |P - exact| < 2^64 */
    top = (p2 >> 63) ? 191 : 190;
    s = top - 181;                      /* p2 >> s: the 53 bits and a rounding bit */
    sig54 = p2 >> s;
    lowmask = (UINT64_C(1) << s) - 1;
    low = p2 & lowmask;
    if (sig54 & 1) { if (low == 0 && p1 <= 2) return 0; }
    else if (low == lowmask && p1 >= UINT64_MAX - 2) return 0;
    mant = (sig54 + 1) >> 1;
    E = top + q + floor_log2_pow5(q) - 127 - lz;
    if (mant == (UINT64_C(1) << 53)) { mant >>= 1; E++; }
    if (E < -1022 || E > 1023) return 0;
    *out = bits_to_double(((uint64_t)neg << 63) | ((uint64_t)(E + 1023) << 52) | (mant & ((UINT64_C(1) << 52) - 1)));
    return 1;
}

/* ======================================================================== number parsing */

#define SO_DIGIT(c) ((unsigned)(unsigned char)(c) - 48u)
#define SO_BLANK(c) ((c) == ' ' || (c) == '\t' || (c) == '\r' || (c) == '\v' || (c) == '\f')

enum { SO_NUM_OK = 0, SO_NUM_NONFINITE = 1, SO_NUM_BAD = -1 };

static int lower_is(const char *p, const char *word)
{
    for (; *word; p++, word++)
        if (*p != *word && *p != (char)(*word - 32)) return 0;
    return 1;
}

/* Eight ASCII digits at once (little-endian only; the loads are memcpy, any alignment). */
#if defined(__BYTE_ORDER__) && defined(__ORDER_LITTLE_ENDIAN__) && __BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__
#define SO_SWAR 1
#elif defined(_WIN32) || defined(__x86_64__) || defined(_M_X64) || defined(_M_ARM64)
#define SO_SWAR 1
#else
#define SO_SWAR 0
#endif
#if SO_SWAR
static uint64_t read8(const char *p)
{
    uint64_t v;
    memcpy(&v, p, sizeof v);
    return v;
}
static int is_8digits(uint64_t v)
{
    return ((v & UINT64_C(0xF0F0F0F0F0F0F0F0)) |
            (((v + UINT64_C(0x0606060606060606)) & UINT64_C(0xF0F0F0F0F0F0F0F0)) >> 4)) == UINT64_C(0x3333333333333333);
}
static uint64_t parse_8digits(uint64_t v)
{
    const uint64_t mask = UINT64_C(0x000000FF000000FF);
    v -= UINT64_C(0x3030303030303030);
    v = v * 10u + (v >> 8);
    v = ((v & mask) * UINT64_C(0x000F424000000064) + ((v >> 16) & mask) * UINT64_C(0x0000271000000001)) >> 32;
    return v & 0xffffffffu;
}
#endif

/* Parses one number at p and returns the end of it; SO_NUM_BAD (and p) when there is none. What
   follows is for the caller to check. The text must be NUL-terminated (or end in a byte that is
   not part of a number) and readable for 8 bytes past that terminator (SO_PAD). p must point into
   a writable buffer: the rare strtod fallback puts a NUL after the number for a moment. */
static char *parse_number(char *p, double *out, int *kind)
{
    char *start = p, *digits, *d0;
    uint64_t w = 0;
    int64_t e = 0;
    size_t nint, nfrac = 0, nsig;   /* nsig: digits from the first nonzero one (w holds them if <= 19) */
    int neg = 0;
    if (*p == '-') { neg = 1; p++; }
    else if (*p == '+') p++;
    digits = p;
    while (*p == '0') p++;
    d0 = p;
#if SO_SWAR
    while (is_8digits(read8(p))) { w = w * 100000000u + parse_8digits(read8(p)); p += 8; }
#endif
    while (SO_DIGIT(*p) < 10u) { w = w * 10u + SO_DIGIT(*p); p++; }
    nint = (size_t)(p - digits);
    nsig = (size_t)(p - d0);
    if (*p == '.') {
        char *f = ++p;
        if (nsig == 0)
            while (*p == '0') p++;   /* 0.000ddd: the zeros are not significant */
        d0 = p;
#if SO_SWAR
        while (is_8digits(read8(p))) { w = w * 100000000u + parse_8digits(read8(p)); p += 8; }
#endif
        while (SO_DIGIT(*p) < 10u) { w = w * 10u + SO_DIGIT(*p); p++; }
        nfrac = (size_t)(p - f);
        nsig += (size_t)(p - d0);
    }
    if (nint + nfrac == 0) {
        if (lower_is(digits, "inf")) {
            p = digits + 3;
            if (lower_is(p, "inity")) p += 5;
            *out = neg ? -HUGE_VAL : HUGE_VAL;
            *kind = SO_NUM_NONFINITE;
            return p;
        }
        if (lower_is(digits, "nan")) {
            *out = NAN;
            *kind = SO_NUM_NONFINITE;
            return digits + 3;
        }
        *kind = SO_NUM_BAD;
        return start;
    }
    if (*p == 'e' || *p == 'E') {
        char *x = p + 1;
        int eneg = 0;
        if (*x == '-') { eneg = 1; x++; }
        else if (*x == '+') x++;
        if (SO_DIGIT(*x) < 10u) {
            while (SO_DIGIT(*x) < 10u) { if (e < 1000000) e = e * 10 + (int64_t)SO_DIGIT(*x); x++; }
            if (eneg) e = -e;
            p = x;
        }   /* else "1e": p stays at the 'e', which the caller refuses */
    }
    if (nsig > 19) goto fallback;   /* w overflowed: strtod */
    if (decimal_to_double(w, e - (int64_t)nfrac, neg, out)) {
        *kind = SO_NUM_OK;
        return p;
    }
fallback:
    {
        char save = *p;
        *p = '\0';
        *out = strtod(start, NULL);
        *p = save;
    }
    *kind = isfinite(*out) ? SO_NUM_OK : SO_NUM_NONFINITE;
    return p;
}

/* ======================================================================== "%.17g" */

static const char so_digit_pairs[201] =
    "00010203040506070809101112131415161718192021222324252627282930313233343536373839"
    "40414243444546474849505152535455565758596061626364656667686970717273747576777879"
    "8081828384858687888990919293949596979899";

/* Writes x as C's (and Python's) "%.17g" does, with "nan" for every NaN; returns the length
   (at most 24; out needs 32 bytes). */
static size_t format_17g(double x, char *out)
{
    static const uint64_t e16 = UINT64_C(10000000000000000), e17 = UINT64_C(100000000000000000);
    uint64_t bits, m, N = 0, p2 = 0, p1 = 0, p0 = 0, low = 0, half = 0;
    int be, e2, k, p, attempt, nd, X;
    char d[17], *o = out;
    memcpy(&bits, &x, sizeof bits);
    be = (int)((bits >> 52) & 0x7ff);
    m = bits & ((UINT64_C(1) << 52) - 1);
    if (be == 0x7ff) {
        if (m) { memcpy(out, "nan", 3); return 3; }
        if (bits >> 63) { memcpy(out, "-inf", 4); return 4; }
        memcpy(out, "inf", 3);
        return 3;
    }
    if (bits >> 63) *o++ = '-';
    if (be == 0 && m == 0) { *o++ = '0'; return (size_t)(o - out); }
    if (be == 0) goto fallback;   /* subnormal */
    m |= UINT64_C(1) << 52;
    e2 = be - 1075;
    k = floor_log10_pow2(e2 + 52);   /* 10^k <= x < 2 10^(k+1) */
    p = 16 - k;
    for (attempt = 0; attempt < 2; attempt++) {
        int sh, r;
        if (p < -342 || p > 308) goto fallback;
        mul_pow5(m << 11, p, &p2, &p1, &p0);
        /* x 10^p = P 2^(e2 - 11 + p + e_p), e_p = floor(p log2 5) - 127 */
        sh = -(e2 - 11 + p + floor_log2_pow5(p) - 127);
        if (sh < 129 || sh > 191) goto fallback;
        r = sh - 128;
        N = p2 >> r;
        low = p2 & ((UINT64_C(1) << r) - 1);
        half = UINT64_C(1) << (r - 1);
        if (N < e17) break;
        p--; k++;
    }
    if (N >= e17) goto fallback;
    if (low == half && p1 <= 4) goto fallback;                  /* near a tie */
    if (low == half - 1 && p1 >= UINT64_MAX - 4) goto fallback;
    if (low >= half) N++;
    if (N == e17) { N = e16; k++; }
    if (N < e16) goto fallback;
    {
        int i;
        uint64_t v = N;
        d[0] = (char)('0' + (int)(v / e16));
        v %= e16;
        for (i = 15; i >= 1; i -= 2) {
            unsigned two = (unsigned)(v % 100u);
            v /= 100u;
            d[i] = so_digit_pairs[2 * two];
            d[i + 1] = so_digit_pairs[2 * two + 1];
        }
    }
    nd = 17;
    while (nd > 1 && d[nd - 1] == '0') nd--;
    X = k;
    if (X >= -4 && X < 17) {
        if (X >= 0) {
            memcpy(o, d, (size_t)(X + 1));
            o += X + 1;
            if (nd > X + 1) { *o++ = '.'; memcpy(o, d + X + 1, (size_t)(nd - X - 1)); o += nd - X - 1; }
        } else {
            int i;
            *o++ = '0'; *o++ = '.';
            for (i = 0; i < -X - 1; i++) *o++ = '0';
            memcpy(o, d, (size_t)nd);
            o += nd;
        }
    } else {
        int ae = X < 0 ? -X : X;
        *o++ = d[0];
        if (nd > 1) { *o++ = '.'; memcpy(o, d + 1, (size_t)(nd - 1)); o += nd - 1; }
        *o++ = 'e';
        *o++ = X < 0 ? '-' : '+';
        if (ae >= 100) *o++ = (char)('0' + ae / 100);
        *o++ = so_digit_pairs[2 * (ae % 100)];
        *o++ = so_digit_pairs[2 * (ae % 100) + 1];
    }
    return (size_t)(o - out);
fallback:
    {
        int n = snprintf(o, 28, "%.17g", fabs(x));
        return (size_t)(o - out) + (size_t)(n > 0 ? n : 0);
    }
}

/* Python's "%d" % x for a float: int(x) (truncation). Returns the length, or 0 for a NaN or infinity. */
static size_t format_int(double x, char *out)
{
    double t;
    if (!isfinite(x)) return 0;
    t = x < 0 ? ceil(x) : floor(x);
    if (t > -9.2e18 && t < 9.2e18) {
        int64_t v = (int64_t)t;
        uint64_t u;
        char tmp[24];
        int k = 0;
        size_t n = 0;
        if (v == 0) { out[0] = '0'; return 1; }
        u = v < 0 ? (uint64_t)0 - (uint64_t)v : (uint64_t)v;
        while (u) { tmp[k++] = (char)('0' + (int)(u % 10u)); u /= 10u; }
        if (v < 0) out[n++] = '-';
        while (k) out[n++] = tmp[--k];
        return n;
    } else {
        int n = snprintf(out, 400, "%.0f", t);   /* a whole double: the digits are exact */
        return n > 0 ? (size_t)n : 0;
    }
}

/* ======================================================================== files */

static FILE *so_fopen(const char *path, const char *mode)
{
#ifdef _WIN32
    wchar_t wmode[8];
    wchar_t *wpath;
    FILE *f;
    int i, n = MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, NULL, 0);
    if (n <= 0) return NULL;
    wpath = (wchar_t *)malloc((size_t)n * sizeof(wchar_t));
    if (!wpath) return NULL;
    MultiByteToWideChar(CP_UTF8, MB_ERR_INVALID_CHARS, path, -1, wpath, n);
    for (i = 0; mode[i] && i < 7; i++) wmode[i] = (wchar_t)mode[i];
    wmode[i] = 0;
    f = _wfopen(wpath, wmode);
    free(wpath);
    return f;
#else
    return fopen(path, mode);
#endif
}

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
    if (!S->buf) {
        msg_str(msg, path);
        msg_str(msg, ": out of memory");
        return SO_CSV_ENOMEM;
    }
    memset(S->buf, 0, 1 + SO_PAD);
    return 0;
}

static void stream_close(so_stream *S)
{
    if (S->f) fclose(S->f);
    free(S->buf);
    memset(S, 0, sizeof *S);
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
        char *nb;
        if (S->cap > ((size_t)-1 - 1 - SO_PAD) / 2) goto nomem;
        nb = (char *)realloc(S->buf, 2 * S->cap + 1 + SO_PAD);
        if (!nb) goto nomem;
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
nomem:
    msg_str(msg, path);
    msg_str(msg, ": out of memory");
    return SO_CSV_ENOMEM;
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
        size_t n = sorted[mid].len < len ? sorted[mid].len : len;
        int cmp = memcmp(sorted[mid].s, s, n);
        if (!cmp) cmp = sorted[mid].len < len ? -1 : sorted[mid].len > len;
        if (cmp < 0) lo = mid + 1;
        else if (cmp > 0) hi = mid;
        else return sorted[mid].col;
    }
    return -1;
}

static int is_family(const so_name *nm, const char *prefix, size_t plen)
{
    size_t i;
    if (nm->len <= plen || memcmp(nm->s, prefix, plen) != 0) return 0;
    for (i = plen; i < nm->len; i++)
        if (SO_DIGIT(nm->s[i]) >= 10u) return 0;
    return 1;
}

static int is_blank_byte(unsigned char c) { return c == ' ' || (c >= 9 && c <= 13) || (c >= 0x1c && c <= 0x1f); }

/* The columns of a family: "base" alone when present, else base<digits> sorted by number (the
   header positions into idx; the count returned). */
static int32_t family(const so_name *cols, int32_t c, const so_name *sorted, const char *base, int alone,
                      so_name *tmp, int32_t *idx)
{
    size_t plen = strlen(base);
    int32_t j, k = 0;
    if (alone) {
        int32_t at = find_name(sorted, c, base, plen);
        if (at >= 0) { idx[0] = at; return 1; }
    }
    for (j = 0; j < c; j++)
        if (is_family(&cols[j], base, plen)) {
            tmp[k].s = cols[j].s + plen;
            tmp[k].len = cols[j].len - plen;
            tmp[k].col = j;
            k++;
        }
    if (k > 1) qsort(tmp, (size_t)k, sizeof *tmp, cmp_suffix);
    for (j = 0; j < k; j++) idx[j] = tmp[j].col;
    return k;
}

/* ======================================================================== the reader */

typedef struct {
    const char *path;
    so_msg *msg;
    so_stream S;
    char *names;                /* the stripped header names */
    so_name *cols, *sorted, *tmp;
    int32_t c;                  /* header columns */
    int32_t *fam;               /* 6 blocks of c: F, chi, collisions, t_collision, q, u positions */
    int32_t *f_idx, *chi_idx, *coll_idx, *tcoll_idx, *q_idx, *u_idx;
    int32_t t_col, r, m, n, has_coll, has_tcoll;
    double **dst;               /* per column: where its next value goes */
    double ***arr;              /* per column: the array it fills (NULL: ignored) */
    size_t *off, *stride;       /* per column: place in the row, row width */
    double sink;                /* the values of ignored columns */
    size_t cap_rows;
    int64_t rows, line;         /* data lines so far; the physical line being read */
    int64_t *gaps;              /* (row, line) pairs: row k is at line gap.line + k - gap.row */
    size_t ngaps, cap_gaps;
    so_measurement meas;
} so_reader;

static int nomem(so_reader *R)
{
    R->msg->len = 0;
    if (R->msg->buf) R->msg->buf[0] = '\0';
    msg_str(R->msg, R->path);
    msg_str(R->msg, ": out of memory");
    return SO_CSV_ENOMEM;
}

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

/* The name that pairs with a chi column: "chi" -> base, "chi<digits>" -> base<digits>. */
static size_t partner_name(const so_name *chi, const char *base, char *out)
{
    size_t bl = strlen(base), sl = chi->len - 3;
    memcpy(out, base, bl);
    memcpy(out + bl, chi->s + 3, sl);
    return bl + sl;
}

static int parse_header(so_reader *R, char *p, char *eol, int32_t expect_n)
{
    char *hend, *w;
    const char *hs, *he;
    int32_t c = 1, j, nq, i;
    size_t maxlen = 0;
    char *scratch = NULL;
    int rc = 0;
    if (eol - p >= 3 && (unsigned char)p[0] == 0xEF && (unsigned char)p[1] == 0xBB && (unsigned char)p[2] == 0xBF)
        p += 3;
    hend = eol;
    if (hend > p && hend[-1] == '\r') hend--;
    /* the fields, as Python's csv.reader splits them (quotes, "" inside quotes), then stripped */
    R->names = (char *)malloc((size_t)(hend - p) + 1);
    if (!R->names) return nomem(R);
    {
        char *q;   /* an upper bound: the commas */
        for (q = p; q < hend; q++) c += (*q == ',');
    }
    R->cols = (so_name *)calloc((size_t)c, sizeof(so_name));
    R->sorted = (so_name *)calloc((size_t)c, sizeof(so_name));
    R->tmp = (so_name *)calloc((size_t)c, sizeof(so_name));
    R->fam = (int32_t *)calloc((size_t)c * 6, sizeof(int32_t));
    if (!R->cols || !R->sorted || !R->tmp || !R->fam) return nomem(R);
    {
        char *q = p;
        int32_t k = 0;
        w = R->names;
        while (k < c) {
            char *fs = w;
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
            {
                char *a = fs, *b = w;
                while (a < b && is_blank_byte((unsigned char)*a)) a++;
                while (b > a && is_blank_byte((unsigned char)b[-1])) b--;
                R->cols[k].s = a;
                R->cols[k].len = (size_t)(b - a);
                R->cols[k].col = k;
                if (R->cols[k].len > maxlen) maxlen = R->cols[k].len;
            }
            k++;
            if (q >= hend) break;
        }
        c = k;
    }
    R->c = c;
    if (c == 1 && R->cols[0].len == 0)
        return header_error(R, "empty file, expected the header t,F,chi,\xE2\x80\xA6", NULL, 0);
    memcpy(R->sorted, R->cols, (size_t)c * sizeof(so_name));
    qsort(R->sorted, (size_t)c, sizeof(so_name), cmp_name);
    for (j = 1; j < c; j++)
        if (R->sorted[j].len == R->sorted[j - 1].len && !memcmp(R->sorted[j].s, R->sorted[j - 1].s, R->sorted[j].len)) {
            hs = p; he = hend;
            while (hs < he && is_blank_byte((unsigned char)*hs)) hs++;
            while (he > hs && is_blank_byte((unsigned char)he[-1])) he--;
            msg_str(R->msg, R->path);
            msg_str(R->msg, ", line 1: a column name appears twice in ");
            msg_repr_text(R->msg, hs, (size_t)(he - hs));
            return SO_CSV_EFORMAT;
        }
    R->t_col = find_name(R->sorted, c, "t", 1);
    if (R->t_col < 0) return header_error(R, "missing column ", "t", 1);
    R->f_idx = R->fam;
    R->chi_idx = R->fam + c;
    R->coll_idx = R->fam + 2 * (size_t)c;
    R->tcoll_idx = R->fam + 3 * (size_t)c;
    R->q_idx = R->fam + 4 * (size_t)c;
    R->u_idx = R->fam + 5 * (size_t)c;
    R->r = family(R->cols, c, R->sorted, "F", 1, R->tmp, R->f_idx);
    R->m = family(R->cols, c, R->sorted, "chi", 1, R->tmp, R->chi_idx);
    if (R->r == 0) return header_error(R, "missing column ", "F", 1);
    if (R->m == 0) return header_error(R, "missing column ", "chi", 3);
    nq = family(R->cols, c, R->sorted, "q", 0, R->tmp, R->q_idx);
    if (expect_n >= 0 && nq != 0 && nq != expect_n) {
        msg_str(R->msg, R->path);
        msg_str(R->msg, ", line 1: expected columns q1\xE2\x80\xA6q");
        msg_i64(R->msg, expect_n);
        msg_str(R->msg, ", found [");
        for (i = 0; i < nq; i++) {
            if (i) msg_str(R->msg, ", ");
            msg_repr_text(R->msg, R->cols[R->q_idx[i]].s, R->cols[R->q_idx[i]].len);
        }
        msg_str(R->msg, "]");
        return SO_CSV_EFORMAT;
    }
    for (i = 0; i < 2 * nq; i++) {
        char nm[24];
        int len = snprintf(nm, sizeof nm, "%c%ld", i < nq ? 'q' : 'u', (long)(i % nq + 1));
        int32_t at = find_name(R->sorted, c, nm, (size_t)len);
        if (at < 0) return header_error(R, "missing column ", nm, (size_t)len);
        (i < nq ? R->q_idx : R->u_idx)[i % nq] = at;
    }
    R->n = nq;
    /* the collision families: present when any member is; then one column per chi column */
    scratch = (char *)malloc(maxlen + 16);
    if (!scratch) return nomem(R);
    for (i = 0; i < 2 && !rc; i++) {
        const char *base = i ? "t_collision" : "collisions";
        size_t bl = strlen(base);
        int32_t *idx = i ? R->tcoll_idx : R->coll_idx;
        int present = 0, k;
        for (j = 0; j < c && !present; j++)
            present = (R->cols[j].len == bl && !memcmp(R->cols[j].s, base, bl)) || is_family(&R->cols[j], base, bl);
        if (!present) continue;
        for (k = 0; k < R->m; k++) {
            size_t len = partner_name(&R->cols[R->chi_idx[k]], base, scratch);
            int32_t at = find_name(R->sorted, c, scratch, len);
            if (at < 0) { rc = header_error(R, "missing column ", scratch, len); break; }
            idx[k] = at;
        }
        if (i) R->has_tcoll = 1; else R->has_coll = 1;
    }
    free(scratch);
    return rc;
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
        if (!ng) return nomem(R);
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
            after = a;
            if (a < b) after = parse_number(a, &v, &kind);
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

/* The next value of column j goes to dst[j]: after R->rows rows. */
static void set_dst(so_reader *R)
{
    int32_t j;
    for (j = 0; j < R->c; j++)
        R->dst[j] = R->arr[j] ? *R->arr[j] + (size_t)R->rows * R->stride[j] + R->off[j] : &R->sink;
}

/* Room for rows rows in every array. */
static int reserve_rows(so_reader *R, size_t rows)
{
    so_measurement *M = &R->meas;
    double **a[7];
    int32_t w[7];
    int i, k = 0;
    if (rows <= R->cap_rows) return 0;
    a[k] = &M->t; w[k++] = 1;
    a[k] = &M->F; w[k++] = R->r;
    a[k] = &M->chi; w[k++] = R->m;
    if (R->has_coll) { a[k] = &M->collisions; w[k++] = R->m; }
    if (R->has_tcoll) { a[k] = &M->t_collision; w[k++] = R->m; }
    if (R->n) { a[k] = &M->q; w[k++] = R->n; a[k] = &M->u; w[k++] = R->n; }
    for (i = 0; i < k; i++) {
        double *p;
        if (rows > ((size_t)-1 / sizeof(double)) / (size_t)w[i]) return nomem(R);
        p = (double *)realloc(*a[i], rows * (size_t)w[i] * sizeof(double));
        if (!p) return nomem(R);
        *a[i] = p;
    }
    R->cap_rows = rows;
    set_dst(R);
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
            q = parse_number(p, &v, &kind);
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
    int rc;
    size_t est;
    R->dst = (double **)malloc((size_t)c * sizeof(double *));
    R->arr = (double ***)malloc((size_t)c * sizeof(double **));
    R->off = (size_t *)malloc((size_t)c * sizeof(size_t));
    R->stride = (size_t *)malloc((size_t)c * sizeof(size_t));
    if (!R->dst || !R->arr || !R->off || !R->stride) return nomem(R);
    for (j = 0; j < c; j++) { R->arr[j] = NULL; R->off[j] = 0; R->stride[j] = 0; }
    R->arr[R->t_col] = &M->t; R->stride[R->t_col] = 1;
    for (j = 0; j < R->r; j++) { R->arr[R->f_idx[j]] = &M->F; R->off[R->f_idx[j]] = (size_t)j; R->stride[R->f_idx[j]] = (size_t)R->r; }
    for (j = 0; j < R->m; j++) {
        R->arr[R->chi_idx[j]] = &M->chi; R->off[R->chi_idx[j]] = (size_t)j; R->stride[R->chi_idx[j]] = (size_t)R->m;
        if (R->has_coll) {
            R->arr[R->coll_idx[j]] = &M->collisions; R->off[R->coll_idx[j]] = (size_t)j; R->stride[R->coll_idx[j]] = (size_t)R->m;
        }
        if (R->has_tcoll) {
            R->arr[R->tcoll_idx[j]] = &M->t_collision; R->off[R->tcoll_idx[j]] = (size_t)j;
            R->stride[R->tcoll_idx[j]] = (size_t)R->m;
        }
    }
    for (j = 0; j < R->n; j++) {
        R->arr[R->q_idx[j]] = &M->q; R->off[R->q_idx[j]] = (size_t)j; R->stride[R->q_idx[j]] = (size_t)R->n;
        R->arr[R->u_idx[j]] = &M->u; R->off[R->u_idx[j]] = (size_t)j; R->stride[R->u_idx[j]] = (size_t)R->n;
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
    if (R->rows > 0 && (size_t)R->rows < R->cap_rows) {   /* give back the spare rows */
        double **a[7] = {&M->t, &M->F, &M->chi, &M->collisions, &M->t_collision, &M->q, &M->u};
        int32_t w[7];
        int i;
        w[0] = 1; w[1] = R->r; w[2] = R->m; w[3] = R->m; w[4] = R->m; w[5] = R->n; w[6] = R->n;
        for (i = 0; i < 7; i++)
            if (*a[i]) {
                double *p = (double *)realloc(*a[i], (size_t)R->rows * (size_t)w[i] * sizeof(double));
                if (p) *a[i] = p;
            }
    }
    return 0;
}
static int value_error(so_reader *R, int64_t row, int32_t col)
{
    msg_at(R->msg, R->path, line_of_row(R, row), col + 1, R->cols[col].s, R->cols[col].len);
    return SO_CSV_EFORMAT;
}

static int check_rows(so_reader *R)
{
    so_measurement *M = &R->meas;
    const double *t = M->t;
    int64_t N = M->rows, k;
    int32_t i, m = R->m;
    double h;
    if (N == 0) {
        msg_str(R->msg, R->path);
        msg_str(R->msg, ": no data lines after the header");
        return SO_CSV_EFORMAT;
    }
    if (N == 1) {
        msg_str(R->msg, R->path);
        msg_str(R->msg, ": only one data line; at least two are needed for the sample period");
        return SO_CSV_EFORMAT;
    }
    for (k = 1; k < N; k++)
        if (t[k] - t[k - 1] <= 0.0) {
            value_error(R, k, R->t_col);
            msg_str(R->msg, "time ");
            msg_repr_double(R->msg, t[k]);
            msg_str(R->msg, " does not increase (previous ");
            msg_repr_double(R->msg, t[k - 1]);
            msg_str(R->msg, ")");
            return SO_CSV_EFORMAT;
        }
    h = (t[N - 1] - t[0]) / (double)(N - 1);
    {
        const double rel = 1e-6 * h;
        for (k = 1; k < N; k++) {
            double dt = t[k] - t[k - 1];
            double at = fabs(t[k]);
            double sp = nextafter(at, HUGE_VAL) - at;   /* numpy.spacing */
            double tol = rel + 4.0 * sp;
            if (fabs(dt - h) > tol) {
                value_error(R, k, R->t_col);
                msg_str(R->msg, "not uniformly sampled (step ");
                msg_g9(R->msg, dt);
                msg_str(R->msg, " s, mean step ");
                msg_g9(R->msg, h);
                msg_str(R->msg, " s)");
                return SO_CSV_EFORMAT;
            }
        }
    }
    M->h = h;
    for (k = 0; k < N; k++)
        for (i = 0; i < m; i++) {
            double v = M->chi[k * m + i];
            if (v != 0.0 && v != 1.0) {
                value_error(R, k, R->chi_idx[i]);
                msg_str(R->msg, "chi must be 0 or 1, got ");
                msg_repr_double(R->msg, v);
                return SO_CSV_EFORMAT;
            }
        }
    if (R->has_coll) {
        const double *c = M->collisions;
        for (k = 0; k < N; k++)
            for (i = 0; i < m; i++) {
                double v = c[k * m + i];
                if (!(v >= 0.0) || v != floor(v)) {
                    value_error(R, k, R->coll_idx[i]);
                    msg_str(R->msg, "collisions must be a whole number >= 0, got ");
                    msg_repr_double(R->msg, v);
                    return SO_CSV_EFORMAT;
                }
                if (v > 2147483647.0) {
                    char a[400];
                    value_error(R, k, R->coll_idx[i]);
                    a[format_int(v, a)] = '\0';
                    msg_str(R->msg, "collisions ");
                    msg_str(R->msg, a);
                    msg_str(R->msg, " is beyond 2147483647, the largest count an FMU's Integer holds");
                    return SO_CSV_EFORMAT;
                }
            }
        for (k = 1; k < N; k++)
            for (i = 0; i < m; i++)
                if (c[k * m + i] < c[(k - 1) * m + i]) {
                    char a[400], b[400];
                    value_error(R, k, R->coll_idx[i]);
                    a[format_int(c[(k - 1) * m + i], a)] = '\0';
                    b[format_int(c[k * m + i], b)] = '\0';
                    msg_str(R->msg, "collisions decreases from ");
                    msg_str(R->msg, a);
                    msg_str(R->msg, " to ");
                    msg_str(R->msg, b);
                    return SO_CSV_EFORMAT;
                }
    }
    if (R->has_tcoll) {
        const double *c = M->t_collision;
        for (k = 0; k < N; k++) {
            double slack = 1e-9 * (fabs(t[k]) > 1.0 ? fabs(t[k]) : 1.0);
            double limit = t[k] + slack;
            for (i = 0; i < m; i++)
                if (c[k * m + i] > limit) {
                    value_error(R, k, R->tcoll_idx[i]);
                    msg_str(R->msg, "t_collision ");
                    msg_repr_double(R->msg, c[k * m + i]);
                    msg_str(R->msg, " is later than t = ");
                    msg_repr_double(R->msg, t[k]);
                    return SO_CSV_EFORMAT;
                }
        }
        for (k = 1; k < N; k++)
            for (i = 0; i < m; i++)
                if (c[k * m + i] < c[(k - 1) * m + i]) {
                    value_error(R, k, R->tcoll_idx[i]);
                    msg_str(R->msg, "t_collision decreases from ");
                    msg_repr_double(R->msg, c[(k - 1) * m + i]);
                    msg_str(R->msg, " to ");
                    msg_repr_double(R->msg, c[k * m + i]);
                    return SO_CSV_EFORMAT;
                }
    }
    return 0;
}

void so_measurement_free(so_measurement *meas)
{
    if (!meas) return;
    free(meas->t);
    free(meas->F);
    free(meas->chi);
    free(meas->collisions);
    free(meas->t_collision);
    free(meas->q);
    free(meas->u);
    memset(meas, 0, sizeof *meas);
}

int so_csv_read(const char *path, int32_t expect_n, so_measurement *out, char *err, size_t errlen)
{
    so_msg msg;
    so_reader R;
    int rc = 0;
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
    R.meas.r = R.r;
    R.meas.m = R.m;
    R.meas.n = R.n;
    R.meas.has_collisions = R.has_coll;
    R.meas.has_t_collision = R.has_tcoll;
    *out = R.meas;
    memset(&R.meas, 0, sizeof R.meas);
done:
    so_measurement_free(&R.meas);
    stream_close(&R.S);
    free(R.names);
    free(R.cols);
    free(R.sorted);
    free(R.tmp);
    free(R.fam);
    free(R.dst);
    free(R.arr);
    free(R.off);
    free(R.stride);
    free(R.gaps);
    return rc;
}

/* ======================================================================== the writer */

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

static void out_put(so_out *o, const char *s, size_t n)
{
    while (n) {
        size_t k = o->cap - o->len;
        if (!k) { out_flush(o); continue; }
        if (k > n) k = n;
        memcpy(o->buf + o->len, s, k);
        o->len += k;
        s += k;
        n -= k;
    }
}

static void out_name(so_out *o, int *first, const char *base, int64_t index)
{
    char tmp[48];
    int n = index > 0 ? snprintf(tmp, sizeof tmp, "%s%s%ld", *first ? "" : ",", base, (long)index)
                      : snprintf(tmp, sizeof tmp, "%s%s", *first ? "" : ",", base);
    out_put(o, tmp, (size_t)n);
    *first = 0;
}

int so_csv_write(const char *path, const so_measurement *meas, char *err, size_t errlen)
{
    so_msg msg;
    so_out o;
    char *tmp = NULL;
    size_t plen;
    int rc = 0, first = 1;
    int64_t N, k;
    int32_t i, r, m, n;
    const char *bad = NULL, *bad_name = "";
    int64_t bad_row = 0, bad_index = 0;
    msg_init(&msg, err, errlen);
    memset(&o, 0, sizeof o);
    if (!path || !meas) {
        msg_str(&msg, "so_csv_write: NULL argument");
        return SO_CSV_EINVAL;
    }
    N = meas->rows; r = meas->r; m = meas->m; n = meas->n;
    if (N < 0 || r < 1 || m < 1 || n < 0) bad = "rows >= 0, r >= 1, m >= 1 and n >= 0";
    else if (N > 0 && (!meas->t || !meas->F || !meas->chi)) bad = "t, F and chi";
    else if (N > 0 && n > 0 && (!meas->q || !meas->u)) bad = "q and u";
    else if (N > 0 && ((meas->has_collisions && !meas->collisions) || (meas->has_t_collision && !meas->t_collision)))
        bad = "the collision arrays";
    if (bad) {
        msg_str(&msg, path);
        msg_str(&msg, ": cannot write the measurement: it needs ");
        msg_str(&msg, bad);
        return SO_CSV_EINVAL;
    }
    plen = strlen(path);
    tmp = (char *)malloc(plen + 6);
    o.cap = (size_t)1 << 20;
    o.buf = (char *)malloc(o.cap);
    if (!tmp || !o.buf) {
        msg_str(&msg, path);
        msg_str(&msg, ": out of memory");
        rc = SO_CSV_ENOMEM;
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
    out_name(&o, &first, "t", 0);
    for (i = 0; i < r; i++) out_name(&o, &first, "F", r == 1 ? 0 : i + 1);
    for (i = 0; i < m; i++) out_name(&o, &first, "chi", m == 1 ? 0 : i + 1);
    if (meas->has_collisions) for (i = 0; i < m; i++) out_name(&o, &first, "collisions", m == 1 ? 0 : i + 1);
    if (meas->has_t_collision) for (i = 0; i < m; i++) out_name(&o, &first, "t_collision", m == 1 ? 0 : i + 1);
    for (i = 0; i < n; i++) out_name(&o, &first, "q", i + 1);
    for (i = 0; i < n; i++) out_name(&o, &first, "u", i + 1);
    out_put(&o, "\n", 1);
    for (k = 0; k < N && !bad; k++) {
        char *w;
        if (o.cap - o.len < 512) out_flush(&o);
#define SO_PUT_VALUE(len_expr) do { \
        if (o.cap - o.len < 440) out_flush(&o); \
        w = o.buf + o.len; \
        o.len += (len_expr); \
        o.buf[o.len++] = ','; } while (0)
        SO_PUT_VALUE(format_17g(meas->t[k], w));
        for (i = 0; i < r; i++) SO_PUT_VALUE(format_17g(meas->F[k * r + i], w));
        for (i = 0; i < m; i++) {
            size_t len;
            if (o.cap - o.len < 440) out_flush(&o);
            w = o.buf + o.len;
            len = format_int(meas->chi[k * m + i], w);
            if (!len) { bad = "chi"; bad_row = k; bad_index = i; break; }
            o.len += len;
            o.buf[o.len++] = ',';
        }
        if (bad) break;
        if (meas->has_collisions)
            for (i = 0; i < m; i++) {
                size_t len;
                if (o.cap - o.len < 440) out_flush(&o);
                w = o.buf + o.len;
                len = format_int(meas->collisions[k * m + i], w);
                if (!len) { bad = "collisions"; bad_row = k; bad_index = i; break; }
                o.len += len;
                o.buf[o.len++] = ',';
            }
        if (bad) break;
        if (meas->has_t_collision)
            for (i = 0; i < m; i++) SO_PUT_VALUE(format_17g(meas->t_collision[k * m + i], w));
        for (i = 0; i < n; i++) SO_PUT_VALUE(format_17g(meas->q[k * n + i], w));
        for (i = 0; i < n; i++) SO_PUT_VALUE(format_17g(meas->u[k * n + i], w));
#undef SO_PUT_VALUE
        o.buf[o.len - 1] = '\n';
    }
    if (bad) {
        const double v = bad[0] == 'c' && bad[1] == 'h' ? meas->chi[bad_row * m + bad_index]
                                                        : meas->collisions[bad_row * m + bad_index];
        bad_name = bad;
        msg_str(&msg, path);
        msg_str(&msg, ": sample ");
        msg_i64(&msg, bad_row);
        msg_str(&msg, ", ");
        msg_str(&msg, bad_name);
        if (m > 1) msg_i64(&msg, bad_index + 1);
        msg_str(&msg, " = ");
        msg_repr_double(&msg, v);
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
