/* quadctl: what the C code emitted by quadctl._compile.emit_c (lanes = 1) needs. */
#ifndef QC_SCALAR_H
#define QC_SCALAR_H
#include <math.h>
/* CasADi's fmax/fmin (the larger/smaller number, the number when the other
   is NaN, x of two equal ones, as CasADi's VM) and sign (x itself for 0, -0
   and NaN) */
static inline double qc_fmax(double x, double y) { return (x >= y || y != y) ? x : y; }
static inline double qc_fmin(double x, double y) { return (x <= y || y != y) ? x : y; }
static inline double qc_sign(double x) { return x < 0 ? -1.0 : (x > 0 ? 1.0 : x); }
#endif
