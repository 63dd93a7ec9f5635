//! Named reward components. A reward records every term it adds, so training statistics (and the
//! reflection the LLM reads) can report each one separately.
//!
//! Self-contained on purpose: the same source is compiled into the trainer and into every reward
//! candidate. Names live inline (no pointers), so the layout is plain data on both sides.

/// The most terms one reward may record.
pub const MAX_TERMS: usize = 32;
/// Longest term name in bytes; longer names are cut.
pub const MAX_TERM_NAME: usize = 31;

/// The terms recorded by one reward evaluation.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct Terms {
    len: u32,
    name_len: [u8; MAX_TERMS],
    names: [[u8; MAX_TERM_NAME]; MAX_TERMS],
    values: [f64; MAX_TERMS],
}

impl Default for Terms {
    fn default() -> Self {
        Terms::EMPTY
    }
}

impl Terms {
    /// No terms.
    pub const EMPTY: Terms = Terms {
        len: 0,
        name_len: [0; MAX_TERMS],
        names: [[0; MAX_TERM_NAME]; MAX_TERMS],
        values: [0.0; MAX_TERMS],
    };

    /// Records `value` under `name` and returns it, so a reward can write
    /// `total += t.add("tracking", 1.5 * tracking);`. Adding the same name again adds to it.
    /// Terms beyond `MAX_TERMS` are summed into the last one.
    pub fn add(&mut self, name: &str, value: f64) -> f64 {
        let bytes = name.as_bytes();
        let bytes = &bytes[..bytes.len().min(MAX_TERM_NAME)];
        let n = self.len as usize;
        for i in 0..n {
            if &self.names[i][..self.name_len[i] as usize] == bytes {
                self.values[i] += value;
                return value;
            }
        }
        if n == MAX_TERMS {
            self.values[MAX_TERMS - 1] += value;
            return value;
        }
        self.names[n][..bytes.len()].copy_from_slice(bytes);
        self.name_len[n] = bytes.len() as u8;
        self.values[n] = value;
        self.len += 1;
        value
    }

    /// Forgets all terms.
    pub fn clear(&mut self) {
        self.len = 0;
    }

    /// Number of terms recorded.
    pub fn len(&self) -> usize {
        self.len as usize
    }

    /// Whether no term was recorded.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Name of term `i` (empty if it is not valid UTF-8 after cutting).
    pub fn name(&self, i: usize) -> &str {
        core::str::from_utf8(&self.names[i][..self.name_len[i] as usize]).unwrap_or("")
    }

    /// Value of term `i`.
    pub fn value(&self, i: usize) -> f64 {
        self.values[i]
    }
}
