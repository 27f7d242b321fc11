// The blow-up test of the step (kick_drift, observe_particle) and of the probe.

// Whether x is finite, read from the exponent bits of its f32 rounding: all ones for NaN,
// for infinities and for reals beyond f32's range, which count as a blow-up too. Not a float
// comparison: a driver that assumes no NaN or infinity (naga asks for no NaN-preserving mode)
// may fold `abs(x) <= REAL_MAX` or `x != x` away, but not integer tests of bits.
fn real_is_finite(x: real) -> bool {
    return (bitcast<u32>(f32(x)) & F32_EXPONENT_BITS) != F32_EXPONENT_BITS;
}
fn is_finite3(v: vec3<real>) -> bool {
    return real_is_finite(v.x) && real_is_finite(v.y) && real_is_finite(v.z);
}
