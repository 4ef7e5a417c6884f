//! Output arrays for large batches, from a small cache of freed buffers.
//!
//! numpy gets a large array's memory from `mmap` and hands it back on free,
//! so each large call faulted in (and the kernel zeroed) fresh pages: at 2^24
//! pairs that cost more than the BSDF itself. Arrays of at least
//! [`POOL_MIN_BYTES`] instead view a 64-byte-aligned buffer owned by a
//! [`PooledBuffer`] (the array's `base`); when numpy frees the array, the
//! buffer goes back to the cache (at most [`POOL_MAX_BUFFERS`] buffers and
//! [`POOL_MAX_BYTES`] in all) for the next call to reuse, already mapped. Mitsuba
//! (Dr.Jit) keeps freed memory the same way. `free_cached_memory()` empties it.

use numpy::ndarray::{ArrayView1, ArrayView2, ShapeBuilder};
use numpy::{Element, PyArray1, PyArray2};
use pyo3::prelude::*;
use std::alloc::{alloc, dealloc, Layout};
use std::sync::Mutex;

pub const POOL_MIN_BYTES: usize = 1 << 20;
pub const POOL_MAX_BUFFERS: usize = 12;
pub const POOL_MAX_BYTES: usize = 1 << 30;
const ALIGN: usize = 64;

/// One aligned allocation.
struct Block {
    ptr: *mut u8,
    bytes: usize,
}

// SAFETY: a Block is plain memory owned by whoever holds it.
unsafe impl Send for Block {}

impl Block {
    fn new(bytes: usize) -> Option<Block> {
        let layout = Layout::from_size_align(bytes, ALIGN).ok()?;
        // SAFETY: bytes > 0 (callers ask for at least POOL_MIN_BYTES).
        let ptr = unsafe { alloc(layout) };
        (!ptr.is_null()).then_some(Block { ptr, bytes })
    }
}

impl Drop for Block {
    fn drop(&mut self) {
        // SAFETY: allocated in `new` with this layout.
        unsafe { dealloc(self.ptr, Layout::from_size_align_unchecked(self.bytes, ALIGN)) }
    }
}

static CACHE: Mutex<Vec<Block>> = Mutex::new(Vec::new());

/// A buffer that fits `bytes` (from the cache when one is at most twice as large).
fn take(bytes: usize) -> Option<Block> {
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    let best = cache.iter().enumerate().filter(|(_, b)| b.bytes >= bytes && b.bytes <= 2 * bytes).min_by_key(|(_, b)| b.bytes).map(|(i, _)| i);
    match best {
        Some(i) => Some(cache.swap_remove(i)),
        None => {
            drop(cache);
            Block::new(bytes)
        }
    }
}

fn give_back(b: Block) {
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    cache.push(b);
    // Keep the most recent; drop the oldest beyond the limits.
    while cache.len() > POOL_MAX_BUFFERS || cache.iter().map(|b| b.bytes).sum::<usize>() > POOL_MAX_BYTES {
        cache.remove(0);
    }
}

/// Owner of a pooled buffer: the `base` of the numpy array that views it.
#[pyclass(module = "gonio._core", frozen)]
pub struct PooledBuffer {
    block: Mutex<Option<Block>>,
}

impl Drop for PooledBuffer {
    fn drop(&mut self) {
        if let Some(b) = self.block.get_mut().unwrap_or_else(|e| e.into_inner()).take() {
            give_back(b);
        }
    }
}

/// A new uninitialized (n, 3) f32 array, in C order (rows) or Fortran order
/// (`fortran`: three columns); the caller writes every element.
///
/// # Safety
/// The caller must write every element before Python reads the array.
pub unsafe fn rows3<'py>(py: Python<'py>, n: usize, fortran: bool) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let bytes = n * 3 * 4;
    if bytes < POOL_MIN_BYTES {
        return Ok(PyArray2::<f32>::new(py, [n, 3], fortran));
    }
    let Some(block) = take(bytes) else { return Ok(PyArray2::<f32>::new(py, [n, 3], fortran)) };
    let ptr = block.ptr as *const f32;
    let owner = Bound::new(py, PooledBuffer { block: Mutex::new(Some(block)) })?;
    // SAFETY: the block holds n·3 f32 (aligned) and lives as long as `owner`,
    // which becomes the array's base; it is not reallocated.
    let view = ArrayView2::from_shape_ptr((n, 3).set_f(fortran), ptr);
    Ok(PyArray2::borrow_from_array(&view, owner.into_any()))
}

/// A new uninitialized (n,) array of `T`; the caller writes every element.
///
/// # Safety
/// As [`rows3`].
pub unsafe fn column<'py, T: Element>(py: Python<'py>, n: usize) -> PyResult<Bound<'py, PyArray1<T>>> {
    let bytes = n * std::mem::size_of::<T>();
    if bytes < POOL_MIN_BYTES {
        return Ok(PyArray1::<T>::new(py, [n], false));
    }
    let Some(block) = take(bytes) else { return Ok(PyArray1::<T>::new(py, [n], false)) };
    let ptr = block.ptr as *const T;
    let owner = Bound::new(py, PooledBuffer { block: Mutex::new(Some(block)) })?;
    // SAFETY: as in `rows3`.
    let view = ArrayView1::from_shape_ptr(n, ptr);
    Ok(PyArray1::borrow_from_array(&view, owner.into_any()))
}

/// Release the cached output buffers (the memory of freed large results).
#[pyfunction]
pub fn free_cached_memory() -> usize {
    let mut cache = CACHE.lock().unwrap_or_else(|e| e.into_inner());
    let bytes = cache.iter().map(|b| b.bytes).sum();
    cache.clear();
    bytes
}

/// Bytes held by the cache now (for tests and reports).
#[pyfunction]
pub fn _cached_bytes() -> usize {
    CACHE.lock().unwrap_or_else(|e| e.into_inner()).iter().map(|b| b.bytes).sum()
}
