//! Names that become directory names (study, variant, condition) must be safe ones.

/// `Ok` if `name` is a safe single path component: 1-64 characters from `A-Z a-z 0-9 . _ -`,
/// not starting with `.` (so never `.` or `..`).
pub fn check_safe_name(name: &str) -> Result<(), String> {
    let ok_chars = name.chars().all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'));
    if name.is_empty() || name.len() > 64 || !ok_chars || name.starts_with('.') {
        return Err(format!(
            "`{}` is not a safe directory name: use 1-64 characters from A-Z a-z 0-9 . _ - \
             not starting with `.`",
            // Escaped, so a control character (ESC, NUL) in a refused name never reaches the terminal.
            name.escape_debug()
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::check_safe_name;

    #[test]
    fn a_refused_name_is_echoed_escaped() {
        let err = check_safe_name("bad\u{1b}[31mred\0").unwrap_err();
        assert!(err.contains("`bad\\u{1b}[31mred\\0`"), "{err}");
        assert!(!err.contains('\u{1b}') && !err.contains('\0'), "{err:?}");
    }

    #[test]
    fn accepts_plain_names_and_rejects_paths() {
        for ok in ["HAVE", "gve-2", "ClearNoon", "a.b_c"] {
            assert!(check_safe_name(ok).is_ok(), "{ok}");
        }
        for bad in ["", "..", ".", "a/b", "../x", ".hidden", "with space", "naïve", &"x".repeat(65)] {
            assert!(check_safe_name(bad).is_err(), "{bad}");
        }
    }
}
