//! How much of a user's input a message quotes: enough to find it, never all of it (a
//! 10 MB attribute must not become 10 MB of stderr).

use std::borrow::Cow;

/// The longest value quoted whole, in bytes.
const VALUE: usize = 200;
/// The longest line of a message printed whole, in bytes.
const LINE: usize = 2000;

/// `s`, or its start and a note of how much was left out when it is longer than 200 bytes.
pub fn clip(s: &str) -> Cow<'_, str> {
    if s.len() <= VALUE {
        return Cow::Borrowed(s);
    }
    let head = floor(s, VALUE - 40);
    Cow::Owned(format!("{}… ({} more bytes)", &s[..head], s.len() - head))
}

/// `s` cut to at most about `max` bytes, with a note of how much was left out.
pub fn clip_bytes(s: &str, max: usize) -> String {
    if s.len() <= max {
        return s.to_string();
    }
    let head = floor(s, max);
    format!("{}… ({} more bytes)", &s[..head], s.len() - head)
}

/// A message with each line longer than 2000 bytes cut in its middle: the place an error
/// names comes first and its reason last, so both are kept.
pub fn clip_lines(message: &str) -> Cow<'_, str> {
    if message.lines().all(|l| l.len() <= LINE) {
        return Cow::Borrowed(message);
    }
    let lines: Vec<String> = message
        .lines()
        .map(|l| {
            if l.len() <= LINE {
                return l.to_string();
            }
            let head = floor(l, LINE / 2);
            let tail = ceil(l, l.len() - LINE / 4);
            format!(
                "{} … ({} bytes left out) … {}",
                &l[..head],
                tail - head,
                &l[tail..]
            )
        })
        .collect();
    Cow::Owned(lines.join("\n"))
}

/// The largest char boundary of `s` at or below `i`.
fn floor(s: &str, mut i: usize) -> usize {
    while !s.is_char_boundary(i) {
        i -= 1;
    }
    i
}

/// The smallest char boundary of `s` at or above `i`.
fn ceil(s: &str, mut i: usize) -> usize {
    while !s.is_char_boundary(i) {
        i += 1;
    }
    i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_values_and_lines_are_cut_short_short_ones_kept() {
        assert_eq!(clip("abc"), "abc");
        let long = "é".repeat(5000);
        let c = clip(&long);
        assert!(c.len() < 250 && c.ends_with("more bytes)"), "{c}");
        let msg = format!("f.ssd:3: value \"{}\" is bad", "x".repeat(10_000_000));
        let m = clip_lines(&msg);
        assert!(m.len() < 2100, "{}", m.len());
        assert!(m.starts_with("f.ssd:3: value") && m.ends_with("\" is bad"));
        assert_eq!(clip_lines("short\nlines"), "short\nlines");
    }
}
