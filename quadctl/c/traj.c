/* quadctl: the trajectory roll (quadctl/simulation/rolls.py, TrajRoll).

   B runs of N steps each, every sample written straight into Z and Y; the
   number of steps and of runs are arguments, so one library serves every
   horizon.  Defined before this file (by the code generator):

     QC_NZ, QC_NY, QC_NW   sizes of the state, of the outputs of a sample and of
                           the values computed once per run (QC_NW >= 1)
     QC_NC                 number of constant inputs (gains, parameters, ...)
     qc_pre(in, out)       in = c_1..c_NC                  out = w
     qc_step(in, out)      in = z, w, c_1..c_NC            out = z_next, y
     qc_last(in, out)      in = z, w, c_1..c_NC            out = z_last, y

   Z is (B, N + 1, QC_NZ) and Y (B, N + 1, QC_NY), C order: Z[b, 0] = z0[b],
   Z[b, i + 1], Y[b, i] = qc_step(Z[b, i]) for i < N, then Z[b, N], Y[b, N] =
   qc_last(Z[b, N]) (the test of the last sample, which no step follows).
   Constant input m of run b starts at c[m] + b * cstride[m] (stride 0: the
   same for every run).  Runs are shared out to `threads` threads; each run
   computes the same numbers wherever it runs. */
#include <pthread.h>
#include <string.h>

typedef struct {
  int B, N;
  const double *z0;
  const double *const *c;
  const long long *cstride;
  double *Z, *Y;
  int *next;
  pthread_mutex_t *lock;
} qc_traj_job;

static void qc_traj_one(const qc_traj_job *j, int b) {
  const double *in[2 + QC_NC], *cin[QC_NC > 0 ? QC_NC : 1];
  double *out[2], w[QC_NW], zl[QC_NZ], *wout[1] = {w};
  double *Z = j->Z + (long long)b * (j->N + 1) * QC_NZ;
  double *Y = j->Y + (long long)b * (j->N + 1) * QC_NY;
  int m, i;
  for (m = 0; m < QC_NC; ++m) cin[m] = in[2 + m] = j->c[m] + (long long)b * j->cstride[m];
  memset(w, 0, sizeof w);
  qc_pre(cin, wout);
  in[1] = w;
  memcpy(Z, j->z0 + (long long)b * QC_NZ, sizeof(double) * QC_NZ);
  for (i = 0; i < j->N; ++i) {
    in[0] = Z + (long long)i * QC_NZ;
    out[0] = Z + (long long)(i + 1) * QC_NZ;
    out[1] = Y + (long long)i * QC_NY;
    qc_step(in, out);
  }
  in[0] = Z + (long long)j->N * QC_NZ;
  out[0] = zl;
  out[1] = Y + (long long)j->N * QC_NY;
  qc_last(in, out);
  memcpy(Z + (long long)j->N * QC_NZ, zl, sizeof zl);
}

static void *qc_traj_work(void *arg) {
  qc_traj_job *j = (qc_traj_job *)arg;
  for (;;) {
    pthread_mutex_lock(j->lock);
    int b = (*j->next)++;
    pthread_mutex_unlock(j->lock);
    if (b >= j->B) return 0;
    qc_traj_one(j, b);
  }
}

int qc_traj(int B, int N, int threads, const double *z0, const double *const *c,
            const long long *cstride, double *Z, double *Y) {
  pthread_t th[64];
  int ok[64], n, next = 0;
  pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
  qc_traj_job job = {B, N, z0, c, cstride, Z, Y, &next, &lock};
  if (threads < 1) threads = 1;
  if (threads > 64) threads = 64;
  if (threads > B) threads = B;
  for (n = 1; n < threads; ++n) ok[n] = pthread_create(&th[n], 0, qc_traj_work, &job) == 0;
  qc_traj_work(&job);
  for (n = 1; n < threads; ++n)
    if (ok[n]) pthread_join(th[n], 0);
  return 0;
}
