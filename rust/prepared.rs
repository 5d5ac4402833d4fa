//! A plant with what every call on it would otherwise rebuild: the root
//! finders of its PI and P loops (Padé seeds, the counter's set-up, the
//! frequency scale) and the frequency data of the last grid asked for.
//!
//! Built once per Python `Plant`; the finders are made on first use, so a
//! plant that is only simulated or evaluated never pays for them.
use crate::criterion::FrequencyData;
use crate::plant::Plant;
use crate::roots::RootFinder;
use std::sync::{Arc, Mutex, MutexGuard, OnceLock};

/// Grids longer than this are not kept, so that a plant does not hold a
/// one-off fine grid (72 bytes a frequency) for its lifetime.
const CACHED_GRID: usize = 1 << 16;

pub struct Prepared {
    plant: Plant,
    pi: OnceLock<RootFinder>,
    p: OnceLock<RootFinder>,
    /// One grid: callers such as optimize ask for the same one at every step.
    frequencies: Mutex<Option<Arc<FrequencyData>>>,
}

impl Prepared {
    pub fn new(plant: Plant) -> Self {
        Prepared {
            plant,
            pi: OnceLock::new(),
            p: OnceLock::new(),
            frequencies: Mutex::new(None),
        }
    }

    pub fn plant(&self) -> &Plant {
        &self.plant
    }

    /// The finder of the PI loop.
    pub fn finder(&self) -> &RootFinder {
        self.pi.get_or_init(|| RootFinder::new(&self.plant))
    }

    /// The finder of the P loop (ki = 0, the controller's root at 0 cancelled).
    pub fn proportional(&self) -> &RootFinder {
        self.p.get_or_init(|| RootFinder::proportional(&self.plant))
    }

    /// The plant's frequency scale (see `Plant::frequency_scale`).
    pub fn frequency_scale(&self) -> f64 {
        self.finder().scale()
    }

    /// G(jω) on the grid `w`, from the cache when `w` is the grid kept.
    pub fn frequency_data(&self, w: &[f64]) -> Arc<FrequencyData> {
        if let Some(fd) = self.kept().as_ref().filter(|fd| fd.w == w) {
            return Arc::clone(fd);
        }
        // Evaluated unlocked: threads sharing a plant do not wait on each other.
        let fd = Arc::new(FrequencyData::new(&self.plant, w));
        if w.len() <= CACHED_GRID {
            *self.kept() = Some(Arc::clone(&fd));
        }
        fd
    }

    fn kept(&self) -> MutexGuard<'_, Option<Arc<FrequencyData>>> {
        // Poisoned only by a panic while swapping an Arc: the value is whole.
        self.frequencies.lock().unwrap_or_else(|e| e.into_inner())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_grid_is_kept_and_replaced() {
        let p = Prepared::new(Plant::new(&[1.0], &[1.0, 1.0], 0.5).unwrap());
        let (a, b) = ([0.1, 1.0], [0.2, 2.0]);
        let first = p.frequency_data(&a);
        assert!(Arc::ptr_eq(&first, &p.frequency_data(&a)));
        assert_eq!(p.frequency_data(&b).w, b);
        assert!(!Arc::ptr_eq(&first, &p.frequency_data(&a)));
    }
}
