/* c7pool.c: c7_parallel_for (see c7pool.h).
 *
 * The items are claimed one at a time from a shared counter under a lock, by the calling thread and
 * by the helper threads it starts (detached). The caller waits only for items another thread has
 * claimed, never for a thread to start: on a machine whose cores are all busy, a helper the
 * scheduler has not run yet finds every item taken and exits, so the call costs about what the
 * serial loop does (joining such a helper would wait for its time slice: measured at several ms on a
 * loaded 2-core machine). The shared state is freed by whichever thread leaves it last. */
#include "c7pool.h"

#include <stdlib.h>

#define C7_POOL_MAX 256 /* threads at most: more than any machine's cores worth splitting arms over */

#if defined(C7_THREADS) && defined(_WIN32)
#include <windows.h>
#define C7_POOL_THREADED 1
typedef CRITICAL_SECTION c7_mutex;
typedef CONDITION_VARIABLE c7_cond;
#define MUTEX_INIT(m) (InitializeCriticalSection(m), 0)
#define MUTEX_FREE(m) DeleteCriticalSection(m)
#define LOCK(m) EnterCriticalSection(m)
#define UNLOCK(m) LeaveCriticalSection(m)
#define COND_INIT(c) (InitializeConditionVariable(c), 0)
#define COND_FREE(c) ((void)(c))
#define COND_WAIT(c, m) SleepConditionVariableCS(c, m, INFINITE)
#define COND_WAKE(c) WakeAllConditionVariable(c)
#elif defined(C7_THREADS)
#include <pthread.h>
#define C7_POOL_THREADED 1
typedef pthread_mutex_t c7_mutex;
typedef pthread_cond_t c7_cond;
#define MUTEX_INIT(m) pthread_mutex_init(m, NULL)
#define MUTEX_FREE(m) pthread_mutex_destroy(m)
#define LOCK(m) pthread_mutex_lock(m)
#define UNLOCK(m) pthread_mutex_unlock(m)
#define COND_INIT(c) pthread_cond_init(c, NULL)
#define COND_FREE(c) pthread_cond_destroy(c)
#define COND_WAIT(c, m) pthread_cond_wait(c, m)
#define COND_WAKE(c) pthread_cond_broadcast(c)
#else
#define C7_POOL_THREADED 0
#endif

int c7_pool_threaded(void)
{
    return C7_POOL_THREADED;
}

#if C7_POOL_THREADED
typedef struct {
    void (*fn)(void *ctx, long i);
    void *ctx;
    long n, next, finished; /* items: claimed so far, done so far */
    int refs;               /* threads still holding this state (the caller included) */
    c7_mutex mu;
    c7_cond all_done;
} c7_pool;

/* Run items until none is left to claim. */
static void work(c7_pool *p)
{
    for (;;) {
        long i;
        LOCK(&p->mu);
        i = p->next < p->n ? p->next++ : -1;
        UNLOCK(&p->mu);
        if (i < 0) {
            return;
        }
        p->fn(p->ctx, i);
        LOCK(&p->mu);
        if (++p->finished == p->n) {
            COND_WAKE(&p->all_done);
        }
        UNLOCK(&p->mu);
    }
}

static void leave(c7_pool *p)
{
    int last;
    LOCK(&p->mu);
    last = --p->refs == 0;
    UNLOCK(&p->mu);
    if (last) {
        COND_FREE(&p->all_done);
        MUTEX_FREE(&p->mu);
        free(p);
    }
}

#if defined(_WIN32)
static DWORD WINAPI helper(LPVOID arg)
{
    work((c7_pool *)arg);
    leave((c7_pool *)arg);
    return 0;
}
static int start_detached(c7_pool *p)
{
    HANDLE t = CreateThread(NULL, 0, helper, p, 0, NULL);
    if (t == NULL) {
        return 0;
    }
    CloseHandle(t);
    return 1;
}
#else
static void *helper(void *arg)
{
    work((c7_pool *)arg);
    leave((c7_pool *)arg);
    return NULL;
}
static int start_detached(c7_pool *p)
{
    pthread_t t;
    pthread_attr_t attr;
    int ok;
    if (pthread_attr_init(&attr) != 0) {
        return 0;
    }
    pthread_attr_setdetachstate(&attr, PTHREAD_CREATE_DETACHED);
    ok = pthread_create(&t, &attr, helper, p) == 0;
    pthread_attr_destroy(&attr);
    return ok;
}
#endif
#endif

int c7_parallel_for(long n, int n_threads, void (*fn)(void *ctx, long i), void *ctx)
{
    long i, nt = n_threads < 1 ? 1 : n_threads;
#if C7_POOL_THREADED
    c7_pool *p;
    long t, started = 1;
#endif
    if (nt > C7_POOL_MAX) {
        nt = C7_POOL_MAX;
    }
    if (nt > n) {
        nt = n < 1 ? 1 : n;
    }
#if C7_POOL_THREADED
    p = nt > 1 ? (c7_pool *)malloc(sizeof *p) : NULL;
    if (p && MUTEX_INIT(&p->mu) != 0) {
        free(p);
        p = NULL;
    } else if (p && COND_INIT(&p->all_done) != 0) {
        MUTEX_FREE(&p->mu);
        free(p);
        p = NULL;
    }
    if (p) {
        p->fn = fn, p->ctx = ctx, p->n = n, p->next = 0, p->finished = 0, p->refs = (int)nt;
        for (t = 1; t < nt; ++t) {
            started += start_detached(p);
        }
        if (started < nt) { /* the helpers that did not start hold nothing */
            LOCK(&p->mu);
            p->refs -= (int)(nt - started);
            UNLOCK(&p->mu);
        }
        work(p);
        LOCK(&p->mu);
        while (p->finished < p->n) { /* only items a helper claimed and is running */
            COND_WAIT(&p->all_done, &p->mu);
        }
        UNLOCK(&p->mu);
        leave(p);
        return (int)started;
    }
#endif
    for (i = 0; i < n; ++i) { /* serial: no threads in this build, or none could be set up */
        fn(ctx, i);
    }
    return 1;
}
