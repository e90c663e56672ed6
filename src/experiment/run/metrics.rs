//! Metrics in long CSV format (`step,metric,value`), CleanRL-style names.

use crate::engine::checkpoint::write_atomically;
use std::fmt::Write;
use std::path::{Path, PathBuf};

/// Metrics collected in memory and flushed atomically to a CSV file.
#[derive(Debug)]
pub struct MetricsLog {
    path: PathBuf,
    text: String,
}

impl MetricsLog {
    /// A log that will be written to `path`.
    pub fn new(path: &Path) -> Self {
        Self { path: path.to_path_buf(), text: "step,metric,value\n".into() }
    }

    /// Record `value` of `metric` at `step`.
    pub fn record(&mut self, step: usize, metric: &str, value: f64) {
        let _ = writeln!(self.text, "{step},{metric},{value}");
    }

    /// Write the whole log (temporary file + rename) and the TensorBoard event file beside it.
    pub fn flush(&self) -> std::io::Result<()> {
        write_atomically(&self.path, self.text.as_bytes())?;
        let dir = self.path.parent().unwrap_or(Path::new("."));
        crate::experiment::tensorboard::write_from_csv(dir, &self.text)
    }

    /// Continue from CSV text saved earlier (a checkpoint's).
    pub fn restore(&mut self, text: &str) {
        self.text = text.to_string();
    }

    /// The CSV text so far.
    pub fn text(&self) -> &str {
        &self.text
    }
}

/// Mean and population standard deviation.
pub fn mean_std(values: &[f64]) -> (f64, f64) {
    if values.is_empty() {
        return (f64::NAN, f64::NAN);
    }
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
    (mean, var.sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_and_std_by_hand() {
        let (m, s) = mean_std(&[1.0, 2.0, 3.0, 4.0]);
        assert_eq!(m, 2.5);
        assert!((s - 1.25f64.sqrt()).abs() < 1e-12);
    }
}
