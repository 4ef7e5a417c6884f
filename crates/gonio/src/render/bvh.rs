//! Bounding volume hierarchies: a binary tree built by the binned surface
//! area heuristic over all three axes (Wald 2007, "On fast construction of
//! SAH-based bounding volume hierarchies"; pbrt-v4 §7.3), collapsed into an
//! 8-wide tree (Dammertz et al. 2008, "Shallow bounding volume hierarchies
//! for fast SIMD ray tracing of incoherent rays"; Wald et al. 2008, "Getting
//! rid of packets"): each node holds its eight children's boxes as
//! structure-of-arrays, tested against a ray at once (one AVX2 register
//! where the processor has it, two SSE2 halves otherwise; same operations,
//! same results), and the hit children are visited nearest first. Triangles
//! sit in leaves as packets of four ([`super::tri4`]); the same tree holds
//! analytic shapes (spheres).
//!
//! The project's own rather than a crate: it keeps the hit record
//! (barycentrics, primitive ids) in gonio's types and needs nothing else.

use super::ray::Ray;
use super::tri4::Tri4;
use crate::geometry::Vec3;
use glam::{Vec3A, Vec4};
use std::mem::MaybeUninit;

/// An axis-aligned box (SIMD lanes: the build unions millions of them).
#[derive(Clone, Copy, Debug)]
pub struct Aabb {
    pub min: Vec3A,
    pub max: Vec3A,
}

impl Aabb {
    pub const EMPTY: Aabb = Aabb { min: Vec3A::splat(f32::INFINITY), max: Vec3A::splat(f32::NEG_INFINITY) };
    pub fn new(min: Vec3, max: Vec3) -> Aabb {
        Aabb { min: min.into(), max: max.into() }
    }
    #[inline]
    pub fn grow(&mut self, p: Vec3A) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }
    #[inline]
    pub fn union(&self, o: &Aabb) -> Aabb {
        Aabb { min: self.min.min(o.min), max: self.max.max(o.max) }
    }
    #[inline]
    pub fn area(&self) -> f32 {
        let d = (self.max - self.min).max(Vec3A::ZERO);
        2.0 * (d.x * d.y + d.y * d.z + d.z * d.x)
    }
    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }
    #[inline]
    pub fn centroid(&self) -> Vec3A {
        (self.min + self.max) * 0.5
    }
}

/// A triangle as the build takes it: a vertex, two edges, and its ids.
#[derive(Clone, Copy, Debug)]
pub struct Tri {
    pub v0: Vec3,
    pub e1: Vec3,
    pub e2: Vec3,
    pub shape: u32,
    pub prim: u32,
}

#[derive(Clone, Copy, Debug)]
pub struct TriHit {
    pub t: f32,
    pub b1: f32,
    pub b2: f32,
    pub shape: u32,
    pub prim: u32,
}

/// A ray prepared for box tests: origin, reciprocal direction (never
/// infinite, so 0·∞ cannot make a NaN), and which slab side is near per axis.
#[derive(Clone, Copy, Debug)]
struct RayBox {
    o: [f32; 3],
    inv: [f32; 3],
    near: [usize; 3],
}

impl RayBox {
    #[inline(always)]
    fn new(ray: &Ray) -> RayBox {
        let inv = |d: f32| {
            let d = if d.abs() < 1e-30 { 1e-30f32.copysign(d) } else { d };
            1.0 / d
        };
        let v = [inv(ray.d.x), inv(ray.d.y), inv(ray.d.z)];
        RayBox { o: ray.o.to_array(), inv: v, near: v.map(|x| (x < 0.0) as usize) }
    }
}

/// Children per node.
const WIDTH: usize = 8;

/// Eight children: boxes as structure-of-arrays (`b[2·axis]` = min,
/// `b[2·axis + 1]` = max of each child on that axis) and references.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(32))]
struct Node8 {
    b: [[f32; WIDTH]; 6],
    child: [u32; WIDTH],
}

/// A child reference: an inner node's index, or a leaf's first item and count.
const LEAF: u32 = 1 << 31;
const LEAF_COUNT_BITS: u32 = 3;
/// Most items (triangle packets, spheres) in one leaf.
pub const MAX_LEAF_ITEMS: usize = 1 << LEAF_COUNT_BITS;
/// Unused child slots (their boxes are empty, so they are never reached).
const NONE: u32 = u32::MAX;

fn leaf_ref(first: usize, count: usize) -> u32 {
    debug_assert!((1..=MAX_LEAF_ITEMS).contains(&count));
    assert!(first < (1 << (31 - LEAF_COUNT_BITS)), "too many primitives for the BVH's leaf references");
    LEAF | (first as u32) << LEAF_COUNT_BITS | (count as u32 - 1)
}

/// Conservative box tests (pbrt-v4's robust traversal, 1 + 2γ₃).
const FAR_SCALE: f32 = 1.0 + 2.0 * 3.0 * f32::EPSILON * 0.5 / (1.0 - 3.0 * f32::EPSILON * 0.5);

/// Binary SAH depth beyond which splits fall back to the object median (bounds the traversal stack).
const MAX_SAH_DEPTH: usize = 40;
/// Seven pushes per level over at most 72 levels (`MAX_SAH_DEPTH` + 32 median splits).
const STACK: usize = 512;

/// An 8-wide BVH over primitives given by their boxes; leaves refer to item
/// ranges laid out by the caller (`make_leaf`).
#[derive(Debug, Default, Clone)]
pub struct Tree {
    nodes: Vec<Node8>,
    bounds: Option<Aabb>,
    /// Box tests with AVX2 (detected at build time; `false`: the portable SSE2 path).
    avx2: bool,
}

/// How many items of `n` primitives a leaf takes (triangles: packets of 4).
type Blocks = fn(usize) -> usize;

struct Build<'a> {
    bounds: &'a [Aabb],
    cent: &'a [Vec3A],
    blocks: Blocks,
    max_leaf: usize,
}

enum BNode {
    Leaf { bb: Aabb, first: usize, count: usize },
    Inner { bb: Aabb, kids: Box<[BNode; 2]> },
}

impl BNode {
    fn bb(&self) -> &Aabb {
        match self {
            BNode::Leaf { bb, .. } | BNode::Inner { bb, .. } => bb,
        }
    }
}

const BINS: usize = 32;

impl Build<'_> {
    /// Partition `idx` (the primitives `first..first + idx.len()` of the final order).
    fn node(&self, idx: &mut [u32], first: usize, depth: usize) -> BNode {
        let mut bb = Aabb::EMPTY;
        let mut cb = Aabb::EMPTY;
        for &i in idx.iter() {
            bb = bb.union(&self.bounds[i as usize]);
            cb.grow(self.cent[i as usize]);
        }
        let n = idx.len();
        if (self.blocks)(n) <= 1 {
            return BNode::Leaf { bb, first, count: n };
        }
        let ext = cb.max - cb.min;
        let mut split = None;
        if depth < MAX_SAH_DEPTH {
            // Binned SAH over every axis with extent: cost in leaf items, traversal = 1.
            let mut best = (f32::INFINITY, 0usize, 0usize);
            // Small nodes: fewer bins (as many as primitives) cost less and lose nothing.
            let nbins = n.clamp(4, BINS);
            // One pass bins all three axes (an axis without extent bins everything into 0).
            let scale = Vec3A::select(ext.cmpgt(Vec3A::ZERO), Vec3A::splat(nbins as f32) / ext, Vec3A::ZERO);
            let top = Vec3A::splat((nbins - 1) as f32);
            let mut bins = [[(Aabb::EMPTY, 0usize); BINS]; 3];
            for &i in idx.iter() {
                let k = ((self.cent[i as usize] - cb.min) * scale).clamp(Vec3A::ZERO, top);
                let b = &self.bounds[i as usize];
                for (axis, kf) in [k.x, k.y, k.z].into_iter().enumerate() {
                    let bin = &mut bins[axis][kf as usize];
                    bin.0 = bin.0.union(b);
                    bin.1 += 1;
                }
            }
            for axis in 0..3 {
                if !(ext[axis] > 0.0) {
                    continue;
                }
                let bins = &bins[axis];
                let mut right = [(0f32, 0usize); BINS];
                let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
                for k in (1..nbins).rev() {
                    acc = acc.union(&bins[k].0);
                    cnt += bins[k].1;
                    right[k] = (acc.area(), cnt);
                }
                let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
                for k in 1..nbins {
                    acc = acc.union(&bins[k - 1].0);
                    cnt += bins[k - 1].1;
                    if cnt == 0 || right[k].1 == 0 {
                        continue;
                    }
                    let cost = acc.area() * (self.blocks)(cnt) as f32 + right[k].0 * (self.blocks)(right[k].1) as f32;
                    if cost < best.0 {
                        best = (cost, axis, k);
                    }
                }
            }
            let area = bb.area();
            let leaf_cost = area * (self.blocks)(n) as f32;
            if best.2 > 0 {
                if n <= self.max_leaf && area + best.0 >= leaf_cost {
                    return BNode::Leaf { bb, first, count: n };
                }
                let (axis, k) = (best.1, best.2);
                let (lo, sc, top) = (cb.min[axis], scale[axis], (nbins - 1) as f32);
                let mut l = 0;
                for j in 0..n {
                    let b = ((self.cent[idx[j] as usize][axis] - lo) * sc).clamp(0.0, top) as usize;
                    if b < k {
                        idx.swap(j, l);
                        l += 1;
                    }
                }
                split = Some(l);
            }
        }
        let mid = match split {
            Some(l) if l > 0 && l < n => l,
            _ => {
                // Object median along the widest centroid axis (coincident centroids, or too deep).
                let axis = if ext.x >= ext.y && ext.x >= ext.z { 0 } else if ext.y >= ext.z { 1 } else { 2 };
                let mid = n / 2;
                idx.select_nth_unstable_by(mid, |a, b| self.cent[*a as usize][axis].total_cmp(&self.cent[*b as usize][axis]));
                mid
            }
        };
        let (left, right) = idx.split_at_mut(mid);
        let (l, r) = if n > 4096 {
            rayon::join(|| self.node(left, first, depth + 1), || self.node(right, first + mid, depth + 1))
        } else {
            (self.node(left, first, depth + 1), self.node(right, first + mid, depth + 1))
        };
        BNode::Inner { bb, kids: Box::new([l, r]) }
    }
}

impl Tree {
    /// Build over primitives with the given boxes. `blocks(n)` is the number
    /// of leaf items `n` primitives take; `max_leaf` the most primitives in a
    /// leaf. `make_leaf(primitives)` lays out a leaf's items and returns
    /// (first item, item count ≤ [`MAX_LEAF_ITEMS`]).
    pub fn build(bounds: &[Aabb], blocks: Blocks, max_leaf: usize, mut make_leaf: impl FnMut(&[u32]) -> (usize, usize)) -> Tree {
        if bounds.is_empty() {
            return Tree::default();
        }
        let cent: Vec<Vec3A> = bounds.iter().map(|b| b.centroid()).collect();
        let mut idx: Vec<u32> = (0..bounds.len() as u32).collect();
        let b = Build { bounds, cent: &cent, blocks, max_leaf };
        let root = b.node(&mut idx, 0, 0);
        let mut tree = Tree { nodes: Vec::with_capacity(bounds.len() / 4 + 1), bounds: Some(*root.bb()), avx2: has_avx2() };
        let mut leaf = |first: usize, count: usize| -> u32 {
            let (f, c) = make_leaf(&idx[first..first + count]);
            leaf_ref(f, c)
        };
        match &root {
            BNode::Leaf { first, count, .. } => {
                let r = leaf(*first, *count);
                tree.nodes.push(Node8 { b: empty_boxes(), child: [NONE; WIDTH] });
                set_child(&mut tree.nodes[0], 0, root.bb(), r);
            }
            BNode::Inner { .. } => {
                tree.wide(&root, &mut leaf);
            }
        }
        tree
    }

    pub fn bounds(&self) -> Aabb {
        self.bounds.unwrap_or(Aabb::EMPTY)
    }

    /// Use the portable box tests even where AVX2 is available (tests compare both).
    pub fn set_portable(&mut self, portable: bool) {
        self.avx2 = !portable && has_avx2();
    }

    /// Lay out the wide node for binary inner node `n` (depth first), returning its index.
    fn wide(&mut self, n: &BNode, leaf: &mut impl FnMut(usize, usize) -> u32) -> u32 {
        let BNode::Inner { kids, .. } = n else { unreachable!() };
        // Open the largest inner child until there are WIDTH.
        let mut set: Vec<&BNode> = vec![&kids[0], &kids[1]];
        while set.len() < WIDTH {
            let pick = set
                .iter()
                .enumerate()
                .filter(|(_, c)| matches!(c, BNode::Inner { .. }))
                .max_by(|a, b| a.1.bb().area().total_cmp(&b.1.bb().area()))
                .map(|(i, _)| i);
            let Some(i) = pick else { break };
            let BNode::Inner { kids, .. } = set.swap_remove(i) else { unreachable!() };
            set.push(&kids[0]);
            set.push(&kids[1]);
        }
        let me = self.nodes.len();
        self.nodes.push(Node8 { b: empty_boxes(), child: [NONE; WIDTH] });
        for (k, c) in set.into_iter().enumerate() {
            let r = match c {
                BNode::Leaf { first, count, .. } => leaf(*first, *count),
                BNode::Inner { .. } => self.wide(c, leaf),
            };
            set_child(&mut self.nodes[me], k, c.bb(), r);
        }
        me as u32
    }

    /// Visit the leaves a ray reaches, nearest box first. `hit(first, count,
    /// tmax)` tests a leaf's items, lowers `tmax` on a closer hit and returns
    /// whether it hit; with `any` the walk stops at the first hit.
    #[inline]
    pub fn traverse(&self, ray: &Ray, any: bool, hit: impl FnMut(usize, usize, &mut f32) -> bool) -> bool {
        self.traverse_prefetching(ray, any, hit, |_| {})
    }

    /// `traverse`, with `prefetch_leaf(first)` asked to start loading a
    /// leaf's items when the leaf is put on the stack for later.
    #[inline]
    pub fn traverse_prefetching(&self, ray: &Ray, any: bool, hit: impl FnMut(usize, usize, &mut f32) -> bool, prefetch_leaf: impl Fn(usize)) -> bool {
        if self.nodes.is_empty() {
            return false;
        }
        #[cfg(target_arch = "x86_64")]
        if self.avx2 {
            // SAFETY: `avx2` is set only where the processor has AVX2 and FMA.
            return unsafe { avx2::traverse(self, ray, any, hit, prefetch_leaf) };
        }
        let rb = RayBox::new(ray);
        let o = rb.o.map(Vec4::splat);
        let inv = rb.inv.map(Vec4::splat);
        self.walk(ray.tmax, any, hit, prefetch_leaf, |n, tmax| slab8_portable(n, &rb, &o, &inv, tmax))
    }

    /// Start loading child reference `r` (a node's four cache lines, or a leaf's items).
    #[inline(always)]
    fn prefetch_child(&self, r: u32, prefetch_leaf: &impl Fn(usize)) {
        if r & LEAF != 0 {
            prefetch_leaf(((r & !LEAF) >> LEAF_COUNT_BITS) as usize);
        } else if let Some(n) = self.nodes.get(r as usize) {
            // 224 bytes at 32-byte alignment: the lines holding bytes 0, 64, 128 and 223.
            let p = n as *const Node8 as *const u8;
            for off in [0, 64, 128, 223] {
                // SAFETY: every offset lies inside the node.
                super::prefetch(unsafe { &*p.add(off) });
            }
        }
    }

    /// The walk, given the eight-box test (the portable or the AVX2 one).
    #[inline(always)]
    fn walk(
        &self,
        tmax: f32,
        any: bool,
        mut hit: impl FnMut(usize, usize, &mut f32) -> bool,
        prefetch_leaf: impl Fn(usize),
        test: impl Fn(&Node8, f32) -> (u32, [f32; WIDTH]),
    ) -> bool {
        let mut tmax = tmax;
        let mut found = false;
        // Uninitialized: zeroing 4 KiB per ray would cost more than most traversals.
        let mut stack = [MaybeUninit::<(u32, f32)>::uninit(); STACK];
        let mut sp = 0usize;
        let mut cur = 0u32;
        loop {
            if cur & LEAF != 0 {
                let first = ((cur & !LEAF) >> LEAF_COUNT_BITS) as usize;
                let count = (cur & (MAX_LEAF_ITEMS as u32 - 1)) as usize + 1;
                if hit(first, count, &mut tmax) {
                    found = true;
                    if any {
                        return true;
                    }
                }
            } else {
                let node = &self.nodes[cur as usize];
                let (mask, tn) = test(node, tmax);
                if mask != 0 {
                    let mut bits = mask;
                    let k = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if bits == 0 {
                        cur = node.child[k];
                        continue;
                    }
                    if any {
                        // Any hit ends the walk: order matters little, sorting costs more than it saves.
                        cur = node.child[k];
                        while bits != 0 {
                            let k = bits.trailing_zeros() as usize;
                            bits &= bits - 1;
                            stack[sp] = MaybeUninit::new((node.child[k], tn[k]));
                            self.prefetch_child(node.child[k], &prefetch_leaf);
                            sp += 1;
                        }
                        continue;
                    }
                    // Two or more children: sort by entry distance (farthest first), push all but the nearest.
                    let mut c = [(0u32, 0f32); WIDTH];
                    c[0] = (node.child[k], tn[k]);
                    let mut m = 1;
                    while bits != 0 {
                        let k = bits.trailing_zeros() as usize;
                        bits &= bits - 1;
                        let mut j = m;
                        while j > 0 && c[j - 1].1 < tn[k] {
                            c[j] = c[j - 1];
                            j -= 1;
                        }
                        c[j] = (node.child[k], tn[k]);
                        m += 1;
                    }
                    // Those visited later start loading now.
                    for e in &c[..m - 1] {
                        stack[sp] = MaybeUninit::new(*e);
                        self.prefetch_child(e.0, &prefetch_leaf);
                        sp += 1;
                    }
                    cur = c[m - 1].0;
                    continue;
                }
            }
            // Pop the next child not beyond the closest hit so far.
            loop {
                if sp == 0 {
                    return found;
                }
                sp -= 1;
                // SAFETY: entries below `sp` were written by the pushes above.
                let (node, t) = unsafe { stack[sp].assume_init() };
                if t <= tmax {
                    cur = node;
                    break;
                }
            }
        }
    }
}

fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        // The kernels' choice (`GONIO_SIMD=portable` or `GONIO_NO_SIMD` select the portable tests here too).
        crate::simd::best_level() >= crate::simd::Level::Avx2
    }
    #[cfg(not(target_arch = "x86_64"))]
    false
}

/// The eight slab tests as two four-lane halves: a bit per child whose box
/// the ray enters before `tmax`, and the entry distances.
#[inline(always)]
fn slab8_portable(n: &Node8, r: &RayBox, o: &[Vec4; 3], inv: &[Vec4; 3], tmax: f32) -> (u32, [f32; WIDTH]) {
    let mut tn_all = [0f32; WIDTH];
    let mut mask = 0;
    for h in 0..2 {
        let ld = |k: usize| Vec4::from_slice(&n.b[k][4 * h..4 * h + 4]);
        let tx0 = (ld(r.near[0]) - o[0]) * inv[0];
        let tx1 = (ld(1 - r.near[0]) - o[0]) * inv[0];
        let ty0 = (ld(2 + r.near[1]) - o[1]) * inv[1];
        let ty1 = (ld(3 - r.near[1]) - o[1]) * inv[1];
        let tz0 = (ld(4 + r.near[2]) - o[2]) * inv[2];
        let tz1 = (ld(5 - r.near[2]) - o[2]) * inv[2];
        let tn = tx0.max(ty0).max(tz0.max(Vec4::ZERO));
        let tf = tx1.min(ty1).min(tz1.min(Vec4::splat(tmax))) * FAR_SCALE;
        mask |= tn.cmple(tf).bitmask() << (4 * h);
        tn.write_to_slice(&mut tn_all[4 * h..4 * h + 4]);
    }
    (mask, tn_all)
}

/// The same tests in one 8-lane AVX register (same operations, same results).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{Node8, RayBox, Tree, FAR_SCALE, WIDTH};
    use crate::render::ray::Ray;
    use std::arch::x86_64::*;

    #[target_feature(enable = "avx2,fma")]
    pub(super) unsafe fn traverse(tree: &Tree, ray: &Ray, any: bool, hit: impl FnMut(usize, usize, &mut f32) -> bool, prefetch_leaf: impl Fn(usize)) -> bool {
        let rb = RayBox::new(ray);
        let o = rb.o.map(|x| _mm256_set1_ps(x));
        let inv = rb.inv.map(|x| _mm256_set1_ps(x));
        let (zero, scale) = (_mm256_setzero_ps(), _mm256_set1_ps(FAR_SCALE));
        let test = |n: &Node8, tmax: f32| -> (u32, [f32; WIDTH]) {
            // SAFETY: Node8 is 32-byte aligned and each row holds 8 floats.
            let ld = |k: usize| unsafe { _mm256_load_ps(n.b[k].as_ptr()) };
            let tx0 = _mm256_mul_ps(_mm256_sub_ps(ld(rb.near[0]), o[0]), inv[0]);
            let tx1 = _mm256_mul_ps(_mm256_sub_ps(ld(1 - rb.near[0]), o[0]), inv[0]);
            let ty0 = _mm256_mul_ps(_mm256_sub_ps(ld(2 + rb.near[1]), o[1]), inv[1]);
            let ty1 = _mm256_mul_ps(_mm256_sub_ps(ld(3 - rb.near[1]), o[1]), inv[1]);
            let tz0 = _mm256_mul_ps(_mm256_sub_ps(ld(4 + rb.near[2]), o[2]), inv[2]);
            let tz1 = _mm256_mul_ps(_mm256_sub_ps(ld(5 - rb.near[2]), o[2]), inv[2]);
            let tn = _mm256_max_ps(_mm256_max_ps(tx0, ty0), _mm256_max_ps(tz0, zero));
            let tf = _mm256_mul_ps(_mm256_min_ps(_mm256_min_ps(tx1, ty1), _mm256_min_ps(tz1, _mm256_set1_ps(tmax))), scale);
            let mask = _mm256_movemask_ps(_mm256_cmp_ps::<_CMP_LE_OQ>(tn, tf)) as u32;
            let mut out = [0f32; WIDTH];
            // SAFETY: `out` holds 8 floats.
            unsafe { _mm256_storeu_ps(out.as_mut_ptr(), tn) };
            (mask, out)
        };
        tree.walk(ray.tmax, any, hit, prefetch_leaf, test)
    }
}

fn empty_boxes() -> [[f32; WIDTH]; 6] {
    let (lo, hi) = ([f32::INFINITY; WIDTH], [f32::NEG_INFINITY; WIDTH]);
    [lo, hi, lo, hi, lo, hi]
}

fn set_child(n: &mut Node8, k: usize, bb: &Aabb, r: u32) {
    for axis in 0..3 {
        n.b[2 * axis][k] = bb.min[axis];
        n.b[2 * axis + 1][k] = bb.max[axis];
    }
    n.child[k] = r;
}

/// Triangles in an 8-wide BVH, tested four at a time.
#[derive(Debug, Default, Clone)]
pub struct Bvh {
    tree: Tree,
    packets: Vec<Tri4>,
    count: usize,
}

/// Most triangles in a leaf (two packets).
const TRIS_PER_LEAF: usize = 8;

impl Bvh {
    pub fn build(tris: Vec<Tri>) -> Bvh {
        let bounds: Vec<Aabb> = tris
            .iter()
            .map(|t| {
                let mut b = Aabb::EMPTY;
                for p in [t.v0, t.v0 + t.e1, t.v0 + t.e2] {
                    b.grow(p.into());
                }
                b
            })
            .collect();
        let mut packets: Vec<Tri4> = Vec::with_capacity(tris.len() / 3 + 1);
        let tree = Tree::build(&bounds, |n| n.div_ceil(4), TRIS_PER_LEAF, |prims| {
            let first = packets.len();
            for chunk in prims.chunks(4) {
                packets.push(Tri4::new(chunk.iter().map(|&i| &tris[i as usize])));
            }
            (first, packets.len() - first)
        });
        Bvh { tree, packets, count: tris.len() }
    }

    /// Use the portable box tests even where AVX2 is available (tests compare both).
    pub fn set_portable(&mut self, portable: bool) {
        self.tree.set_portable(portable);
    }

    /// (8-wide nodes, triangle packets): the layout's size.
    pub fn layout(&self) -> (usize, usize) {
        (self.tree.nodes.len(), self.packets.len())
    }

    /// The number of triangles.
    pub fn len(&self) -> usize {
        self.count
    }

    pub fn is_empty(&self) -> bool {
        self.count == 0
    }

    pub fn bounds(&self) -> Aabb {
        self.tree.bounds()
    }

    /// The closest hit with t in (0, ray.tmax); with `any`, the first found.
    pub fn intersect(&self, ray: &Ray, any: bool) -> Option<TriHit> {
        self.intersect_prefetching(ray, any, |_| {})
    }

    /// `intersect`, calling `on_hit` on each closer hit as it is found, so
    /// that the caller can start loading what it will read of the final hit
    /// while the walk goes on (the last hit found is usually the closest).
    #[inline]
    pub fn intersect_prefetching(&self, ray: &Ray, any: bool, on_hit: impl Fn(&TriHit)) -> Option<TriHit> {
        let r4 = super::tri4::Ray4::new(ray);
        let mut best = None;
        self.tree.traverse_prefetching(
            ray,
            any,
            #[inline(always)]
            |first, count, tmax| {
                let mut hit = false;
                let leaf = &self.packets[first..first + count];
                #[cfg(target_arch = "x86_64")]
                if let ([a, b], true) = (leaf, self.tree.avx2) {
                    // SAFETY: `avx2` is set only where the processor has AVX2.
                    if let Some(h) = unsafe { super::tri4::avx2::intersect_pair(a, b, ray, *tmax) } {
                        on_hit(&h);
                        *tmax = h.t;
                        best = Some(h);
                        return true;
                    }
                    return false;
                }
                for p in leaf {
                    if let Some(h) = p.intersect(&r4, *tmax) {
                        on_hit(&h);
                        *tmax = h.t;
                        best = Some(h);
                        hit = true;
                        if any {
                            break;
                        }
                    }
                }
                hit
            },
            // A leaf's first packet: its geometry spans the lines holding bytes 0, 64 and 143.
            #[inline(always)]
            |first| {
                if let Some(p) = self.packets.get(first) {
                    let b = p as *const Tri4 as *const u8;
                    for off in [0, 64, 143] {
                        // SAFETY: every offset lies inside the packet.
                        super::prefetch(unsafe { &*b.add(off) });
                    }
                }
            },
        );
        best
    }
}

/// Möller–Trumbore on precomputed edges (1997), one triangle: the reference
/// the packet test [`Tri4::intersect`] reproduces lane by lane.
#[inline]
pub fn intersect_tri(tri: &Tri, ray: &Ray, tmax: f32) -> Option<(f32, f32, f32)> {
    let pv = ray.d.cross(tri.e2);
    let det = tri.e1.dot(pv);
    if det == 0.0 || !det.is_finite() {
        return None;
    }
    let inv = 1.0 / det;
    let tv = ray.o - tri.v0;
    let b1 = tv.dot(pv) * inv;
    if !(0.0..=1.0).contains(&b1) {
        return None;
    }
    let qv = tv.cross(tri.e1);
    let b2 = ray.d.dot(qv) * inv;
    if b2 < 0.0 || b1 + b2 > 1.0 {
        return None;
    }
    let t = tri.e2.dot(qv) * inv;
    (t > 0.0 && t < tmax).then_some((t, b1, b2))
}
