//! **A fit's memory is bounded**: each fit reserves, before it starts, the memory its
//! measurement needs ([`fit_mib`], from its sample count), out of this process's
//! `--fit-memory-mib`; fits that would pass it wait, and a fit that needs more than the
//! whole budget is refused when it is posted (413 `fit.too_large`). Running fits
//! together then stay within the budget, whatever `--workers` is.
//!
//! The estimate is measured, not derived: the peak resident memory of the real binary
//! fitting text measurements of 350 k and 1.4 M samples (178 and 511 MiB above the idle
//! server) and a MERL table (1.46 M bins, 343 MiB), rounded up to 96 MiB + 400 bytes
//! a sample (docs/security.md).

use std::sync::Arc;

use tokio::sync::{OwnedSemaphorePermit, Semaphore};

/// What every fit holds whatever its size, MiB.
pub const BASE_MIB: u64 = 96;
/// What each sample of a measurement adds to its fit's peak, bytes.
pub const BYTES_PER_SAMPLE: u64 = 400;

/// The memory a fit of a measurement of `samples` samples (MERL: bins) needs, MiB.
pub fn fit_mib(samples: u64) -> u64 {
    BASE_MIB + samples.saturating_mul(BYTES_PER_SAMPLE).div_ceil(1 << 20)
}

/// This process's memory budget for running fits.
#[derive(Debug)]
pub struct FitMemory {
    permits: Arc<Semaphore>,
    total_mib: u64,
}

impl FitMemory {
    /// A budget of `total_mib` MiB (at least one fit's base).
    pub fn new(total_mib: u64) -> FitMemory {
        let total_mib = total_mib.clamp(BASE_MIB, u64::from(u32::MAX));
        FitMemory {
            permits: Arc::new(Semaphore::new(total_mib as usize)),
            total_mib,
        }
    }

    pub fn total_mib(&self) -> u64 {
        self.total_mib
    }

    /// `Err(need)` when a fit of `samples` samples needs more than the whole budget.
    pub fn check(&self, samples: u64) -> Result<u64, u64> {
        let need = fit_mib(samples);
        if need > self.total_mib {
            Err(need)
        } else {
            Ok(need)
        }
    }

    /// Waits until `need_mib` MiB are free and holds them until the permit is dropped.
    /// A need beyond the budget (a job posted to a server with a larger one) takes the
    /// whole budget: the fit runs alone.
    pub async fn reserve(&self, need_mib: u64) -> OwnedSemaphorePermit {
        let n = need_mib.min(self.total_mib) as u32;
        Arc::clone(&self.permits)
            .acquire_many_owned(n)
            .await
            .expect("the fit memory semaphore is never closed")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_estimate_covers_the_measured_peaks() {
        // (samples, measured peak above the idle server, MiB)
        for (samples, peak) in [(350_000, 178), (1_400_000, 511), (1_458_000, 343)] {
            assert!(
                fit_mib(samples) >= peak,
                "{samples}: {} < {peak}",
                fit_mib(samples)
            );
        }
        assert_eq!(fit_mib(0), BASE_MIB);
    }

    #[tokio::test]
    async fn fits_past_the_budget_wait_for_memory() {
        let memory = Arc::new(FitMemory::new(1000));
        assert_eq!(memory.check(10_000_000), Err(fit_mib(10_000_000)));
        let first = memory.reserve(600).await;
        let waiting = {
            let memory = Arc::clone(&memory);
            tokio::spawn(async move { memory.reserve(600).await })
        };
        tokio::time::sleep(std::time::Duration::from_millis(50)).await;
        assert!(
            !waiting.is_finished(),
            "two 600 MiB fits do not fit in 1000"
        );
        drop(first);
        let _second = tokio::time::timeout(std::time::Duration::from_secs(5), waiting)
            .await
            .expect("the second fit starts once the first ends")
            .expect("task");
    }
}
