//! What "bit for bit" promises across machines. The simulation's arithmetic (+, −, ×, ÷,
//! `sqrt`, `mul_add`, comparisons) is IEEE 754 and the same everywhere; its transcendental
//! functions (`sin`, `cos`, `sin_cos`, `tan`, `atan`, `atan2`, `hypot`, `ln`, `exp`, `powf`,
//! and the map importers' `sinh`, `cosh`, `asinh`, `atanh`) are the platform maths library's,
//! which may differ in the last bit between libraries (glibc, musl, macOS). So digests are
//! bit-exact for one target and maths library: the golden digests (`tests/golden/`) are made
//! on x86_64 Linux with glibc. This test pins that library: it hashes each function's results
//! on a fixed set of inputs and compares them with the values recorded with the goldens. On
//! another library it reports which functions differ, which is then why the goldens do
//! (docs/DESIGN.md, "Determinism").

/// FNV-1a over the bits of `f` at 4096 fixed inputs in `[lo, hi)`.
fn fingerprint(lo: f64, hi: f64, f: impl Fn(f64) -> f64) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    let mut z: u64 = 0x243f_6a88_85a3_08d3;
    for _ in 0..4096 {
        // splitmix64: inputs spread over the range, the same on every machine
        z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut x = z;
        x = (x ^ (x >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        x = (x ^ (x >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        x ^= x >> 31;
        let u = (x >> 11) as f64 / (1u64 << 53) as f64;
        for b in f(lo + (hi - lo) * u).to_bits().to_le_bytes() {
            h = (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    h
}

fn fingerprints() -> Vec<(&'static str, u64)> {
    use std::f64::consts::PI;
    vec![
        ("sin", fingerprint(-2.0 * PI, 2.0 * PI, f64::sin)),
        ("cos", fingerprint(-2.0 * PI, 2.0 * PI, f64::cos)),
        (
            "sin_cos",
            fingerprint(-2.0 * PI, 2.0 * PI, |x| {
                let (s, c) = x.sin_cos();
                s + 3.0 * c
            }),
        ),
        ("tan", fingerprint(-1.2, 1.2, f64::tan)),
        ("atan", fingerprint(-50.0, 50.0, f64::atan)),
        (
            "atan2",
            fingerprint(-50.0, 50.0, |x| x.atan2(x * 0.37 - 3.0)),
        ),
        (
            "hypot",
            fingerprint(-200.0, 200.0, |x| x.hypot(17.0 - x * 0.5)),
        ),
        ("ln", fingerprint(1e-9, 1.0, f64::ln)),
        ("exp", fingerprint(-20.0, 20.0, f64::exp)),
        ("powf", fingerprint(0.0, 3.0, |x| x.powf(4.0))),
        ("sinh", fingerprint(-3.0, 3.0, f64::sinh)),
        ("cosh", fingerprint(-3.0, 3.0, f64::cosh)),
        ("asinh", fingerprint(-3.0, 3.0, f64::asinh)),
        ("atanh", fingerprint(-0.99, 0.99, f64::atanh)),
    ]
}

/// Recorded on x86_64 Linux, glibc, with the golden digests.
const GLIBC_X86_64: &[(&str, u64)] = &[
    ("sin", 0x875c76e15dd8078d),
    ("cos", 0xa4493ceaca79db0a),
    ("sin_cos", 0xd371d1285f7fc2ca),
    ("tan", 0xb585812f0dd42384),
    ("atan", 0xcec682903c8df39c),
    ("atan2", 0xf3983f27f7333136),
    ("hypot", 0x4321c2c8915733fc),
    ("ln", 0x6325292c3fd58f73),
    ("exp", 0x6be73ae0ecfc52df),
    ("powf", 0xe66a44d2a994512c),
    ("sinh", 0x2af5d1f0986759e6),
    ("cosh", 0xfc44be634f4c7d6e),
    ("asinh", 0xed49235804b9ced8),
    ("atanh", 0xb34d511294c4e242),
];

#[test]
#[cfg_attr(
    not(all(target_arch = "x86_64", target_os = "linux", target_env = "gnu")),
    ignore = "the golden digests promise bit-exactness on x86_64 Linux with glibc only"
)]
#[allow(clippy::print_stdout)] // RULESIM_BLESS prints the new table
fn the_maths_library_is_the_one_the_golden_digests_were_made_with() {
    let got = fingerprints();
    if std::env::var_os("RULESIM_BLESS").is_some() {
        for (name, h) in &got {
            println!("(\"{name}\", {h:#018x}),");
        }
        return;
    }
    let differ: Vec<&str> = got
        .iter()
        .zip(GLIBC_X86_64)
        .filter(|(g, w)| g != w)
        .map(|(g, _)| g.0)
        .collect();
    assert_eq!(got.len(), GLIBC_X86_64.len());
    assert!(
        differ.is_empty(),
        "this maths library differs from the goldens' in {differ:?}: digests will not match \
         tests/golden/ bit for bit (docs/DESIGN.md, \"Determinism\")"
    );
}

#[test]
fn the_fingerprint_sees_a_one_ulp_difference() {
    let a = fingerprint(0.0, 1.0, f64::sin);
    let b = fingerprint(0.0, 1.0, |x| {
        let s = x.sin();
        if x > 0.5 {
            f64::from_bits(s.to_bits() + 1)
        } else {
            s
        }
    });
    assert_ne!(a, b);
    assert_eq!(a, fingerprint(0.0, 1.0, f64::sin));
}
