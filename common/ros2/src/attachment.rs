//! The attachment rmw_zenoh puts on every sample, and requires: the publisher's
//! sequence number, the source timestamp, and the publisher's GID — serialised as
//! zenoh-ext serialises the tuple `(i64, i64, [u8; 16])`: two little-endian `i64`s,
//! then the GID as a sequence (a one-byte varint length, 16) of 16 bytes. The GID is
//! the XXH3-128 hash of the entity's liveliness token, low 64 bits first.

use crate::Ros2Error;

/// Bytes of an attachment.
pub const LEN: usize = 8 + 8 + 1 + 16;

/// One sample's attachment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Attachment {
    /// The publisher's sequence number (from 1).
    pub sequence: i64,
    /// The source timestamp (ns since the epoch).
    pub source_timestamp: i64,
    /// The publisher's GID.
    pub gid: [u8; 16],
}

impl Attachment {
    /// The bytes on the wire.
    pub fn encode(&self) -> [u8; LEN] {
        let mut out = [0u8; LEN];
        out[..8].copy_from_slice(&self.sequence.to_le_bytes());
        out[8..16].copy_from_slice(&self.source_timestamp.to_le_bytes());
        out[16] = 16;
        out[17..].copy_from_slice(&self.gid);
        out
    }

    /// Reads an attachment; anything but rmw_zenoh's layout is an error.
    pub fn decode(bytes: &[u8]) -> Result<Attachment, Ros2Error> {
        let bad = |why: &str| {
            Err(Ros2Error::Attachment(format!(
                "{why} ({} bytes)",
                bytes.len()
            )))
        };
        if bytes.len() != LEN {
            return bad("not sequence number, timestamp and GID");
        }
        if bytes[16] != 16 {
            return bad("the GID is not 16 bytes");
        }
        let mut word = [0u8; 8];
        word.copy_from_slice(&bytes[..8]);
        let sequence = i64::from_le_bytes(word);
        word.copy_from_slice(&bytes[8..16]);
        let source_timestamp = i64::from_le_bytes(word);
        let mut gid = [0u8; 16];
        gid.copy_from_slice(&bytes[17..]);
        Ok(Attachment {
            sequence,
            source_timestamp,
            gid,
        })
    }
}

/// The GID of the entity whose liveliness token is `token`.
pub fn gid_of(token: &str) -> [u8; 16] {
    let hash = xxhash_rust::xxh3::xxh3_128(token.as_bytes());
    let mut gid = [0u8; 16];
    gid[..8].copy_from_slice(&(hash as u64).to_le_bytes());
    gid[8..].copy_from_slice(&((hash >> 64) as u64).to_le_bytes());
    gid
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_refusals() {
        let a = Attachment {
            sequence: 7,
            source_timestamp: 1_700_000_000_123_456_789,
            gid: gid_of("@ros2_lv/0/ff/0/1/MP/%/%/n/%joy/x/y/::,:,:,:,,"),
        };
        let bytes = a.encode();
        assert_eq!(bytes[0], 7);
        assert_eq!(Attachment::decode(&bytes).unwrap(), a);
        assert!(Attachment::decode(&bytes[..20]).is_err());
        let mut bad = bytes;
        bad[16] = 15;
        assert!(Attachment::decode(&bad).is_err());
    }
}
