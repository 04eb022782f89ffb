//! The byte format of a serialized FMU state:
//! `MAGIC (8) | format version (u32 LE) | GUID length (u32 LE) | GUID | payload length
//! (u64 LE) | payload (postcard) | CRC-32 of everything before (u32 LE)`.
//! The GUID ties a state to the build that wrote it; the CRC catches corrupt bytes
//! before the payload is decoded.

use super::instance::Core;
use super::model::Model;

pub const MAGIC: &[u8; 8] = b"DDFMUST\0";
pub const FORMAT_VERSION: u32 = 1;

pub fn serialize<M: Model>(guid: &str, core: &Core<M>) -> Result<Vec<u8>, String> {
    let payload =
        postcard::to_stdvec(core).map_err(|e| format!("cannot encode the FMU state: {e}"))?;
    let mut out = Vec::with_capacity(payload.len() + guid.len() + 32);
    out.extend_from_slice(MAGIC);
    out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
    out.extend_from_slice(&(guid.len() as u32).to_le_bytes());
    out.extend_from_slice(guid.as_bytes());
    out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    out.extend_from_slice(&payload);
    let crc = crc32fast::hash(&out);
    out.extend_from_slice(&crc.to_le_bytes());
    Ok(out)
}

fn take<'a>(bytes: &mut &'a [u8], n: usize, what: &str) -> Result<&'a [u8], String> {
    if bytes.len() < n {
        return Err(format!("the state bytes end inside the {what}"));
    }
    let (head, rest) = bytes.split_at(n);
    *bytes = rest;
    Ok(head)
}

pub fn deserialize<M: Model>(guid: &str, bytes: &[u8]) -> Result<Core<M>, String> {
    if bytes.len() < MAGIC.len() + 4 + 4 + 8 + 4 {
        return Err(format!(
            "{} bytes are too few for a serialized FMU state",
            bytes.len()
        ));
    }
    let (body, crc) = bytes.split_at(bytes.len() - 4);
    let mut rest = body;
    if take(&mut rest, 8, "magic")? != MAGIC {
        return Err(
            "the bytes are not a serialized state of this project's FMUs (bad magic)".into(),
        );
    }
    let version = u32::from_le_bytes(take(&mut rest, 4, "version")?.try_into().unwrap());
    if version != FORMAT_VERSION {
        return Err(format!(
            "state format version {version} is not the supported version {FORMAT_VERSION}"
        ));
    }
    let guid_len = u32::from_le_bytes(take(&mut rest, 4, "GUID length")?.try_into().unwrap());
    let stored_guid = take(&mut rest, guid_len as usize, "GUID")?;
    if stored_guid != guid.as_bytes() {
        return Err(format!(
            "the state was written by an FMU with GUID '{}', not this one ('{guid}')",
            String::from_utf8_lossy(stored_guid)
        ));
    }
    let payload_len = u64::from_le_bytes(take(&mut rest, 8, "payload length")?.try_into().unwrap());
    if payload_len != rest.len() as u64 {
        return Err(format!(
            "the state declares {payload_len} payload bytes but holds {}",
            rest.len()
        ));
    }
    if crc32fast::hash(body).to_le_bytes() != crc {
        return Err("the state bytes are corrupt (checksum mismatch)".into());
    }
    postcard::from_bytes(rest).map_err(|e| format!("cannot decode the FMU state: {e}"))
}
