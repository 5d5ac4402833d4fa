//! The thread pool the core's parallel loops run in, safe across `fork`.
//!
//! A forked child has only the thread that forked: rayon's global pool,
//! made in the parent, has no threads there, and the first parallel loop
//! in the child waits for them forever (Python's `multiprocessing` forks by
//! default on Linux before 3.14). The pool is therefore the core's own, kept
//! with the id of the process that made it; a process that finds another's
//! makes its own. The parent's is left alone (its threads are not ours to
//! join).
use rayon::{ThreadPool, ThreadPoolBuilder};
use std::sync::atomic::{AtomicPtr, Ordering};

struct Owned {
    pid: u32,
    pool: ThreadPool,
}

static POOL: AtomicPtr<Owned> = AtomicPtr::new(std::ptr::null_mut());

/// This process's pool, made on first use.
fn pool() -> &'static ThreadPool {
    let pid = std::process::id();
    loop {
        let current = POOL.load(Ordering::Acquire);
        // SAFETY: a published pool is never freed (see below).
        if let Some(owned) = unsafe { current.as_ref() } {
            if owned.pid == pid {
                return &owned.pool;
            }
        }
        let pool = ThreadPoolBuilder::new()
            .build()
            .expect("the core's thread pool could not be started");
        let made = Box::into_raw(Box::new(Owned { pid, pool }));
        match POOL.compare_exchange(current, made, Ordering::AcqRel, Ordering::Acquire) {
            // The replaced pool is another process's: leaked on purpose.
            // SAFETY: published, so never freed.
            Ok(_) => return unsafe { &(*made).pool },
            // Another thread published one first: ours was never shared.
            // SAFETY: `made` came from Box::into_raw just above.
            Err(_) => drop(unsafe { Box::from_raw(made) }),
        }
    }
}

/// `f(min_len)`, a parallel loop: inside this process's pool when
/// `parallel` (its work is worth the threads), its tasks one piece at
/// least; else on the calling thread, unsplit (`min_len` = all pieces): a
/// loop that is not split never waits on a pool, and a small call pays no
/// hand-over to one.
pub fn run<R: Send>(parallel: bool, f: impl FnOnce(usize) -> R + Send) -> R {
    if parallel {
        pool().install(|| f(1))
    } else {
        f(usize::MAX)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    #[test]
    fn one_pool_per_process_and_loops_run_in_it() {
        let (a, b) = (pool() as *const ThreadPool, pool() as *const ThreadPool);
        assert_eq!(a, b);
        let sum: u32 = run(true, |min_len| {
            assert!(rayon::current_thread_index().is_some());
            (0..10_000u32).into_par_iter().with_min_len(min_len).sum()
        });
        assert_eq!(sum, 10_000 * 9_999 / 2);
    }
}
