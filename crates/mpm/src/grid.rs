//! The compact background grid: a dense block of nodes over the particles' bounding box only.
//!
//! Node `g` (a `D`-tuple of global indices) sits at `g·dx` from the domain origin, exactly as on a
//! grid covering the whole domain, so results do not depend on where the block starts. Each step the
//! block is re-fitted to the particles' stencils, so clearing and scanning cost scales with the body,
//! not with the domain (the original cleared and scanned a dense 250³ grid every step).

// The stencil loops index several per-axis arrays with one axis or offset variable.
#![allow(clippy::needless_range_loop)]

use crate::math::{Real, Vector};
use crate::transfer::Weights;

/// Number of nodes in the quadratic B-spline stencil of one particle: 3^D.
pub const fn stencil_len(d: usize) -> usize {
    if d == 2 {
        9
    } else {
        27
    }
}

/// One grid node as four numbers: elements `0..D` hold the momentum in kg·m/s after
/// particle-to-grid and the velocity in m/s after the grid update; element 3 holds the mass in kg
/// (in 2D element 2 is unused). Four lanes in both dimensions let one SIMD add update a node.
pub type Node = [Real; 4];

/// Index of the mass in a [`Node`].
pub const MASS: usize = 3;

/// The velocity (or momentum) part of a node.
#[inline(always)]
pub fn node_vector<const D: usize>(n: &Node) -> Vector<D> {
    Vector::<D>::from_fn(|d, _| n[d])
}

/// The dense block of nodes `lo ..= lo + dims − 1` (global indices, per axis).
#[derive(Debug, Clone)]
pub struct Grid<const D: usize> {
    /// Global index of the block's first node on each axis.
    pub lo: [i64; D],
    /// Number of nodes on each axis.
    pub dims: [usize; D],
    /// Linear stride of each axis (the last axis is contiguous).
    pub strides: [usize; D],
    /// Linear offsets of the 3^D stencil nodes from the stencil's base node.
    pub stencil: [usize; 27],
    /// The nodes, `dims.iter().product()` of them in use.
    pub nodes: Vec<Node>,
    /// Scratch for particle-to-grid: each particle's momentum vectors, see
    /// [`crate::transfer::ParticleMomentum`].
    pub(crate) momenta: Vec<[Node; 4]>,
    /// Each particle's stencil weights at its current position, written by grid-to-particle for
    /// the next step (so the weights are computed once per step, not once per pass).
    pub(crate) weights: Vec<Weights<D>>,
    /// True while `weights` belongs to the particles' current positions.
    pub(crate) weights_valid: bool,
    /// With FLIP ([`crate::SimParams::flip`] > 0): the nodes of the transferred momentum alone,
    /// then each node's velocity increment over the grid update (see `transfer::flip`).
    pub(crate) flip: Vec<Node>,
}

impl<const D: usize> Default for Grid<D> {
    fn default() -> Self {
        Self {
            lo: [0; D],
            dims: [0; D],
            strides: [0; D],
            stencil: [0; 27],
            nodes: Vec::new(),
            momenta: Vec::new(),
            weights: Vec::new(),
            weights_valid: false,
            flip: Vec::new(),
        }
    }
}

impl<const D: usize> Grid<D> {
    /// Re-fits the block to span the stencil bases `base_lo ..= base_hi` and clears it.
    pub fn fit(&mut self, base_lo: [i64; D], base_hi: [i64; D]) {
        let mut count = 1usize;
        for d in 0..D {
            self.lo[d] = base_lo[d];
            self.dims[d] = (base_hi[d] - base_lo[d] + 3) as usize;
            count *= self.dims[d];
        }
        let mut stride = 1usize;
        for d in (0..D).rev() {
            self.strides[d] = stride;
            stride *= self.dims[d];
        }
        for (k, o) in stencil_offsets::<D>().enumerate() {
            self.stencil[k] = (0..D).map(|d| o[d] * self.strides[d]).sum();
        }
        if self.nodes.len() < count {
            self.nodes.resize(count, [0.0; 4]);
        }
        self.nodes[..count].fill([0.0; 4]);
    }

    /// Number of nodes in use.
    pub fn len(&self) -> usize {
        self.dims.iter().product()
    }

    /// True when the block is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Linear index of the node with global indices `g` (which must lie in the block).
    #[inline(always)]
    pub fn index(&self, g: &[i64; D]) -> usize {
        let mut i = 0usize;
        for d in 0..D {
            i += (g[d] - self.lo[d]) as usize * self.strides[d];
        }
        i
    }

    /// Nodes in use.
    pub fn active(&self) -> &[Node] {
        &self.nodes[..self.len()]
    }
}

/// The 3^D stencil offsets in the grid's linear order (last axis fastest).
pub fn stencil_offsets<const D: usize>() -> impl Iterator<Item = [usize; D]> {
    (0..stencil_len(D)).map(|k| {
        let mut o = [0usize; D];
        let mut r = k;
        for d in (0..D).rev() {
            o[d] = r % 3;
            r /= 3;
        }
        o
    })
}
