//! Values formed once per scattering angle and channel at one parameter set: the points of a
//! scene share their scattering angles across incidences and azimuths (the NIST hemisphere
//! file: 43 values of theta_s in 1,824 points of one wavelength and channel), so the parts of
//! the model that depend on the index and theta_s alone (`q::ScatterQ`, and their derivatives
//! in `refine::jacobian`) are formed about once per angle instead of once per point.

use super::channel::Channel;

/// Slots of the table (a power of two).
const SLOTS: usize = 256;
/// After this many values asked for, a table that served fewer than a quarter of them is
/// dropped and every value is formed as asked (scattered data: every angle its own). Long
/// enough to reach the second incidence of an in-plane scene (its angles repeat only there).
const PROBE: u32 = 512;

/// One slot: the bits of cos ts, the channel and the value, or empty.
type Slot<T> = Option<(u64, Channel, T)>;

/// A direct-mapped table of values by (cos ts, channel); a value whose slot another one takes
/// is formed again when asked for. The table is made at the second value asked for, so that a
/// model evaluated at one point allocates nothing.
#[derive(Clone, Debug)]
pub(crate) struct AngleCache<T> {
    slots: Option<Box<[Slot<T>]>>,
    asked: u32,
    kept: u32,
    off: bool,
}

impl<T> Default for AngleCache<T> {
    fn default() -> Self {
        Self {
            slots: None,
            asked: 0,
            kept: 0,
            off: false,
        }
    }
}

impl<T: Copy> AngleCache<T> {
    /// The value for `channel` at cos ts: kept, or `form()` (which must depend on nothing else
    /// that changes while the table lives).
    #[inline]
    pub(crate) fn get(&mut self, channel: Channel, cos_ts: f64, form: impl FnOnce() -> T) -> T {
        if self.off {
            return form();
        }
        self.asked += 1;
        if self.asked == PROBE && self.kept < PROBE / 4 {
            self.off = true;
            self.slots = None;
            return form();
        }
        if self.asked == 1 {
            return form();
        }
        let slots = self
            .slots
            .get_or_insert_with(|| (0..SLOTS).map(|_| None).collect());
        let bits = cos_ts.to_bits();
        // Fibonacci hashing of the bits, each channel's slots shifted by a prime.
        let hash = (bits.wrapping_mul(0x9E37_79B9_7F4A_7C15) >> 56) as usize;
        let slot = &mut slots[(hash + 61 * channel.code() as usize) % SLOTS];
        match *slot {
            Some((b, c, v)) if b == bits && c == channel => {
                self.kept += 1;
                v
            }
            _ => {
                let v = form();
                *slot = Some((bits, channel, v));
                v
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_are_kept_by_angle_and_channel_and_one_value_allocates_nothing() {
        let mut cache = AngleCache::default();
        assert_eq!(
            cache.get(Channel::Ss, 0.5, || (0.5, Channel::Ss)),
            (0.5, Channel::Ss)
        );
        assert!(cache.slots.is_none(), "one value asked for: no table");
        let mut formed = 0;
        let angles: Vec<f64> = (0..40).map(|k| (k as f64 * 0.04).cos()).collect();
        for _ in 0..3 {
            for &c in &angles {
                for ch in [Channel::Ss, Channel::Pp] {
                    let v = cache.get(ch, c, || {
                        formed += 1;
                        (c, ch)
                    });
                    assert_eq!(v, (c, ch));
                }
            }
        }
        // 80 values asked for three times each: most are kept (a few share a slot).
        assert!((80..120).contains(&formed), "{formed} formed for 80 values");
        // More distinct angles than slots: every value is still its own.
        for k in 0..300 {
            let c = 1.0 - k as f64 * 1e-3;
            assert_eq!(
                cache.get(Channel::Sp, c, || (c, Channel::Sp)),
                (c, Channel::Sp)
            );
        }
        assert!(!cache.off, "most of the first values were kept");
    }

    #[test]
    fn a_table_that_keeps_too_little_is_dropped_and_values_are_still_right() {
        let mut cache = AngleCache::default();
        for k in 0..2 * PROBE {
            let c = 1.0 - k as f64 * 1e-4;
            assert_eq!(cache.get(Channel::Pp, c, || (c, k)), (c, k));
        }
        assert!(cache.off && cache.slots.is_none());
    }
}
