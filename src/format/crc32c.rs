//! CRC-32C (Castagnoli, reflected polynomial 0x82F63B78), the checksum of
//! every `.ivga` header, table of contents and chunk.
//!
//! Input: a byte slice; output: the 32-bit CRC with the usual initial value
//! and final XOR of `0xFFFF_FFFF` (the CRC used by iSCSI, ext4, SCTP; check
//! value `0xE306_9283` for the ASCII string `123456789`). No allocation;
//! single-threaded, any thread.
//!
//! The work is the `crc32c` crate's: the SSE4.2 (x86-64) or ARMv8 CRC
//! instruction where the CPU has it, detected at run time, and a table
//! method otherwise. It replaced a portable slice-by-8 implementation in
//! issue 23, being about ten times faster on the buffers a reader checks;
//! `benches/crc.rs` keeps that implementation as the baseline, and the
//! figures are in `docs/bench/runs/2026-12-24-crc/`. This module stays the
//! one place that names the checksum, with the spec's check values.

/// CRC-32C of `bytes`.
pub fn crc32c(bytes: &[u8]) -> u32 {
    ::crc32c::crc32c(bytes)
}

#[cfg(test)]
mod tests {
    use super::crc32c;

    /// Check values from RFC 3720 (iSCSI), appendix B.4, and the common
    /// "123456789" check value of the CRC catalogue.
    #[test]
    fn matches_published_check_values() {
        assert_eq!(crc32c(b"123456789"), 0xE306_9283);
        assert_eq!(crc32c(&[0u8; 32]), 0x8A91_36AA);
        assert_eq!(crc32c(&[0xFFu8; 32]), 0x62A8_AB43);
        let inc: Vec<u8> = (0u8..32).collect();
        assert_eq!(crc32c(&inc), 0x46DD_794E);
        assert_eq!(crc32c(b""), 0);
    }

    /// The CRC by its definition, one bit at a time: shift the register
    /// right, XOR the reflected polynomial when a one falls out.
    fn bitwise(bytes: &[u8]) -> u32 {
        let mut crc = !0u32;
        for &b in bytes {
            crc ^= u32::from(b);
            for _ in 0..8 {
                crc = if crc & 1 != 0 {
                    (crc >> 1) ^ 0x82F6_3B78
                } else {
                    crc >> 1
                };
            }
        }
        !crc
    }

    /// The hardware path agrees with the definition on random data of
    /// every length up to 300 bytes (the instruction's 8-byte steps, their
    /// remainders) at every start offset modulo 8 (alignment), and on one
    /// buffer of 1 MiB + 3 (its long-buffer path).
    #[test]
    fn agrees_with_the_bitwise_definition_on_random_data() {
        let mut rng = crate::synth::SplitMix64::new(23);
        let data: Vec<u8> = (0..(1 << 20) + 16).map(|_| rng.next_u64() as u8).collect();
        for start in 0..8 {
            for len in 0..300 {
                let b = &data[start..start + len];
                assert_eq!(crc32c(b), bitwise(b), "offset {start}, {len} bytes");
            }
        }
        let long = &data[5..5 + (1 << 20) + 3];
        assert_eq!(crc32c(long), bitwise(long));
    }
}
