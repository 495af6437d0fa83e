/* quadctl: what the C code emitted by quadctl._compile.emit_c (lanes = NL > 1) needs:
   the lane vector vd of NL doubles (GCC vector extensions) and CasADi's operations
   on it, lane by lane.  NL is defined before this file. */
#ifndef QC_LANES_H
#define QC_LANES_H
#include <math.h>
typedef double vd __attribute__((vector_size(8 * NL)));
typedef long long vl __attribute__((vector_size(8 * NL)));
#define QC_ZERO ((vd){0})
#define QC_ONE (QC_ZERO + 1.0)
#define QC_ABSM (((vl){0}) + 0x7fffffffffffffffLL)
static inline vd vbool(vl m) { return (vd)(m & (vl)QC_ONE); }
static inline vd vsel(vl m, vd a, vd b) { return (vd)(((vl)a & m) | ((vl)b & ~m)); }
/* fmax/fmin/sign as in scalar.h (QC_TIE_X: which of two equal numbers) */
#if QC_TIE_X
static inline vd vfmax(vd x, vd y) { return vsel((x >= y) | (y != y), x, y); }
static inline vd vfmin(vd x, vd y) { return vsel((x <= y) | (y != y), x, y); }
#else
static inline vd vfmax(vd x, vd y) { return vsel((x > y) | (y != y), x, y); }
static inline vd vfmin(vd x, vd y) { return vsel((x < y) | (y != y), x, y); }
#endif
static inline vd vsign(vd x) { return vsel(x < QC_ZERO, -QC_ONE, vsel(x > QC_ZERO, QC_ONE, x)); }
/* a libm function of one or two arguments, lane by lane */
#define vmap1(f, x) ({ vd r_, x_ = (x); for (int l = 0; l < NL; ++l) r_[l] = f(x_[l]); r_; })
#define vmap2(f, x, y) ({ vd r_, x_ = (x), y_ = (y); \
    for (int l = 0; l < NL; ++l) r_[l] = f(x_[l], y_[l]); r_; })
#endif
