//! Wall-clock durations on the command line (`--no-start-after 90m`).

use std::time::Duration;

/// A duration written as a whole number and a unit: `45s`, `90m`, `2h` (`0s` allowed).
pub fn parse_duration(text: &str) -> Result<Duration, String> {
    let text = text.trim();
    let split = text.find(|c: char| !c.is_ascii_digit()).unwrap_or(text.len());
    let (number, unit) = text.split_at(split);
    let wrong = || format!("`{text}` is not a duration: give a whole number and a unit s, m or h (`45s`, `90m`, `2h`)");
    let n: u64 = number.parse().map_err(|_| wrong())?;
    let seconds_per = match unit {
        "s" => 1,
        "m" => 60,
        "h" => 3600,
        _ => return Err(wrong()),
    };
    n.checked_mul(seconds_per).map(Duration::from_secs).ok_or_else(|| format!("`{text}` is too long a duration"))
}

#[cfg(test)]
mod tests {
    use super::parse_duration;
    use std::time::Duration;

    #[test]
    fn units() {
        assert_eq!(parse_duration("45s"), Ok(Duration::from_secs(45)));
        assert_eq!(parse_duration("90m"), Ok(Duration::from_secs(5400)));
        assert_eq!(parse_duration("2h"), Ok(Duration::from_secs(7200)));
        assert_eq!(parse_duration("0s"), Ok(Duration::ZERO));
    }

    #[test]
    fn refusals_name_the_forms() {
        for bad in ["", "90", "m", "1.5h", "-3m", "2d", "2 h", "h2"] {
            let err = parse_duration(bad).unwrap_err();
            assert!(err.contains("`45s`, `90m`, `2h`"), "{bad}: {err}");
        }
        assert!(parse_duration("99999999999999999h").unwrap_err().contains("too long"));
    }
}
