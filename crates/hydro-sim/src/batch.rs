//! Batch runs: independent jobs 0..n on one rayon thread pool, the one
//! parallel runner of the CLI's multi-controller runs, the Monte-Carlo
//! study, the fault and adversarial tables and the Python bindings'
//! `simulate_many`.
//!
//! [`map`] returns the results in job order whatever the number of threads
//! and the order in which the jobs finish, so a batch whose jobs are
//! deterministic (fixed seeds per job) gives the same results on any
//! thread count.

use rayon::prelude::*;

/// `f(0), f(1), …, f(n − 1)` on a pool of `threads` worker threads
/// (clamped to 1..=max(n, 1)), in job order. A panic in `f` propagates to
/// the caller. If the operating system refuses the threads, the jobs run
/// one after the other on the calling thread (the same results).
pub fn map<R, F>(threads: usize, n: usize, f: F) -> Vec<R>
where
    R: Send,
    F: Fn(usize) -> R + Sync + Send,
{
    let threads = threads.clamp(1, n.max(1));
    if threads == 1 {
        return (0..n).map(f).collect();
    }
    match rayon::ThreadPoolBuilder::new().num_threads(threads).build() {
        // `with_max_len(1)`: one job per task, as jobs are long (whole runs).
        Ok(pool) => pool.install(|| (0..n).into_par_iter().with_max_len(1).map(f).collect()),
        Err(_) => (0..n).map(f).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_are_in_job_order_on_any_thread_count() {
        let f = |i: usize| (i as f64 * 0.37).sin();
        let one = map(1, 50, f);
        assert_eq!(one.len(), 50);
        for threads in [2, 3, 8, 100] {
            assert_eq!(map(threads, 50, f), one, "{threads} threads");
        }
        assert!(map(4, 0, f).is_empty());
    }

    #[test]
    fn runs_on_the_requested_number_of_threads() {
        let ids = map(3, 60, |_| {
            std::thread::sleep(std::time::Duration::from_millis(2));
            std::thread::current().id()
        });
        let mut distinct: Vec<_> = ids.clone();
        distinct.sort_by_key(|id| format!("{id:?}"));
        distinct.dedup();
        assert!(
            distinct.len() > 1 && distinct.len() <= 3,
            "{}",
            distinct.len()
        );
    }
}
