//! Growth of the engine's work buffers (the neighbour list's per-pair arrays, the cross
//! terms): sized to what a step needs plus an eighth, not doubled as `Vec` grows by itself,
//! so that at N = 1e6 a list that grows by a few pairs at a rebuild does not leave most of an
//! array's bytes unused.

/// Resizes `v` to `len` elements (new ones `value`, all of them if `v` was cleared). When the
/// capacity is short it becomes `len + len / 8` exactly; it never shrinks.
pub(crate) fn resize_snug<T: Clone>(v: &mut Vec<T>, len: usize, value: T) {
    if v.capacity() < len {
        v.reserve_exact(len + len / 8 - v.len());
    }
    v.resize(len, value);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn growing_leaves_an_eighth_of_headroom_and_shrinking_keeps_the_capacity() {
        let mut v: Vec<u32> = Vec::new();
        resize_snug(&mut v, 1000, 7);
        assert_eq!((v.len(), v.capacity()), (1000, 1125));
        assert!(v.iter().all(|&x| x == 7));
        // Within the headroom: no reallocation.
        v.clear();
        resize_snug(&mut v, 1100, 3);
        assert_eq!((v.len(), v.capacity()), (1100, 1125));
        assert!(v.iter().all(|&x| x == 3));
        // Past it, from a partly filled vector: the new elements get the value, the old stay.
        resize_snug(&mut v, 1200, 9);
        assert_eq!((v.len(), v.capacity()), (1200, 1350));
        assert!(v[..1100].iter().all(|&x| x == 3) && v[1100..].iter().all(|&x| x == 9));
        resize_snug(&mut v, 10, 0);
        assert_eq!((v.len(), v.capacity()), (10, 1350));
    }
}
