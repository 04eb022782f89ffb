//! Percent-decoding (RFC 3986) of the URIs and paths the FMUs and the master are given:
//! the one decoder of the project, strict, so a malformed escape is an error that the
//! caller reports with its context rather than a name silently taken as written.

/// The text of `s` with its `%XX` escapes decoded; a bad escape, a NUL or bytes that are
/// not UTF-8 are refused with what was wrong.
pub fn decode(s: &str) -> Result<String, String> {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%' {
            let hex = bytes
                .get(i + 1..i + 3)
                .and_then(|h| std::str::from_utf8(h).ok())
                .filter(|h| h.bytes().all(|c| c.is_ascii_hexdigit()))
                .and_then(|h| u8::from_str_radix(h, 16).ok())
                .ok_or_else(|| format!("has a bad %-escape at byte {i}"))?;
            out.push(hex);
            i += 3;
        } else {
            out.push(bytes[i]);
            i += 1;
        }
    }
    if out.contains(&0) {
        return Err("holds a NUL (%00)".into());
    }
    String::from_utf8(out).map_err(|_| "is not UTF-8 after decoding its %-escapes".into())
}
