/* c7pool.c: c7_parallel_for (see c7pool.h). */
#include "c7pool.h"

#include <stddef.h>

#define C7_POOL_MAX 256 /* threads at most: more than any machine's cores worth splitting arms over */

typedef struct {
    void (*fn)(void *ctx, long i);
    void *ctx;
    long n, first, stride;
} c7_share;

static void run_share(const c7_share *s)
{
    long i;
    for (i = s->first; i < s->n; i += s->stride) {
        s->fn(s->ctx, i);
    }
}

#if defined(C7_THREADS) && defined(_WIN32)
#include <windows.h>
#define C7_POOL_THREADED 1
typedef HANDLE c7_thread;
static DWORD WINAPI thread_main(LPVOID arg)
{
    run_share((const c7_share *)arg);
    return 0;
}
static int thread_start(c7_thread *t, c7_share *s)
{
    *t = CreateThread(NULL, 0, thread_main, s, 0, NULL);
    return *t != NULL;
}
static void thread_join(c7_thread t)
{
    WaitForSingleObject(t, INFINITE);
    CloseHandle(t);
}
#elif defined(C7_THREADS)
#include <pthread.h>
#define C7_POOL_THREADED 1
typedef pthread_t c7_thread;
static void *thread_main(void *arg)
{
    run_share((const c7_share *)arg);
    return NULL;
}
static int thread_start(c7_thread *t, c7_share *s)
{
    return pthread_create(t, NULL, thread_main, s) == 0;
}
static void thread_join(c7_thread t)
{
    pthread_join(t, NULL);
}
#else
#define C7_POOL_THREADED 0
#endif

int c7_pool_threaded(void)
{
    return C7_POOL_THREADED;
}

int c7_parallel_for(long n, int n_threads, void (*fn)(void *ctx, long i), void *ctx)
{
    c7_share shares[C7_POOL_MAX];
    long t, nt = n_threads < 1 ? 1 : n_threads;
#if C7_POOL_THREADED
    c7_thread threads[C7_POOL_MAX];
    int started[C7_POOL_MAX];
#endif
    if (nt > C7_POOL_MAX) {
        nt = C7_POOL_MAX;
    }
    if (nt > n) {
        nt = n < 1 ? 1 : n;
    }
    if (!C7_POOL_THREADED) {
        nt = 1;
    }
    for (t = 0; t < nt; ++t) {
        shares[t].fn = fn, shares[t].ctx = ctx, shares[t].n = n;
        shares[t].first = t, shares[t].stride = nt;
    }
#if C7_POOL_THREADED
    for (t = 1; t < nt; ++t) {
        started[t] = thread_start(&threads[t], &shares[t]);
    }
#endif
    run_share(&shares[0]);
#if C7_POOL_THREADED
    for (t = 1; t < nt; ++t) {
        if (started[t]) {
            thread_join(threads[t]);
        } else { /* the thread did not start: its share here */
            run_share(&shares[t]);
        }
    }
#endif
    return (int)nt;
}
