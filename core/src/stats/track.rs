//! A run's observables as block means in bounded memory: every step's stress, rate, mean `e1`
//! and mean `e3` are summed into blocks of equal length, with the basin jumps and one energy
//! sample per block (the energy is a pass over the sites, so it is measured once per block, not
//! every step). When [`CAPACITY`] blocks are full, neighbours merge pairwise and the block length
//! doubles, so a track of any length keeps at most [`CAPACITY`] blocks and never forgets its start,
//! which equilibration detection needs.

use crate::observable::Observable;
use crate::snapshot::{Reader, SnapshotError, Writer};

/// Blocks a track keeps (even, so that merging pairs leaves no odd one out).
pub const CAPACITY: usize = 4096;

/// One step's per-step observables, in [`Observable`] order (no energy).
pub type StepValues = [f64; 4];

/// A full block: the means of its steps (the energy: of its samples) and its jumps.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Block {
    means: [f64; 5],
    pub jumps: u64,
}

impl Block {
    pub fn get(&self, o: Observable) -> f64 {
        self.means[o.index()]
    }
}

/// Block means of a run, from its first step.
#[derive(Debug, Clone, PartialEq)]
pub struct Track {
    block_steps: u64,
    in_block: u64,
    sums: StepValues,
    jumps: u64,
    blocks: Vec<Block>,
}

impl Track {
    /// A track whose first blocks are `block_steps` steps long (at least 1).
    pub fn new(block_steps: u64) -> Self {
        Self {
            block_steps: block_steps.max(1),
            in_block: 0,
            sums: [0.0; 4],
            jumps: 0,
            blocks: Vec::with_capacity(CAPACITY),
        }
    }

    /// Adds a step. `energy` is called once per block, at the step that completes it.
    #[inline]
    pub fn push(&mut self, values: StepValues, jumps: u64, energy: impl FnOnce() -> f64) {
        for (s, v) in self.sums.iter_mut().zip(values) {
            *s += v;
        }
        self.jumps += jumps;
        self.in_block += 1;
        if self.in_block == self.block_steps {
            let n = self.block_steps as f64;
            let s = self.sums;
            self.blocks.push(Block { means: [s[0] / n, s[1] / n, s[2] / n, s[3] / n, energy()], jumps: self.jumps });
            self.sums = [0.0; 4];
            self.jumps = 0;
            self.in_block = 0;
            if self.blocks.len() == CAPACITY {
                self.merge();
            }
        }
    }

    fn merge(&mut self) {
        let merged: Vec<Block> = self
            .blocks
            .chunks_exact(2)
            .map(|p| {
                let mut means = [0.0; 5];
                for (k, m) in means.iter_mut().enumerate() {
                    *m = 0.5 * (p[0].means[k] + p[1].means[k]);
                }
                Block { means, jumps: p[0].jumps + p[1].jumps }
            })
            .collect();
        self.blocks = merged;
        self.block_steps *= 2;
    }

    /// Steps in a full block now.
    pub fn block_steps(&self) -> u64 {
        self.block_steps
    }

    /// The full blocks, oldest first.
    pub fn blocks(&self) -> &[Block] {
        &self.blocks
    }

    /// Steps pushed.
    pub fn steps(&self) -> u64 {
        self.blocks.len() as u64 * self.block_steps + self.in_block
    }

    /// The block means of `o`, oldest first.
    pub fn series(&self, o: Observable) -> Vec<f64> {
        self.blocks.iter().map(|b| b.get(o)).collect()
    }

    /// Mean of `o` over every step from the start of block `from` (full blocks and the partial
    /// one; the energy over its samples, which the partial block has none of).
    pub fn mean_from(&self, o: Observable, from: usize) -> f64 {
        let full = &self.blocks[from.min(self.blocks.len())..];
        let i = o.index();
        let full_sum: f64 = full.iter().map(|b| b.means[i]).sum();
        if o == Observable::Energy || self.in_block == 0 {
            return full_sum / full.len().max(1) as f64;
        }
        let steps = full.len() as f64 * self.block_steps as f64 + self.in_block as f64;
        (full_sum * self.block_steps as f64 + self.sums[i]) / steps
    }

    /// Basin jumps from the start of block `from`, the partial block included.
    pub fn jumps_from(&self, from: usize) -> u64 {
        self.blocks[from.min(self.blocks.len())..].iter().map(|b| b.jumps).sum::<u64>() + self.jumps
    }

    /// Steps from the start of block `from`, the partial block included.
    pub fn steps_from(&self, from: usize) -> u64 {
        self.steps() - from.min(self.blocks.len()) as u64 * self.block_steps
    }
}

impl Track {
    /// Appends the track (block length, the partial block, every full block) to `w`.
    pub fn save_state(&self, w: &mut Writer) {
        w.u64(self.block_steps);
        w.u64(self.in_block);
        for s in self.sums {
            w.f64(s);
        }
        w.u64(self.jumps);
        w.u64(self.blocks.len() as u64);
        for b in &self.blocks {
            for m in b.means {
                w.f64(m);
            }
            w.u64(b.jumps);
        }
    }

    /// The track [`Track::save_state`] wrote.
    pub fn restore_state(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        let block_steps = r.u64()?;
        let in_block = r.u64()?;
        let mut sums = [0.0; 4];
        for s in &mut sums {
            *s = r.f64()?;
        }
        let jumps = r.u64()?;
        let n = r.u64()?;
        if block_steps == 0 || in_block >= block_steps || n >= CAPACITY as u64 {
            return Err(SnapshotError::Mismatch(format!(
                "a track of {n} blocks of {block_steps} steps, {in_block} in the last"
            )));
        }
        let mut blocks = Vec::with_capacity(CAPACITY);
        for _ in 0..n {
            let mut means = [0.0; 5];
            for m in &mut means {
                *m = r.f64()?;
            }
            blocks.push(Block { means, jumps: r.u64()? });
        }
        Ok(Self { block_steps, in_block, sums, jumps, blocks })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_restored_track_goes_on_as_the_original() {
        let mut t = Track::new(5);
        let push =
            |t: &mut Track, i: u64| t.push([i as f64, 0.5, (i as f64).sin(), 1.0 / (1 + i) as f64], i % 3, || i as f64);
        for i in 0..(5 * CAPACITY as u64 + 3) {
            push(&mut t, i);
        }
        let mut w = Writer::new();
        t.save_state(&mut w);
        let payload = w.into_payload();
        let mut r = Reader::new(&payload);
        let mut back = Track::restore_state(&mut r).unwrap();
        r.finish().unwrap();
        assert_eq!(back, t);
        for i in 0..10_000 {
            push(&mut t, i);
            push(&mut back, i);
        }
        assert_eq!(back, t);
    }

    #[test]
    fn blocks_merge_and_keep_the_mean() {
        let mut t = Track::new(3);
        let mut energies = 0;
        // One merge: 3-step blocks fill the capacity, then 6-step blocks half of it again.
        let n = 3 * CAPACITY as u64 + 3 * CAPACITY as u64 / 2 + 7;
        for i in 0..n {
            t.push([i as f64, 1.0, -(i as f64), 0.0], 1, || {
                energies += 1;
                2.0
            });
        }
        assert!(t.blocks().len() < CAPACITY);
        assert_eq!(t.block_steps(), 6);
        assert_eq!(t.steps(), n);
        assert_eq!(energies, CAPACITY as u64 + (n - 3 * CAPACITY as u64) / 6);
        let exact = (n - 1) as f64 / 2.0;
        assert!((t.mean_from(Observable::Stress, 0) - exact).abs() < 1e-9 * exact);
        assert_eq!(t.mean_from(Observable::Energy, 0), 2.0);
        assert_eq!(t.jumps_from(0), n);
        let from = 100;
        let first = from as u64 * t.block_steps();
        let exact_tail = (first + n - 1) as f64 / 2.0;
        assert!((t.mean_from(Observable::Stress, from) - exact_tail).abs() < 1e-9 * exact_tail);
        assert_eq!(t.steps_from(from), n - first);
        assert_eq!(t.jumps_from(from), n - first);
    }
}
