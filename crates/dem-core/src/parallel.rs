//! The team that runs a step's parallel phases, and the helpers that cut the
//! particle arrays into the pieces a phase hands out.
//!
//! A step has two short parallel phases (the pair forces of each particle
//! block, then each block's cross-block shares, kicks and drift). Rayon parks
//! an idle worker after a few dozen yields, and waking a parked thread can
//! take as long as a whole phase (`bench/wakeup_latency` measures it on a
//! given machine), so with fork-join the second thread would often join a
//! phase late. A `Team` instead holds the rayon pool's workers for the length
//! of one `Simulation::run` call; they poll an epoch counter between phases,
//! so a phase starts as soon as the leader opens it.
//!
//! Within a phase, members claim items (particle blocks or chunks) from the
//! two ends of a shared range (see `Team::map`), so the leader (the caller's
//! thread) never waits for a member that the OS has not scheduled: it takes
//! the remaining items itself, and waits only for items a member has already
//! started. A static split would stall every phase for a whole scheduler
//! slice whenever another process holds a core (`bench/threads_under_load.sh`
//! shows the effect). Items are independent and results come back in item
//! order, so who runs which never changes a result.

// Lifetime-erased job pointer behind an open/active handshake; see the SAFETY notes.
#![allow(unsafe_code)]

use std::cell::UnsafeCell;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering::SeqCst};
use std::sync::Mutex;

/// A phase job: members call it (with their index) to claim and run chunks.
type Job<'a> = &'a (dyn Fn(usize) + Sync);

pub struct Team {
    size: usize,
    /// Phases through rayon's own fork-join (inside `pool.install`) instead
    /// of the polling members.
    forkjoin: bool,
    /// Bumped by the leader to announce a phase (and once more to stop).
    epoch: AtomicU64,
    /// True while a phase's job may be picked up.
    open: AtomicBool,
    /// Members currently inside (or about to look at) a job.
    active: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool,
    /// The current job, lifetime erased. Written by the leader only while
    /// the team is closed and no member is active; read by members only
    /// after registering as active and seeing the team open.
    job: UnsafeCell<Option<Job<'static>>>,
}

// SAFETY: `job` is written only while `open` is false and `active` is zero
// (see `run_phase`); a member reads it only after incrementing `active` and
// then seeing `open` true, all SeqCst, so no read overlaps a write.
unsafe impl Sync for Team {}

/// Spin briefly (a phase usually starts or ends within microseconds), then
/// yield on every poll, so that a thread the OS has descheduled gets its core
/// back quickly.
#[derive(Default)]
struct Backoff(u32);

impl Backoff {
    /// Spins before yielding: enough to catch a phase that opens or closes
    /// at once, few enough that a descheduled partner soon gets its core.
    const SPINS: u32 = 256;

    #[inline]
    fn wait(&mut self) {
        if self.0 < Self::SPINS {
            self.0 += 1;
            std::hint::spin_loop();
        } else {
            std::thread::yield_now();
        }
    }
}

impl Team {
    /// A team of one: every phase runs serially on the caller's thread.
    pub fn solo() -> Team {
        Team {
            size: 1,
            forkjoin: false,
            epoch: AtomicU64::new(0),
            open: AtomicBool::new(false),
            active: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            job: UnsafeCell::new(None),
        }
    }

    /// Run `body` with a team of `pool.current_num_threads()` members, but no
    /// more than the machine has cores: the caller's thread leads, and
    /// `size - 1` pool workers join it. Members poll between phases, so more
    /// members than cores would only take turns. Nothing else may run
    /// on the pool meanwhile; parallel work inside `body` goes through the team.
    pub fn with<R: Send>(pool: &rayon::ThreadPool, body: impl FnOnce(&Team) -> R + Send) -> R {
        let cores = std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1);
        let size = pool.current_num_threads().min(cores).max(1);
        // JAMRHEO_FORKJOIN=1: rayon's own fork-join for the phases (same
        // results; for machines where polling threads hurt other jobs).
        if std::env::var_os("JAMRHEO_FORKJOIN").is_some() {
            let team = Team {
                size: pool.current_num_threads(),
                forkjoin: true,
                ..Team::solo()
            };
            return pool.install(|| body(&team));
        }
        let team = Team {
            size,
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
                    self.0.stop.store(true, SeqCst);
                    self.0.epoch.fetch_add(1, SeqCst);
                }
            }
            let _stop = Stop(&team);
            body(&team)
        })
    }

    pub fn size(&self) -> usize {
        self.size
    }

    fn member_loop(&self, member: usize) {
        let mut seen = 0u64;
        loop {
            let mut backoff = Backoff::default();
            while self.epoch.load(SeqCst) == seen {
                backoff.wait();
            }
            if self.stop.load(SeqCst) {
                return;
            }
            self.active.fetch_add(1, SeqCst);
            seen = self.epoch.load(SeqCst);
            if self.open.load(SeqCst) {
                // SAFETY: registered as active and the team is open, so the
                // leader keeps `job` as it is until we deregister.
                if let Some(job) = unsafe { *self.job.get() } {
                    if catch_unwind(AssertUnwindSafe(|| job(member))).is_err() {
                        self.panicked.store(true, SeqCst);
                    }
                }
            }
            self.active.fetch_sub(1, SeqCst);
        }
    }

    /// Open a phase running `job`, take part as member 0, and return once
    /// `finished()` holds and no member is inside the job any more. Must be
    /// called from the leader's thread.
    fn run_phase(&self, job: Job<'_>, finished: impl Fn() -> bool) {
        if self.size == 1 {
            job(0);
            return;
        }
        // SAFETY: the team is closed and no member is active (the previous
        // phase ended only when `active` was zero), so nobody reads `job`;
        // `job` outlives the phase because we wait for `active` below.
        unsafe {
            *self.job.get() = Some(std::mem::transmute::<Job<'_>, Job<'static>>(job));
        }
        self.open.store(true, SeqCst);
        self.epoch.fetch_add(1, SeqCst);
        let lead = catch_unwind(AssertUnwindSafe(|| job(0)));
        let mut backoff = Backoff::default();
        // Only chunks a member has claimed can still be running.
        while lead.is_ok() && !finished() && !self.panicked.load(SeqCst) {
            backoff.wait();
        }
        self.open.store(false, SeqCst);
        let mut backoff = Backoff::default();
        while self.active.load(SeqCst) != 0 {
            backoff.wait();
        }
        // SAFETY: closed and no member active.
        unsafe {
            *self.job.get() = None;
        }
        if let Err(p) = lead {
            std::panic::resume_unwind(p);
        }
        if self.panicked.swap(false, SeqCst) {
            panic!("a team member panicked in a parallel phase");
        }
    }

    /// `f(item)` for every item, results in item order. Items are claimed
    /// one at a time, the leader from the front and the other members from
    /// the back, so with all threads running each keeps the same end of the
    /// particle range from phase to phase (its caches hold that data), and a
    /// member that is not running leaves its items to the others.
    pub fn map<I: Send, R: Send>(&self, items: Vec<I>, f: impl Fn(I) -> R + Sync) -> Vec<R> {
        let n = items.len();
        if self.size <= 1 || n <= 1 {
            return items.into_iter().map(f).collect();
        }
        if self.forkjoin {
            use rayon::prelude::*;
            let f = &f;
            return items.into_par_iter().map(f).collect();
        }
        let slots: Vec<Mutex<Option<I>>> = items.into_iter().map(|i| Mutex::new(Some(i))).collect();
        let results: Vec<Mutex<Option<R>>> = (0..n).map(|_| Mutex::new(None)).collect();
        let range = Claims::new(n);
        let completed = AtomicUsize::new(0);
        self.run_phase(
            &|member| {
                while let Some(c) = range.claim(member == 0) {
                    // Each slot is claimed exactly once: the locks never contend.
                    let it = slots[c]
                        .lock()
                        .unwrap_or_else(|e| e.into_inner())
                        .take()
                        .expect("claimed once");
                    *results[c].lock().unwrap_or_else(|e| e.into_inner()) = Some(f(it));
                    completed.fetch_add(1, SeqCst);
                }
            },
            || completed.load(SeqCst) == n,
        );
        results
            .into_iter()
            .map(|r| {
                r.into_inner()
                    .unwrap_or_else(|e| e.into_inner())
                    .expect("every chunk ran")
            })
            .collect()
    }
}

/// The unclaimed items [lo, hi) of a phase, packed in one atomic word so that
/// claims from both ends never hand out the same item.
struct Claims(AtomicU64);

impl Claims {
    fn new(n: usize) -> Claims {
        assert!(n < u32::MAX as usize);
        Claims(AtomicU64::new(n as u64))
    }

    /// The next item from the front (or the back), None when all are taken.
    fn claim(&self, front: bool) -> Option<usize> {
        let mut cur = self.0.load(SeqCst);
        loop {
            let (lo, hi) = (cur >> 32, cur & 0xffff_ffff);
            if lo >= hi {
                return None;
            }
            let (next, item) = if front {
                ((lo + 1) << 32 | hi, lo)
            } else {
                (lo << 32 | (hi - 1), hi - 1)
            };
            match self.0.compare_exchange_weak(cur, next, SeqCst, SeqCst) {
                Ok(_) => return Some(item as usize),
                Err(now) => cur = now,
            }
        }
    }
}

/// Chunk boundaries 0, c, 2c, ..., n: the fixed split of the particle
/// phases (fixed, so that nothing about it depends on the thread count).
pub fn chunk_bounds(n: usize, chunk: usize) -> Vec<usize> {
    let mut b: Vec<usize> = (0..n.div_ceil(chunk.max(1))).map(|c| c * chunk).collect();
    b.push(n);
    b
}

/// `s` cut at `bounds`.
pub fn split_by<'a, T>(mut s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    let mut out = Vec::with_capacity(bounds.len().saturating_sub(1));
    for w in bounds.windows(2) {
        let (a, rest) = std::mem::take(&mut s).split_at_mut(w[1] - w[0]);
        out.push(a);
        s = rest;
    }
    out
}

/// `s` cut at `bounds`, shared.
pub fn split_by_ref<'a, T>(s: &'a [T], bounds: &[usize]) -> Vec<&'a [T]> {
    bounds.windows(2).map(|w| &s[w[0]..w[1]]).collect()
}

/// `split_by` when `on`, else one empty slice a part (arrays a frictionless
/// pass never touches).
pub fn split_by_or_empty<'a, T>(on: bool, s: &'a mut [T], bounds: &[usize]) -> Vec<&'a mut [T]> {
    if on {
        split_by(s, bounds)
    } else {
        (1..bounds.len()).map(|_| &mut [][..]).collect()
    }
}

/// Blocks in the order 0, last, 1, last - 1, ...: the team hands items out
/// from the front to the leader and from the back to the others, so with two
/// threads the leader gets the first and the last block. The first block owns
/// the pairs that wrap round the z faces (the most pairs) and the last block
/// the fewest, so pairing them evens out the two threads' work
/// (`shear_bench` prints the pairs per block). Only who runs what changes,
/// never a result.
pub fn ends_first<T>(items: Vec<T>) -> Vec<T> {
    let n = items.len();
    let mut slots: Vec<Option<T>> = items.into_iter().map(Some).collect();
    (0..n)
        .map(|k| if k % 2 == 0 { k / 2 } else { n - 1 - k / 2 })
        .map(|i| slots[i].take().expect("each index once"))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_item_order_on_any_pool() {
        for threads in [1, 2, 3, 5] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            let cores = std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1);
            Team::with(&pool, |team| {
                assert_eq!(team.size(), threads.min(cores));
                for round in 0..200u64 {
                    let out = team.map((0..17).collect(), |c: u64| c * c + round);
                    assert_eq!(out, (0..17).map(|c| c * c + round).collect::<Vec<_>>());
                }
            });
        }
    }

    #[test]
    fn claims_from_both_ends_hand_out_each_item_once() {
        let c = Claims::new(5);
        let got = [
            c.claim(true),
            c.claim(false),
            c.claim(true),
            c.claim(false),
            c.claim(true),
            c.claim(false),
        ];
        assert_eq!(got, [Some(0), Some(4), Some(1), Some(3), Some(2), None]);
        // Concurrently, from many threads.
        let c = Claims::new(100_000);
        let seen: Vec<usize> = std::thread::scope(|s| {
            let hs: Vec<_> = (0..4)
                .map(|t| {
                    let c = &c;
                    s.spawn(move || std::iter::from_fn(|| c.claim(t % 2 == 0)).collect::<Vec<_>>())
                })
                .collect();
            hs.into_iter().flat_map(|h| h.join().unwrap()).collect()
        });
        let mut sorted = seen.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..100_000).collect::<Vec<_>>());
    }

    #[test]
    fn chunks_cover_and_split() {
        assert_eq!(chunk_bounds(600, 256), vec![0, 256, 512, 600]);
        assert_eq!(chunk_bounds(512, 256), vec![0, 256, 512]);
        assert_eq!(chunk_bounds(0, 256), vec![0]);
        let mut v: Vec<u32> = (0..600).collect();
        let parts = split_by(&mut v, &chunk_bounds(600, 256));
        assert_eq!(
            parts.iter().map(|p| p.len()).collect::<Vec<_>>(),
            vec![256, 256, 88]
        );
        assert_eq!(parts[2][0], 512);
    }

    #[test]
    fn a_panicking_phase_reaches_the_caller_and_the_team_stops() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let r = std::panic::catch_unwind(AssertUnwindSafe(|| {
            Team::with(&pool, |team| {
                team.map(
                    (0..4).collect(),
                    |c: usize| if c == 3 { panic!("boom") } else { c },
                )
            })
        }));
        assert!(r.is_err());
        // The pool is usable afterwards.
        assert_eq!(pool.install(rayon::current_num_threads), 2);
    }
}
