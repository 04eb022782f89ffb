//! The `fmuResourceLocation` of `fmi2Instantiate`: a `file:` URI, as importers on Linux
//! and on Windows pass it, to the directory it names.
//!
//! Accepted forms (RFC 8089, and the looser ones Windows importers are known to write):
//!
//! | URI | Unix | Windows |
//! |---|---|---|
//! | `file:///tmp/a%20b/res` | `/tmp/a b/res` | `\tmp\a b\res` (on the current drive) |
//! | `file://localhost/tmp/res` | `/tmp/res` | `\tmp\res` |
//! | `file:/tmp/res` | `/tmp/res` | `\tmp\res` |
//! | `file:///C:/Users/a%20b/res` | error (drive letter) | `C:\Users\a b\res` |
//! | `file:/C:/x`, `file:///C|/x`, `file://C:/x` | error (drive letter) | `C:\x` |
//! | `file://host/share/res` | error (UNC) | `\\host\share\res` |
//!
//! Percent-escapes are decoded everywhere (the host too); the result must be UTF-8 and
//! must not hold a NUL. `?` and `#` are taken literally: an importer that does not escape
//! them means a file name. The scheme is case-insensitive.

use std::path::PathBuf;

/// The directory a resource URI names, in the form of the platform this runs on.
pub fn resource_path(uri: &str) -> Result<PathBuf, String> {
    parse(uri, cfg!(windows)).map(PathBuf::from)
}

/// `resource_path` for either platform, so that the tests of both run everywhere.
fn parse(uri: &str, windows: bool) -> Result<String, String> {
    let bad = |why: &str| format!("fmuResourceLocation '{uri}' {why}");
    let rest = match uri.get(..5) {
        Some(scheme) if scheme.eq_ignore_ascii_case("file:") => &uri[5..],
        _ => return Err(bad("is not a file URI (file:///...)")),
    };
    // (host, path); the path starts with '/' or is empty.
    let (host, path) = match rest.strip_prefix("//") {
        Some(after) => match after.find('/') {
            Some(i) => (&after[..i], &after[i..]),
            None => (after, ""),
        },
        None if rest.starts_with('/') => ("", rest),
        None => return Err(bad("is not absolute (file:///...)")),
    };
    let host = crate::percent::decode(host).map_err(|e| bad(&e))?;
    let path = crate::percent::decode(path).map_err(|e| bad(&e))?;
    // `file://C:/x`, `file://C%3A%5Cx`: a drive letter where the host belongs (malformed
    // forms that importers write, this project's own on Windows among them).
    let (host, path) = if host.get(..2).is_some_and(is_drive)
        && matches!(host.as_bytes().get(2), None | Some(b'/' | b'\\'))
    {
        (String::new(), format!("/{host}{path}"))
    } else {
        (host, path)
    };
    let local = host.is_empty() || host.eq_ignore_ascii_case("localhost");
    if !local {
        if !windows {
            return Err(bad(&format!(
                "names the host '{host}' (a UNC path \\\\{host}\\...), which only Windows can open"
            )));
        }
        if path.len() <= 1 {
            return Err(bad("names a host but no share"));
        }
        return Ok(format!("\\\\{host}{}", path.replace('/', "\\")));
    }
    if path.is_empty() {
        return Err(bad("has no path"));
    }
    let drive = path
        .get(1..3)
        .filter(|d| is_drive(d) && matches!(path.as_bytes().get(3), None | Some(b'/' | b'\\')));
    match (drive, windows) {
        (Some(d), true) => {
            let letter = &d[..1];
            let tail = path[3..].replace('/', "\\");
            Ok(if tail.is_empty() {
                format!("{letter}:\\")
            } else {
                format!("{letter}:{tail}")
            })
        }
        (Some(d), false) => Err(bad(&format!(
            "names the Windows drive {}: , which does not exist on this platform",
            &d[..1]
        ))),
        (None, true) => Ok(path.replace('/', "\\")),
        (None, false) => Ok(path),
    }
}

/// `C:` or `C|` (the old form of a drive letter in URIs).
fn is_drive(s: &str) -> bool {
    let b = s.as_bytes();
    b.len() == 2 && b[0].is_ascii_alphabetic() && (b[1] == b':' || b[1] == b'|')
}

#[cfg(test)]
mod tests {
    use super::parse;

    fn unix(uri: &str) -> Result<String, String> {
        parse(uri, false)
    }
    fn win(uri: &str) -> Result<String, String> {
        parse(uri, true)
    }

    #[test]
    fn unix_forms() {
        assert_eq!(unix("file:///tmp/res").unwrap(), "/tmp/res");
        assert_eq!(unix("file:///tmp/a%20b/res").unwrap(), "/tmp/a b/res");
        assert_eq!(unix("file://localhost/tmp/res").unwrap(), "/tmp/res");
        assert_eq!(unix("file://LOCALHOST/tmp/res").unwrap(), "/tmp/res");
        assert_eq!(unix("file:/tmp/res").unwrap(), "/tmp/res");
        assert_eq!(unix("FILE:///tmp/res/").unwrap(), "/tmp/res/");
        assert_eq!(unix("file:///").unwrap(), "/");
        assert_eq!(unix("file:///t%C3%A9st/%25").unwrap(), "/tést/%");
        assert_eq!(unix("file:///a#b?c").unwrap(), "/a#b?c");
        // A backslash is an ordinary file-name character on Unix.
        assert_eq!(unix("file:///a%5Cb").unwrap(), "/a\\b");
    }

    #[test]
    fn windows_forms() {
        assert_eq!(
            win("file:///C:/Users/a%20b/res").unwrap(),
            "C:\\Users\\a b\\res"
        );
        assert_eq!(win("file:/C:/x").unwrap(), "C:\\x");
        assert_eq!(win("file:///c|/x/y").unwrap(), "c:\\x\\y");
        assert_eq!(win("file://C:/x").unwrap(), "C:\\x");
        assert_eq!(win("file://localhost/D:/r").unwrap(), "D:\\r");
        assert_eq!(win("file:///C:").unwrap(), "C:\\");
        assert_eq!(win("file:///C:/").unwrap(), "C:\\");
        assert_eq!(win("file:///C:\\x\\y").unwrap(), "C:\\x\\y");
        assert_eq!(win("file:///C%3A/x").unwrap(), "C:\\x");
        assert_eq!(
            win("file://C%3A%5Cusers%5Ca%20b%5Cres").unwrap(),
            "C:\\users\\a b\\res"
        );
        assert_eq!(
            win("file://host/share/a%20b/res").unwrap(),
            "\\\\host\\share\\a b\\res"
        );
        // Without a drive: the root of the current drive (Wine maps Z: to the Unix root).
        assert_eq!(win("file:///tmp/res").unwrap(), "\\tmp\\res");
        // `/Cx:` is a directory name, not a drive.
        assert_eq!(win("file:///Cx:/y").unwrap(), "\\Cx:\\y");
    }

    #[test]
    fn drive_letters_and_hosts_are_errors_on_unix() {
        let e = unix("file:///C:/Users/res").unwrap_err();
        assert!(e.contains("Windows drive C:"), "{e}");
        let e = unix("file:/C:/x").unwrap_err();
        assert!(e.contains("Windows drive C:"), "{e}");
        let e = unix("file://C:/x").unwrap_err();
        assert!(e.contains("Windows drive C:"), "{e}");
        let e = unix("file://host/share/res").unwrap_err();
        assert!(
            e.contains("host 'host'") && e.contains("only Windows"),
            "{e}"
        );
        // Not a drive: a directory whose name has a colon.
        assert_eq!(unix("file:///C:x/y").unwrap(), "/C:x/y");
    }

    #[test]
    fn bad_inputs() {
        for (uri, what) in [
            ("", "not a file URI"),
            ("/tmp/res", "not a file URI"),
            ("http://host/x", "not a file URI"),
            ("fil", "not a file URI"),
            ("file:tmp/res", "not absolute"),
            ("file://", "no path"),
            ("file://localhost", "no path"),
            ("file:///tmp/%2", "bad %-escape"),
            ("file:///tmp/%zz", "bad %-escape"),
            ("file:///tmp/%+1", "bad %-escape"),
            ("file:///tmp/%00x", "NUL"),
            ("file:///tmp/%FF", "not UTF-8"),
            ("file://h%zz/s", "bad %-escape"),
        ] {
            for windows in [false, true] {
                let e = parse(uri, windows).unwrap_err();
                assert!(e.contains(what), "{uri} (windows: {windows}): {e}");
                assert!(e.contains(&format!("'{uri}'")), "{e}");
            }
        }
        assert!(win("file://host").unwrap_err().contains("no share"));
        assert!(win("file://host/").unwrap_err().contains("no share"));
    }

    #[test]
    fn resource_path_is_the_platform_form() {
        let p = super::resource_path("file:///tmp/a%20b").unwrap();
        if cfg!(windows) {
            assert_eq!(p, std::path::PathBuf::from("\\tmp\\a b"));
        } else {
            assert_eq!(p, std::path::PathBuf::from("/tmp/a b"));
        }
    }
}
