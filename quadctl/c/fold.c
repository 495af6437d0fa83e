/* quadctl: the final-state roll in SIMD lanes (quadctl/simulation/rolls.py, FoldRoll).

   B runs of up to N steps each, NL runs at a time in the lanes of the lane
   vector vd (quadctl._compile.c_prelude); a lane takes the next run as soon
   as its run ends.  Defined before this file:

     QC_NZ, QC_NW, QC_NC, QC_NCT   sizes of the state and of the values computed
                                   once per run (QC_NW >= 1), number of constant
                                   inputs and their total size
     qc_csize[QC_NC]               the size of each constant input
     qc_pre(in, out)    in = c_1..c_NC           out = w
     qc_step(in, out)   in = z, w, c_1..c_NC     out = z_next
     qc_last(in, out)   in = z, w, c_1..c_NC     out = z_last

   A run ends after N steps (status 0), when its state's entry `iq` is above
   bound[b] (status 1: a stop asked for; iq < 0: never), or when its entry
   `ia` (the alive flag) is not above 0.5 (status 2: diverged, its state
   frozen from there on).  Its final state z[b] is qc_last of its state
   (status 0 and 2) or the state itself (status 1).  Every run computes the
   same numbers in whichever lane, thread or company it runs, so the
   results do not depend on `threads`.  Returns the steps taken, summed
   over the runs. */
#include <pthread.h>
#include <string.h>

typedef struct {
  int B, N, iq, ia;
  const double *z0, *bound;
  const double *const *c;
  const long long *cstride;
  double *z;
  int *status;
  long long steps;
  int *next;
  pthread_mutex_t *lock;
} qc_fold_job;

static int qc_fold_grab(qc_fold_job *j) {
  pthread_mutex_lock(j->lock);
  int i = (*j->next)++;
  pthread_mutex_unlock(j->lock);
  return i < j->B ? i : -1;
}

/* run b into lane l: its state, its constants and its once-per-run values */
static void qc_fold_load(const qc_fold_job *j, int b, int l, vd *s, vd *cv, vd *w) {
  const vd *pin[QC_NC > 0 ? QC_NC : 1];
  vd wt[QC_NW], *pout[1] = {wt};
  int k, m, e, o = 0;
  for (k = 0; k < QC_NZ; ++k) s[k][l] = j->z0[(long long)b * QC_NZ + k];
  for (m = 0; m < QC_NC; ++m) {
    for (e = 0; e < qc_csize[m]; ++e) cv[o + e][l] = j->c[m][(long long)b * j->cstride[m] + e];
    pin[m] = cv + o;
    o += qc_csize[m];
  }
  qc_pre(pin, pout);
  for (k = 0; k < QC_NW; ++k) w[k][l] = wt[k][l];
}

static void *qc_fold_work(void *arg) {
  qc_fold_job *j = (qc_fold_job *)arg;
  vd s[QC_NZ], t[QC_NZ], cv[QC_NCT > 0 ? QC_NCT : 1], w[QC_NW];
  const vd *in[2 + QC_NC];
  vd *out[1] = {t};
  int who[NL], cnt[NL], l, k, m, o, any = 0;
  memset(s, 0, sizeof s);
  memset(cv, 0, sizeof cv);
  memset(w, 0, sizeof w);
  in[0] = s;
  in[1] = w;
  for (m = 0, o = 0; m < QC_NC; o += qc_csize[m], ++m) in[2 + m] = cv + o;
  for (l = 0; l < NL; ++l) {
    who[l] = qc_fold_grab(j);
    cnt[l] = 0;
    if (who[l] >= 0) {
      qc_fold_load(j, who[l], l, s, cv, w);
      any = 1;
    }
  }
  while (any) {
    qc_step(in, out);
    memcpy(s, t, sizeof s);
    any = 0;
    for (l = 0; l < NL; ++l) {
      if (who[l] < 0) continue;
      int b = who[l], st = -1;
      cnt[l]++;
      if (!(s[j->ia][l] > 0.5)) st = 2;
      else if (j->iq >= 0 && s[j->iq][l] > j->bound[b]) st = 1;
      else if (cnt[l] >= j->N) st = 0;
      if (st >= 0) {
        if (st != 1) {
          qc_last(in, out);
          for (k = 0; k < QC_NZ; ++k) j->z[(long long)b * QC_NZ + k] = t[k][l];
        } else {
          for (k = 0; k < QC_NZ; ++k) j->z[(long long)b * QC_NZ + k] = s[k][l];
        }
        j->status[b] = st;
        j->steps += cnt[l];
        who[l] = qc_fold_grab(j);
        cnt[l] = 0;
        if (who[l] >= 0) qc_fold_load(j, who[l], l, s, cv, w);
      }
      if (who[l] >= 0) any = 1;
    }
  }
  return 0;
}

long long qc_fold(int B, int N, int threads, const double *z0, const double *const *c,
                  const long long *cstride, const double *bound, int iq, int ia, double *z,
                  int *status) {
  pthread_t th[64];
  qc_fold_job jobs[64];
  int ok[64], n, next = 0;
  pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
  long long steps = 0;
  if (threads < 1) threads = 1;
  if (threads > 64) threads = 64;
  if (threads > (B + NL - 1) / NL) threads = (B + NL - 1) / NL;
  if (threads < 1) threads = 1;
  for (n = 0; n < threads; ++n) {
    jobs[n] = (qc_fold_job){B, N, iq, ia, z0, bound, c, cstride, z, status, 0, &next, &lock};
    ok[n] = n > 0 && pthread_create(&th[n], 0, qc_fold_work, &jobs[n]) == 0;
  }
  qc_fold_work(&jobs[0]);
  for (n = 1; n < threads; ++n) {
    if (ok[n]) pthread_join(th[n], 0);
    else qc_fold_work(&jobs[n]);
  }
  for (n = 0; n < threads; ++n) steps += jobs[n].steps;
  return steps;
}
