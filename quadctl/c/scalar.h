/* quadctl: what the C code emitted by quadctl._compile.emit_c (lanes = 1) needs. */
#ifndef QC_SCALAR_H
#define QC_SCALAR_H
#include <math.h>
/* CasADi's fmax/fmin (the larger/smaller number, the number when the other
   is NaN; of two equal ones, which one the installed CasADi's VM returns:
   QC_TIE_X 1 for x (CasADi 3.8), 0 for y (3.7), so 0 and -0 come out as
   the VM's) and sign (x itself for 0, -0 and NaN) */
#if QC_TIE_X
#define QC_GE(x, y) ((x) >= (y))
#define QC_LE(x, y) ((x) <= (y))
#else
#define QC_GE(x, y) ((x) > (y))
#define QC_LE(x, y) ((x) < (y))
#endif
static inline double qc_fmax(double x, double y) { return (QC_GE(x, y) || y != y) ? x : y; }
static inline double qc_fmin(double x, double y) { return (QC_LE(x, y) || y != y) ? x : y; }
static inline double qc_sign(double x) { return x < 0 ? -1.0 : (x > 0 ? 1.0 : x); }
#endif
