//! The file format: a header line with the format tag, version, CRC-32 and length of the body, then
//! the body (see the [module docs](super)).

use crate::error::CheckpointError;
use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Format tag of checkpoints.
pub const CHECKPOINT_FORMAT: &str = "rat-ppo-checkpoint";
/// Format tag of policy files.
pub const POLICY_FORMAT: &str = "rat-ppo-policy";
/// The format version this build writes and reads.
pub const FORMAT_VERSION: u32 = 1;

const CRC_TABLE: [u32; 256] = {
    let mut table = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u32;
        let mut k = 0;
        while k < 8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
            k += 1;
        }
        table[i] = c;
        i += 1;
    }
    table
};

/// CRC-32 (IEEE 802.3, reflected polynomial `0xEDB88320`) of `bytes`.
pub(crate) fn crc32(bytes: &[u8]) -> u32 {
    let mut c = 0xFFFF_FFFFu32;
    for &b in bytes {
        c = CRC_TABLE[((c ^ u32::from(b)) & 0xFF) as usize] ^ (c >> 8);
    }
    c ^ 0xFFFF_FFFF
}

pub(super) fn encode<T: Serialize>(format: &str, body: &T, pretty: bool) -> Vec<u8> {
    let body = if pretty {
        serde_json::to_vec_pretty(body)
    } else {
        serde_json::to_vec(body)
    }
    .expect("checkpoint types serialise to JSON (finite floats are checked before)");
    let header = format!(
        "{{\"format\":\"{format}\",\"version\":{FORMAT_VERSION},\"crc32\":\"{:08x}\",\"body_bytes\":{},\"body\":\n",
        crc32(&body),
        body.len()
    );
    let mut out = Vec::with_capacity(header.len() + body.len() + 3);
    out.extend_from_slice(header.as_bytes());
    out.extend_from_slice(&body);
    out.extend_from_slice(b"\n}\n");
    out
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct Header {
    format: String,
    version: u32,
    crc32: String,
    body_bytes: u64,
    #[allow(dead_code)]
    body: Option<()>,
}

pub(super) fn decode<T: DeserializeOwned>(
    path: &Path,
    bytes: &[u8],
    format: &'static str,
) -> Result<T, CheckpointError> {
    let malformed = |reason: String| CheckpointError::Malformed {
        path: path.to_path_buf(),
        expected: format,
        reason,
    };
    if bytes.is_empty() {
        return Err(CheckpointError::Empty {
            path: path.to_path_buf(),
            expected: format,
        });
    }
    let Some(nl) = bytes.iter().position(|&b| b == b'\n') else {
        if bytes.starts_with(b"{\"format\"") {
            return Err(malformed(format!(
                "the header line is cut off after {} bytes (a write that was interrupted)",
                bytes.len()
            )));
        }
        return Err(malformed("no header line".into()));
    };
    let header_text = std::str::from_utf8(&bytes[..nl])
        .map_err(|_| malformed("the header is not UTF-8".into()))?;
    if !header_text.ends_with("\"body\":") {
        return Err(malformed(
            "the header line does not end with `\"body\":`".into(),
        ));
    }
    let header: Header = serde_json::from_str(&format!("{header_text}null}}"))
        .map_err(|e| malformed(format!("header: {e}")))?;
    if header.format != format {
        return Err(CheckpointError::WrongFormat {
            path: path.to_path_buf(),
            expected: format,
            found: header.format,
        });
    }
    if header.version != FORMAT_VERSION {
        return Err(CheckpointError::UnsupportedVersion {
            path: path.to_path_buf(),
            found: header.version,
            supported: FORMAT_VERSION,
        });
    }
    let rest = &bytes[nl + 1..];
    let body = rest.strip_suffix(b"\n}\n").unwrap_or(rest);
    let found = body.len() as u64;
    if found < header.body_bytes {
        return Err(CheckpointError::Truncated {
            path: path.to_path_buf(),
            expected: header.body_bytes,
            found,
        });
    }
    if found > header.body_bytes || body.len() == rest.len() {
        return Err(malformed(format!(
            "{} bytes after the header, expected the {}-byte body and a closing `}}`",
            rest.len(),
            header.body_bytes
        )));
    }
    let computed = crc32(body);
    if u32::from_str_radix(&header.crc32, 16).ok() != Some(computed) {
        return Err(CheckpointError::ChecksumMismatch {
            path: path.to_path_buf(),
            stored: header.crc32,
            computed,
        });
    }
    serde_json::from_slice(body).map_err(|e| CheckpointError::Inconsistent {
        path: path.to_path_buf(),
        field: "body".into(),
        reason: e.to_string(),
    })
}

pub(super) fn read(path: &Path) -> Result<Vec<u8>, CheckpointError> {
    let limit = crate::limits::MAX_CHECKPOINT_FILE_BYTES;
    if let Some(bytes) = rat_core::limits::file_size_over(path, limit) {
        return Err(CheckpointError::TooLarge {
            path: path.to_path_buf(),
            bytes,
            limit,
        });
    }
    std::fs::read(path).map_err(|source| CheckpointError::Io {
        path: path.to_path_buf(),
        source,
    })
}

#[cfg(test)]
mod tests {
    use super::super::atomic_write;
    use super::*;
    use serde::Serialize;
    use std::path::Path;
    use tempfile::tempdir;

    #[derive(Debug, PartialEq, Serialize, Deserialize)]
    struct Demo {
        x: Vec<f64>,
        name: String,
    }

    fn demo() -> Demo {
        Demo {
            x: vec![
                0.1,
                1.0 / 3.0,
                -2.5e-300,
                123_456_789.123_456_79,
                f64::MIN_POSITIVE,
            ],
            name: "demo".into(),
        }
    }

    #[test]
    fn crc32_check_value() {
        assert_eq!(crc32(b"123456789"), 0xCBF4_3926);
        assert_eq!(crc32(b""), 0);
    }

    #[test]
    fn round_trip_is_bit_exact_and_valid_json() {
        let dir = tempdir().unwrap();
        let p = dir.path().join("d.json");
        atomic_write(&p, &encode("demo", &demo(), false)).unwrap();
        let back: Demo = decode(&p, &std::fs::read(&p).unwrap(), "demo").unwrap();
        assert_eq!(back, demo());
        for (a, b) in back.x.iter().zip(&demo().x) {
            assert_eq!(a.to_bits(), b.to_bits());
        }
        let v: serde_json::Value = serde_json::from_slice(&std::fs::read(&p).unwrap()).unwrap();
        assert_eq!(v["format"], "demo");
        assert_eq!(v["body"]["name"], "demo");
        // No temporary file is left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn truncation_and_every_flipped_body_byte_are_typed_errors() {
        let dir = tempdir().unwrap();
        let p = dir.path().join("d.json");
        let bytes = encode("demo", &demo(), true);
        for cut in [0, 5, bytes.len() / 3, bytes.len() - 10, bytes.len() - 1] {
            let r = decode::<Demo>(&p, &bytes[..cut], "demo");
            assert!(
                matches!(
                    r,
                    Err(CheckpointError::Truncated { .. })
                        | Err(CheckpointError::Malformed { .. })
                        | Err(CheckpointError::Empty { .. })
                ),
                "cut {cut}: {r:?}"
            );
        }
        assert!(matches!(
            decode::<Demo>(&p, &bytes[..bytes.len() - 20], "demo"),
            Err(CheckpointError::Truncated { .. })
        ));
        let nl = bytes.iter().position(|&b| b == b'\n').unwrap();
        for i in nl + 1..bytes.len() - 3 {
            let mut b = bytes.clone();
            b[i] ^= 0x04;
            let r = decode::<Demo>(&p, &b, "demo");
            assert!(
                matches!(r, Err(CheckpointError::ChecksumMismatch { .. })),
                "byte {i}: {r:?}"
            );
        }
        // Damaged headers.
        for i in 0..nl {
            let mut b = bytes.clone();
            b[i] ^= 0x01;
            assert!(decode::<Demo>(&p, &b, "demo").is_err(), "header byte {i}");
        }
    }

    #[test]
    fn wrong_format_version_and_garbage() {
        let p = Path::new("x.json");
        let bytes = encode("other", &demo(), false);
        assert!(
            matches!(decode::<Demo>(p, &bytes, "demo"), Err(CheckpointError::WrongFormat { found, .. }) if found == "other")
        );
        let v2 = String::from_utf8(encode("demo", &demo(), false))
            .unwrap()
            .replacen("\"version\":1", "\"version\":2", 1);
        assert!(matches!(
            decode::<Demo>(p, v2.as_bytes(), "demo"),
            Err(CheckpointError::UnsupportedVersion { found: 2, .. })
        ));
        assert!(matches!(
            decode::<Demo>(p, b"hello\nworld", "demo"),
            Err(CheckpointError::Malformed { .. })
        ));
        assert!(matches!(
            decode::<Demo>(p, &[0xff, 0xfe, b'\n'], "demo"),
            Err(CheckpointError::Malformed { .. })
        ));
        // Right checksum, wrong content type.
        let wrong = encode("demo", &vec![1, 2, 3], false);
        assert!(matches!(
            decode::<Demo>(p, &wrong, "demo"),
            Err(CheckpointError::Inconsistent { .. })
        ));
    }
}
