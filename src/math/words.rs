//! Exact records of numbers as 64-bit words, for statistics that must survive a file and be
//! added again bit for bit (sharded Monte Carlo, `crate::report::shard`).
//!
//! An f64 is stored as its IEEE 754 bit pattern (`f64::to_bits`), so NaN, ±∞, −0 and every
//! subnormal come back exactly; counts and indices are stored as u64. Text formats are not
//! used because a decimal round trip is exact only with care, and JSON has no NaN.

/// Words being written.
#[derive(Debug, Default, Clone)]
pub struct WordWriter {
    /// The words so far.
    pub words: Vec<u64>,
}

impl WordWriter {
    /// An empty record.
    pub fn new() -> Self {
        Self::default()
    }
    /// Append a count or index.
    pub fn u64(&mut self, v: u64) {
        self.words.push(v);
    }
    /// Append a length or count held as usize.
    pub fn usize(&mut self, v: usize) {
        self.words.push(v as u64);
    }
    /// Append a number exactly (its bit pattern).
    pub fn f64(&mut self, v: f64) {
        self.words.push(v.to_bits());
    }
    /// Append numbers exactly.
    pub fn f64s(&mut self, v: &[f64]) {
        self.words.extend(v.iter().map(|x| x.to_bits()));
    }
    /// Append an optional index: `u64::MAX` stands for none.
    pub fn opt(&mut self, v: Option<usize>) {
        self.words.push(v.map_or(u64::MAX, |k| k as u64));
    }
}

/// Reading words back; every read checks that the record has the word, and the error tells
/// which word was missing or out of range.
#[derive(Debug)]
pub struct WordReader<'a> {
    words: &'a [u64],
    pos: usize,
}

/// A record shorter than its content needs, or a length that cannot be right.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("record ends or is malformed at word {word}: {what}")]
pub struct WordError {
    /// Index of the word (8 bytes each) in the record.
    pub word: usize,
    /// What was expected there.
    pub what: String,
}

impl<'a> WordReader<'a> {
    /// Read `words` from the start.
    pub fn new(words: &'a [u64]) -> Self {
        WordReader { words, pos: 0 }
    }
    /// The next word, or an error naming `what`.
    pub fn u64(&mut self, what: &str) -> Result<u64, WordError> {
        let w = self.words.get(self.pos).copied().ok_or_else(|| WordError { word: self.pos, what: format!("missing {what}") })?;
        self.pos += 1;
        Ok(w)
    }
    /// A length no larger than `max` (a corrupt length must not allocate without bound).
    pub fn len(&mut self, what: &str, max: usize) -> Result<usize, WordError> {
        let at = self.pos;
        let v = self.u64(what)?;
        if v > max as u64 {
            return Err(WordError { word: at, what: format!("{what} {v} above its bound {max}") });
        }
        Ok(v as usize)
    }
    /// The next number.
    pub fn f64(&mut self, what: &str) -> Result<f64, WordError> {
        Ok(f64::from_bits(self.u64(what)?))
    }
    /// The next `n` numbers.
    pub fn f64s(&mut self, n: usize, what: &str) -> Result<Vec<f64>, WordError> {
        if self.pos + n > self.words.len() {
            return Err(WordError { word: self.words.len(), what: format!("missing {what} ({n} numbers from word {})", self.pos) });
        }
        let v = self.words[self.pos..self.pos + n].iter().map(|&w| f64::from_bits(w)).collect();
        self.pos += n;
        Ok(v)
    }
    /// The next K words (a fixed set of counts).
    pub fn counts<const K: usize>(&mut self, what: &str) -> Result<[u64; K], WordError> {
        let mut c = [0u64; K];
        for v in &mut c {
            *v = self.u64(what)?;
        }
        Ok(c)
    }
    /// An optional index written by [`WordWriter::opt`].
    pub fn opt(&mut self, what: &str) -> Result<Option<usize>, WordError> {
        let w = self.u64(what)?;
        Ok((w != u64::MAX).then_some(w as usize))
    }
    /// Check that every word was read.
    pub fn finish(&self) -> Result<(), WordError> {
        if self.pos != self.words.len() {
            return Err(WordError { word: self.pos, what: format!("{} words left over", self.words.len() - self.pos) });
        }
        Ok(())
    }
}

/// Where a Monte Carlo's chunks come from and go (`crate::analysis::linear_mc`'s module docs: streaming fold and sharding); chunks are those of
/// the Monte Carlo engine using the plan.
pub enum ChunkPlan<'a> {
    /// Compute every chunk: a single process.
    All,
    /// Compute only shard `index` (1-based) of `count` and give each of its chunks, in chunk
    /// order, to `sink` as (chunk index, exact words).
    Shard {
        /// This shard, 1-based.
        index: usize,
        /// Shards in all.
        count: usize,
        /// Receives each computed chunk.
        sink: &'a mut dyn FnMut(usize, Vec<u64>) -> crate::error::Result<()>,
    },
    /// Compute no chunk: `source` gives chunk c's words, asked for c = 0, 1, 2, … in order.
    Merged {
        /// Gives the words of a chunk.
        source: &'a mut dyn FnMut(usize) -> crate::error::Result<Vec<u64>>,
    },
}

impl ChunkPlan<'_> {
    /// The chunks this plan computes or reads, out of `chunks`: a shard's
    /// ([`shard_chunks`]), else all.
    pub fn range(&self, chunks: usize) -> std::ops::Range<usize> {
        match self {
            ChunkPlan::Shard { index, count, .. } => shard_chunks(*index, *count, chunks),
            _ => 0..chunks,
        }
    }

    /// Every chunk of the plan out of `chunks`, in chunk order, to `fold` — the streaming fold
    /// of the Monte Carlo engines (`crate::analysis::linear_mc`, `crate::analysis::huang2018`,
    /// `crate::sim::closed_loop`). Merged: each chunk's words from `source`, read by
    /// `decode(c, words)` (which checks them against the study). Otherwise the chunks are
    /// computed by `compute(c)` in parallel, a window of 4 × the thread count at a time (so
    /// memory holds at most one window of outputs), and folded in chunk order, the first
    /// error in that order ending the walk; a shard's chunks also go to its sink as `encode`
    /// writes them, before they are folded.
    pub fn fold<T: Send>(
        &mut self,
        chunks: usize,
        mut decode: impl FnMut(usize, &[u64]) -> crate::error::Result<T>,
        compute: impl Fn(usize) -> crate::error::Result<T> + Sync + Send,
        encode: impl Fn(&T) -> Vec<u64>,
        mut fold: impl FnMut(T) -> crate::error::Result<()>,
    ) -> crate::error::Result<()> {
        use rayon::prelude::*;
        let range = self.range(chunks);
        if let ChunkPlan::Merged { source } = self {
            for c in range {
                let words = source(c)?;
                fold(decode(c, &words)?)?;
            }
            return Ok(());
        }
        // A single chunk is computed on the calling thread, as rayon would (a one-item range is
        // not split), without starting the thread pool: `simulate --runs 1` spawned a worker
        // per core that only spun and slept (docs/performance.md, session 12).
        if range.len() == 1 {
            let c = range.start;
            let out = compute(c)?;
            if let ChunkPlan::Shard { sink, .. } = self {
                sink(c, encode(&out))?;
            }
            return fold(out);
        }
        let window = 4 * rayon::current_num_threads().max(1);
        let mut start = range.start;
        while start < range.end {
            let end = (start + window).min(range.end);
            let outs: Vec<crate::error::Result<T>> = (start..end).into_par_iter().map(&compute).collect();
            for (c, out) in (start..end).zip(outs) {
                let out = out?;
                if let ChunkPlan::Shard { sink, .. } = self {
                    sink(c, encode(&out))?;
                }
                fold(out)?;
            }
            start = end;
        }
        Ok(())
    }
}

/// The chunks `[start, end)` of shard `index` (1-based) of `count`, out of `chunks` chunks:
/// contiguous ranges, `⌊(i−1)·C/N⌋ … ⌊i·C/N⌋`, that together cover 0..C once in order. A shard
/// is empty when N exceeds C.
pub fn shard_chunks(index: usize, count: usize, chunks: usize) -> std::ops::Range<usize> {
    let at = |i: usize| ((i as u128 * chunks as u128) / count.max(1) as u128) as usize;
    at(index - 1)..at(index)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_come_back_bit_for_bit_and_short_records_are_errors() {
        let xs = [0.1, -0.0, f64::NAN, f64::INFINITY, f64::MIN_POSITIVE / 3.0, 1e308];
        let mut w = WordWriter::new();
        w.f64s(&xs);
        w.opt(None);
        w.opt(Some(7));
        let mut r = WordReader::new(&w.words);
        let back = r.f64s(xs.len(), "xs").unwrap();
        assert!(xs.iter().zip(&back).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!((r.opt("a").unwrap(), r.opt("b").unwrap()), (None, Some(7)));
        r.finish().unwrap();
        assert_eq!(r.u64("more").unwrap_err().word, 8);
        let mut r = WordReader::new(&w.words[..3]);
        assert!(r.f64s(6, "xs").is_err());
        assert!(WordReader::new(&[5]).len("n", 4).is_err());
    }

    /// Oracle: the ranges tile 0..C in order, whatever C and N, and differ in size by ≤ 1.
    #[test]
    fn shards_tile_the_chunks() {
        for chunks in 0..40 {
            for count in 1..12 {
                let rs: Vec<_> = (1..=count).map(|i| shard_chunks(i, count, chunks)).collect();
                assert_eq!(rs[0].start, 0);
                assert_eq!(rs[count - 1].end, chunks);
                assert!(rs.windows(2).all(|w| w[0].end == w[1].start));
                let (lo, hi) = (rs.iter().map(|r| r.len()).min().unwrap(), rs.iter().map(|r| r.len()).max().unwrap());
                assert!(hi - lo <= 1);
            }
        }
    }
}
