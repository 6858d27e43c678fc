/*
 * c7pool.h - run n independent items of work over a few threads (the native vector env's arms,
 * envs/vector.py). Built with C7_THREADS defined (setup.py), it uses POSIX threads, or Windows
 * threads on _WIN32; without it, or where a thread cannot start, the items run serially in the
 * calling thread, in order. Plain C: the caller holds no interpreter lock while it runs.
 */
#ifndef C7POOL_H
#define C7POOL_H

#ifdef __cplusplus
extern "C" {
#endif

/* fn(ctx, i) for i in 0..n-1, over at most n_threads threads (the calling thread and helpers it
 * starts), each claiming the next item as it becomes free; returns when every item is done. Each
 * item must touch only its own memory. Returns the threads started (the caller's included; 1:
 * serial), not how many ran items. */
int c7_parallel_for(long n, int n_threads, void (*fn)(void *ctx, long i), void *ctx);

/* Whether this build has threads (C7_THREADS and a thread API): 1, else 0. */
int c7_pool_threaded(void);

#ifdef __cplusplus
}
#endif

#endif
