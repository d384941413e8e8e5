//! What the subcommands that talk to PostgreSQL share: connecting (errors
//! carry their cause: "connection refused", "password authentication
//! failed", ...), error text with the server's detail and hint, messages
//! that never print raw bytes of a binary file, and plurals.

use std::error::Error as _;

/// Connects to `url` (`postgres://…` or `host=… dbname=…`), without TLS.
pub fn connect(url: &str) -> Result<postgres::Client, String> {
    postgres::Client::connect(url, postgres::NoTls).map_err(|e| error(&format!("connecting to {}", describe(url)), &e))
}

/// Where a connection string points, for messages (without any password).
pub fn describe(url: &str) -> String {
    match url.parse::<postgres::Config>() {
        Ok(c) => {
            let host = c
                .get_hosts()
                .first()
                .map(|h| match h {
                    postgres::config::Host::Tcp(s) => s.clone(),
                    #[cfg(unix)]
                    postgres::config::Host::Unix(p) => p.display().to_string(),
                })
                .unwrap_or_else(|| "localhost".into());
            let port = c.get_ports().first().copied().unwrap_or(5432);
            let db = c.get_dbname().or(c.get_user()).unwrap_or("");
            format!("{host}:{port}/{db}")
        }
        Err(_) => "the database".into(),
    }
}

/// The text of a database error: `what: message (detail) hint`, or for a
/// client-side error the whole chain of causes.
pub fn error(what: &str, e: &postgres::Error) -> String {
    if let Some(d) = e.as_db_error() {
        let mut s = format!("{what}: {}", d.message());
        if let Some(detail) = d.detail() {
            s.push_str(&format!(" ({detail})"));
        }
        if let Some(hint) = d.hint() {
            s.push_str(&format!("; hint: {hint}"));
        }
        return s;
    }
    let mut s = format!("{what}: {e}");
    let mut cause = e.source();
    while let Some(c) = cause {
        let text = c.to_string();
        if !s.ends_with(&text) {
            s.push_str(": ");
            s.push_str(&text);
        }
        cause = c.source();
    }
    s
}

/// `message` with no raw bytes: control characters and bytes that were not
/// UTF-8 (U+FFFD after a lossy decode) are shown as `\xNN` / `\u{…}`
/// escapes, and a line longer than 300 characters is cut with a count of
/// what was left out.
pub fn printable(message: &str) -> String {
    const MAX: usize = 300;
    let mut out = String::with_capacity(message.len().min(MAX + 40));
    let total = message.chars().count();
    for (shown, ch) in message.chars().enumerate() {
        if shown >= MAX {
            out.push_str(&format!("… ({} more characters)", total - shown));
            break;
        }
        match ch {
            '\n' | '\t' => out.push(ch),
            c if (c as u32) < 0x20 || c as u32 == 0x7f => out.push_str(&format!("\\x{:02x}", c as u32)),
            '\u{fffd}' => out.push_str("\\u{fffd}"),
            c if c.is_control() => out.push_str(&format!("\\u{{{:x}}}", c as u32)),
            c => out.push(c),
        }
    }
    out
}

/// An SQL identifier, double-quoted.
pub fn quote_ident(s: &str) -> String {
    format!("\"{}\"", s.replace('"', "\"\""))
}

/// `1 clip`, `2 clips`, `0 clips`.
pub fn count(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn printable_escapes_bytes_and_cuts_long_lines() {
        assert_eq!(printable("bad token 'ab'"), "bad token 'ab'");
        assert_eq!(printable("got \u{0}\u{1b}[0m\u{fffd}x"), "got \\x00\\x1b[0m\\u{fffd}x");
        assert_eq!(printable("a\u{85}b"), "a\\u{85}b");
        let long = "x".repeat(1000);
        let p = printable(&long);
        assert!(p.starts_with(&"x".repeat(300)));
        assert!(p.ends_with("… (700 more characters)"), "{p}");
        assert_eq!(printable("line 1\nline 2\tend"), "line 1\nline 2\tend");
    }

    #[test]
    fn plurals() {
        assert_eq!(count(1, "clip", "clips"), "1 clip");
        assert_eq!(count(0, "clip", "clips"), "0 clips");
        assert_eq!(count(2, "bad file", "bad files"), "2 bad files");
    }

    #[test]
    fn connection_errors_carry_their_cause() {
        // Port 1 on the loopback: nothing listens there.
        let e = connect("host=127.0.0.1 port=1 user=nobody dbname=none connect_timeout=5")
            .err()
            .expect("nothing listens on port 1");
        assert!(
            e.starts_with("connecting to 127.0.0.1:1/none: error connecting to server: "),
            "{e}"
        );
        assert!(e.to_lowercase().contains("refused"), "{e}");
        assert_eq!(describe("postgres://u:secret@h:5433/db"), "h:5433/db");
        let e = connect("postgres://u:secret@127.0.0.1:1/db").err().unwrap_or_default();
        assert!(e.contains("127.0.0.1:1/db") && !e.contains("secret"), "{e}");
    }
}
