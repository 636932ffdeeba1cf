//! The team that runs a step's parallel phases.
//!
//! A step has three short parallel phases (integration, pair forces, gather),
//! 5-70 us each at N = 2000. Rayon parks an idle worker after a few dozen
//! yields, and waking it on this 2-vCPU VM took from 1 to over 40 us, so the
//! second thread often joined a phase late or not at all (measured: a gather
//! of 8 chunks ran at one-thread speed on average; 2 threads gave 1.1-1.3x).
//! A `Team` instead occupies the rayon pool's workers for the length of one
//! `Simulation::run` call: they spin on an epoch counter between phases, and a
//! phase costs a few hundred ns to start. Chunk c of n always runs on member
//! c * T / n, so a thread keeps meeting the particles it touched in the
//! previous phase. The split never changes a result: chunks are independent
//! and results come back in chunk order.

// Lifetime-erased job pointer behind an epoch handshake; see the SAFETY notes.
#![allow(unsafe_code)]

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::Mutex;

/// A phase job: called once per member with the member's index.
type Job<'a> = &'a (dyn Fn(usize) + Sync);

pub struct Team {
    size: usize,
    /// Bumped by the leader to start a phase (and once more to stop).
    epoch: AtomicU64,
    /// Members (other than the leader) done with the current phase.
    done: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool,
    /// The current job, lifetime erased. Written by the leader only while
    /// every member waits for the next epoch; read by members after it.
    job: UnsafeCell<Option<Job<'static>>>,
    /// Per phase kind, each member's share of the work, adapted to the
    /// members' measured speeds (see `split`).
    shares: Mutex<Vec<Vec<f64>>>,
}

/// The phases a step splits, each with its own balance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    Integrate = 0,
    Pairs = 1,
    Gather = 2,
}
const PHASES: usize = 3;

// SAFETY: `job` is written by the leader only between phases (all members are
// spinning on `epoch`, see `run_phase`), with Release/Acquire on `epoch`
// ordering the write before every read.
unsafe impl Sync for Team {}

impl Team {
    /// Run `body` with a team of `pool.current_num_threads()` members: the
    /// caller's thread leads, and `size - 1` pool workers join it. Nothing else
    /// may run on the pool meanwhile (its workers are busy spinning); parallel
    /// work inside `body` goes through the team.
    pub fn with<R>(pool: &rayon::ThreadPool, body: impl FnOnce(&Team) -> R) -> R {
        let size = pool.current_num_threads().max(1);
        let team = Team {
            size,
            shares: Mutex::new(vec![vec![1.0 / size as f64; size]; PHASES]),
            ..Team::solo()
        };
        if size == 1 {
            return body(&team);
        }
        pool.in_place_scope(|s| {
            for member in 1..size {
                let team = &team;
                s.spawn(move |_| team.member_loop(member));
            }
            // Stop the members even if `body` panics, or the scope would wait
            // for them forever.
            struct Stop<'a>(&'a Team);
            impl Drop for Stop<'_> {
                fn drop(&mut self) {
                    self.0.stop.store(true, Ordering::Release);
                    self.0.epoch.fetch_add(1, Ordering::AcqRel);
                }
            }
            let _stop = Stop(&team);
            body(&team)
        })
    }

    /// A team of one: every phase runs serially on the caller's thread.
    pub fn solo() -> Team {
        Team {
            size: 1,
            epoch: AtomicU64::new(0),
            done: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            job: UnsafeCell::new(None),
            shares: Mutex::new(vec![vec![1.0]; PHASES]),
        }
    }

    pub fn size(&self) -> usize {
        self.size
    }

    fn member_loop(&self, member: usize) {
        let mut seen = 0u64;
        loop {
            let mut spins = 0u32;
            let now = loop {
                let e = self.epoch.load(Ordering::Acquire);
                if e != seen {
                    break e;
                }
                spins = spins.wrapping_add(1);
                if spins.is_multiple_of(1024) {
                    // Let the OS run something else if the leader is in a long
                    // serial stretch (a neighbour rebuild, an observation).
                    std::thread::yield_now();
                } else {
                    std::hint::spin_loop();
                }
            };
            seen = now;
            if self.stop.load(Ordering::Acquire) {
                return;
            }
            // SAFETY: the leader wrote `job` before bumping `epoch` (Release,
            // read above with Acquire) and keeps it alive until `done` counts us.
            let job = unsafe { *self.job.get() };
            if let Some(job) = job {
                if catch_unwind(AssertUnwindSafe(|| job(member))).is_err() {
                    self.panicked.store(true, Ordering::Release);
                }
            }
            self.done.fetch_add(1, Ordering::AcqRel);
        }
    }

    /// Run `job(member)` on every member, the leader taking member 0; returns
    /// when all are done. Must be called from the leader's thread.
    fn run_phase(&self, job: Job<'_>) {
        if self.size == 1 {
            job(0);
            return;
        }
        // SAFETY: all members are waiting for the next epoch (the previous
        // phase returned only after `done` counted every member), so nobody
        // reads `job` now; `job` outlives the phase because we wait below.
        unsafe {
            *self.job.get() = Some(std::mem::transmute::<Job<'_>, Job<'static>>(job));
        }
        self.done.store(0, Ordering::Release);
        self.epoch.fetch_add(1, Ordering::AcqRel);
        let lead = catch_unwind(AssertUnwindSafe(|| job(0)));
        let mut spins = 0u32;
        while self.done.load(Ordering::Acquire) != self.size - 1 {
            spins = spins.wrapping_add(1);
            if spins.is_multiple_of(1024) {
                std::thread::yield_now();
            } else {
                std::hint::spin_loop();
            }
        }
        // SAFETY: every member is done with this job.
        unsafe {
            *self.job.get() = None;
        }
        if let Err(p) = lead {
            std::panic::resume_unwind(p);
        }
        if self.panicked.swap(false, Ordering::AcqRel) {
            panic!("a team member panicked in a parallel phase");
        }
    }

    /// Boundaries of `0..n` for the members in `phase`: member m gets a
    /// contiguous range carrying its current share of the weight (`prefix(i)`
    /// is the monotone weight below i). Shares start equal and follow the
    /// members' measured speeds: on a shared VM one core is often slower, and
    /// no result depends on the split, only the balance does.
    pub fn split(&self, phase: Phase, n: usize, prefix: impl Fn(usize) -> u64) -> Vec<usize> {
        let shares = self.shares.lock().unwrap_or_else(|e| e.into_inner())[phase as usize].clone();
        let mut cum = Vec::with_capacity(self.size + 1);
        let mut acc = 0.0;
        cum.push(0.0);
        for s in &shares {
            acc += s;
            cum.push(acc);
        }
        split_at_fractions(n, &cum, prefix)
    }

    /// `f(items[m])` on member m (one item per member, as cut by `split`),
    /// timing each member to adapt the shares of `phase`; results in order.
    pub fn map_split<I: Send, R: Send>(&self, phase: Phase, items: Vec<I>, f: impl Fn(I) -> R + Sync) -> Vec<R> {
        assert_eq!(items.len(), self.size, "one item per member");
        let timed: Vec<(R, f64)> = self.map_pinned(items, |it| {
            let t0 = std::time::Instant::now();
            let r = f(it);
            (r, t0.elapsed().as_secs_f64())
        });
        if self.size > 1 {
            let mut all = self.shares.lock().unwrap_or_else(|e| e.into_inner());
            let shares = &mut all[phase as usize];
            // Speed = share / time; move 20 % of the way to shares
            // proportional to speed (smooths out one-off stalls), and keep
            // every member at >= 5 % so that a stalled one is measured again.
            let speed: Vec<f64> = shares.iter().zip(&timed).map(|(s, (_, t))| s / t.max(1e-9)).collect();
            let total: f64 = speed.iter().sum();
            if total.is_finite() && total > 0.0 {
                for (s, v) in shares.iter_mut().zip(&speed) {
                    *s = (0.8 * *s + 0.2 * v / total).max(0.05);
                }
                let norm: f64 = shares.iter().sum();
                shares.iter_mut().for_each(|s| *s /= norm);
            }
        }
        timed.into_iter().map(|(r, _)| r).collect()
    }

    /// `f(item)` for every item, item c on member `c * T / n`; results in item
    /// order.
    pub fn map_pinned<I: Send, R: Send>(&self, items: Vec<I>, f: impl Fn(I) -> R + Sync) -> Vec<R> {
        let (t, n) = (self.size, items.len());
        if t <= 1 || n <= 1 {
            return items.into_iter().map(f).collect();
        }
        let mut blocks: Vec<Vec<(usize, I)>> = (0..t).map(|_| Vec::new()).collect();
        for (c, it) in items.into_iter().enumerate() {
            blocks[c * t / n].push((c, it));
        }
        let blocks: Vec<Mutex<Vec<(usize, I)>>> = blocks.into_iter().map(Mutex::new).collect();
        let results: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
        self.run_phase(&|member| {
            // Each member takes its own block once: the locks never contend.
            let mine = std::mem::take(&mut *blocks[member].lock().unwrap_or_else(|e| e.into_inner()));
            for (c, it) in mine {
                *results[c].lock().unwrap_or_else(|e| e.into_inner()) = Some(f(it));
            }
        });
        results
            .into_iter()
            .map(|r| r.into_inner().unwrap_or_else(|e| e.into_inner()).expect("every block ran"))
            .collect()
    }
}

/// Boundaries 0 = b_0 <= ... <= b_parts = n splitting 0..n into contiguous
/// ranges whose weights are the fractions `cum[m+1] - cum[m]` of the total
/// (`cum` ascending from 0 to 1); `prefix(i)` is the monotone total weight of
/// items below i. Results never depend on the split, only the balance does.
pub fn split_at_fractions(n: usize, cum: &[f64], prefix: impl Fn(usize) -> u64) -> Vec<usize> {
    let total = prefix(n) as f64;
    let parts = cum.len().saturating_sub(1);
    let mut b: Vec<usize> = cum
        .iter()
        .map(|&c| {
            let target = (total * c.clamp(0.0, 1.0)).round() as u64;
            // First i with prefix(i) >= target.
            let (mut lo, mut hi) = (0usize, n);
            while lo < hi {
                let mid = (lo + hi) / 2;
                if prefix(mid) < target {
                    lo = mid + 1;
                } else {
                    hi = mid;
                }
            }
            lo
        })
        .collect();
    b[0] = 0;
    b[parts] = n;
    // Rounding may leave a later boundary below an earlier one.
    for m in 1..=parts {
        b[m] = b[m].max(b[m - 1]);
    }
    b
}

/// Equal fractions: `parts` ranges of about equal weight.
pub fn balanced_split(n: usize, parts: usize, prefix: impl Fn(usize) -> u64) -> Vec<usize> {
    let cum: Vec<f64> = (0..=parts).map(|m| m as f64 / parts.max(1) as f64).collect();
    split_at_fractions(n, &cum, prefix)
}

/// `s` cut at `bounds` (as from `split`).
pub fn split_by<'a, T>(mut s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (a, rest) = std::mem::take(&mut s).split_at_mut(w[1] - w[0]);
        out.push(a);
        s = rest;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_item_order_and_items_stay_pinned() {
        for threads in [1, 2, 3, 5] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            Team::with(&pool, |team| {
                assert_eq!(team.size(), threads);
                for round in 0..50u64 {
                    let out = team.map_pinned((0..17).collect(), |c: u64| c * c + round);
                    assert_eq!(out, (0..17).map(|c| c * c + round).collect::<Vec<_>>());
                }
                // Item c runs on member c * T / n every time: record the OS thread.
                let who = || team.map_pinned((0..17).collect(), |_c: usize| std::thread::current().id());
                let first = who();
                for _ in 0..20 {
                    assert_eq!(who(), first);
                }
                let distinct: std::collections::HashSet<_> = first.iter().collect();
                assert_eq!(distinct.len(), threads.min(17), "{threads} members");
            });
        }
    }

    #[test]
    fn balanced_split_balances_and_covers() {
        // Weights 1..=100: the heavy end gets shorter ranges.
        let prefix = |i: usize| (i * (i + 1) / 2) as u64;
        let b = balanced_split(100, 4, prefix);
        assert_eq!((b[0], b[4]), (0, 100));
        assert!(b.windows(2).all(|w| w[0] <= w[1]));
        for m in 0..4 {
            let w = prefix(b[m + 1]) - prefix(b[m]);
            assert!((w as f64 - 5050.0 / 4.0).abs() <= 100.0, "part {m} weight {w}");
        }
        let mut v: Vec<u32> = (0..100).collect();
        let parts = split_by(&mut v, &b);
        assert_eq!(parts.iter().map(|p| p.len()).sum::<usize>(), 100);
        assert_eq!(parts[1][0] as usize, b[1]);
        // Degenerate inputs.
        assert_eq!(balanced_split(0, 3, |_| 0), vec![0, 0, 0, 0]);
        assert_eq!(balanced_split(5, 1, |i| i as u64), vec![0, 5]);
    }

    #[test]
    fn a_panicking_phase_reaches_the_caller_and_the_team_stops() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            Team::with(&pool, |team| {
                team.map_pinned((0..4).collect(), |c: usize| if c == 3 { panic!("boom") } else { c })
            })
        }));
        assert!(r.is_err());
        // The pool is usable afterwards.
        assert_eq!(pool.install(|| rayon::current_num_threads()), 2);
    }
}
