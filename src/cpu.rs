//! What this CPU can run: the one place where every kernel compiled for
//! more than the x86_64 baseline (the triangle tree, the clustering span
//! fill, the bake's locator and router) asks whether its instructions
//! exist.
//!
//! Input: the CPU, through `is_x86_feature_detected!` and CPUID, asked
//! once per process on first use. Output: booleans. Memory: one
//! `Features` in a static; any thread. On other architectures every
//! answer is false and the portable kernels run.
//!
//! Why one place: a kernel compiled with `#[target_feature]` may only run
//! where its features are present, so every dispatch reads its answer
//! from here and a reader finds in one file what each kernel requires.

use std::sync::OnceLock;

/// The features that some kernel of the crate is compiled for.
#[derive(Debug, Clone, Copy, Default)]
struct Features {
    avx2: bool,
    fma: bool,
    bmi2: bool,
    avx512f: bool,
    avx512vl: bool,
    /// BMI2's `pdep` runs in hardware (see [`fast_pdep`]).
    pdep_in_hardware: bool,
}

fn features() -> &'static Features {
    static FEATURES: OnceLock<Features> = OnceLock::new();
    FEATURES.get_or_init(detect)
}

#[cfg(target_arch = "x86_64")]
fn detect() -> Features {
    Features {
        avx2: is_x86_feature_detected!("avx2"),
        fma: is_x86_feature_detected!("fma"),
        bmi2: is_x86_feature_detected!("bmi2"),
        avx512f: is_x86_feature_detected!("avx512f"),
        avx512vl: is_x86_feature_detected!("avx512vl"),
        pdep_in_hardware: !microcoded_pdep(vendor_family()),
    }
}

#[cfg(not(target_arch = "x86_64"))]
fn detect() -> Features {
    Features::default()
}

/// AVX2, for the eight-lane kernels that use no fused multiply-add.
pub fn avx2() -> bool {
    features().avx2
}

/// AVX2 and FMA, the pair every eight-lane kernel compiled with
/// `target_feature(enable = "avx2,fma")` needs.
pub fn avx2_fma() -> bool {
    let f = features();
    f.avx2 && f.fma
}

/// BMI2 (`pdep`, `pext`).
pub fn bmi2() -> bool {
    features().bmi2
}

/// AVX-512F.
pub fn avx512f() -> bool {
    features().avx512f
}

/// AVX2, AVX-512F and AVX-512VL, for the kernels that mix 256-bit
/// AVX-512 forms with AVX2 ones.
pub fn avx512_vl() -> bool {
    let f = features();
    f.avx2 && f.avx512f && f.avx512vl
}

/// Whether `pdep` is worth taking: the CPU has BMI2 and runs it in
/// hardware. AMD's cores before Zen 3 (families below 19h, Hygon's 18h
/// among them) run it in microcode, a few cycles a set bit of the mask:
/// on a Zen 1 EPYC, the bake's Morton keys' `pdep`s took 16.5% of pass
/// 2's samples, where the portable shifts take some 30 instructions a key.
pub fn fast_pdep() -> bool {
    let f = features();
    f.bmi2 && f.pdep_in_hardware
}

/// Whether a CPU of this vendor and (display) family runs `pdep` in
/// microcode.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn microcoded_pdep((vendor, family): ([u8; 12], u32)) -> bool {
    (&vendor == b"AuthenticAMD" || &vendor == b"HygonGenuine") && family < 0x19
}

/// The CPU's vendor string and display family (base family, plus the
/// extended family where the base one is 0Fh); zeros off x86-64.
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
fn vendor_family() -> ([u8; 12], u32) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::__cpuid;
        // Every x86-64 CPU has CPUID and its leaves 0 and 1.
        let (leaf0, leaf1) = (__cpuid(0), __cpuid(1));
        let mut vendor = [0u8; 12];
        for (k, r) in [leaf0.ebx, leaf0.edx, leaf0.ecx].into_iter().enumerate() {
            vendor[4 * k..4 * k + 4].copy_from_slice(&r.to_le_bytes());
        }
        let base = (leaf1.eax >> 8) & 0xf;
        let extended = (leaf1.eax >> 20) & 0xff;
        let family = if base == 0xf { base + extended } else { base };
        (vendor, family)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        ([0; 12], 0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pdep_is_microcoded_on_amd_before_zen_3() {
        let amd = *b"AuthenticAMD";
        // Excavator (15h), Zen 1 and 2 (17h), Hygon Dhyana (18h).
        for (vendor, family) in [(amd, 0x15), (amd, 0x17), (*b"HygonGenuine", 0x18)] {
            assert!(microcoded_pdep((vendor, family)), "{family:x}");
        }
        // Zen 3 and 4 (19h), Zen 5 (1Ah), Intel's (6).
        for (vendor, family) in [(amd, 0x19), (amd, 0x1a), (*b"GenuineIntel", 6)] {
            assert!(!microcoded_pdep((vendor, family)), "{family:x}");
        }
        // This machine's CPUID reads as some vendor and family.
        let (vendor, family) = vendor_family();
        if cfg!(target_arch = "x86_64") {
            assert!(vendor.iter().all(u8::is_ascii_graphic), "{vendor:?}");
            assert!(family >= 6, "{family}");
        }
    }
}
