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

/// A duration in the form [`parse_duration`] reads, in the largest unit that divides it
/// exactly (`7200 s` is `2h`, `5400 s` is `90m`); sub-second parts are dropped.
pub fn format_duration(duration: Duration) -> String {
    let seconds = duration.as_secs();
    match seconds {
        0 => "0s".to_string(),
        s if s % 3600 == 0 => format!("{}h", s / 3600),
        s if s % 60 == 0 => format!("{}m", s / 60),
        s => format!("{s}s"),
    }
}

#[cfg(test)]
mod tests {
    use super::{format_duration, parse_duration};
    use std::time::Duration;

    #[test]
    fn units() {
        assert_eq!(parse_duration("45s"), Ok(Duration::from_secs(45)));
        assert_eq!(parse_duration("90m"), Ok(Duration::from_secs(5400)));
        assert_eq!(parse_duration("2h"), Ok(Duration::from_secs(7200)));
        assert_eq!(parse_duration("0s"), Ok(Duration::ZERO));
    }

    #[test]
    fn formatting_reads_back_in_the_largest_exact_unit() {
        for (text, shown) in [("2h", "2h"), ("120m", "2h"), ("90m", "90m"), ("45s", "45s"), ("60s", "1m"), ("0s", "0s")]
        {
            let duration = parse_duration(text).unwrap();
            assert_eq!(format_duration(duration), shown, "{text}");
            assert_eq!(parse_duration(shown), Ok(duration), "{text}");
        }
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
