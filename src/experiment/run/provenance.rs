//! Where a run's numbers came from: the build (mmrl version, git commit and dirty flag, the
//! binary's SHA-256, rustc), the machine (CPU model, family / model / caches, host, threads) and the instruction-set level
//! each kernel family dispatched to, with the run's start and end times. Recorded in every
//! `summary.json` and as a comment at the end of `config.toml`.
//!
//! Runs on CPUs of different instruction-set levels compute different numbers from the first
//! update (the AVX-512 and AVX2 micro-kernels sum in other orders), so `mmrl report` refuses to put
//! them in one cell unless told to ([`Isa::key`] is what it compares).

use serde::{Deserialize, Serialize};
use sha2::Digest;

/// The instruction-set level each CPU kernel family picks on this machine, at run time.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Isa {
    /// gemm's matmul micro-kernels (burn's matmuls and the conv layer's im2col route): built
    /// with `x86-v4`, so AVX-512F where the CPU has it.
    pub gemm: String,
    /// burn flex's SIMD layer (macerator: reductions, pooling, bias, element-wise ops), built
    /// with its `avx512` feature.
    pub burn_simd: String,
    /// mmrl's own direct conv kernels (`engine::conv::direct`): AVX2 + FMA or the gemm route.
    /// This names the kernels' numerics: where the CPU has AVX-512F the 16-channel blocks run
    /// on AVX-512 tiles, which compute every output as the same chain of fused multiply-adds
    /// and give the AVX2 tiles' bits (tested in `direct.rs` and `tests/update_pinned.rs`), so
    /// the key stays `avx2+fma` and runs of either tile width share cells.
    pub conv: String,
}

impl Isa {
    /// What this machine dispatches to.
    pub fn detect() -> Isa {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let v3 = has!("avx2") && has!("fma") && has!("bmi1") && has!("bmi2") && has!("f16c") && has!("lzcnt");
            let v4 =
                v3 && has!("avx512f") && has!("avx512bw") && has!("avx512cd") && has!("avx512dq") && has!("avx512vl");
            let level = |v4: bool, v3: bool| {
                if v4 {
                    "x86-64-v4"
                } else if v3 {
                    "x86-64-v3"
                } else {
                    "x86-64 below v3"
                }
            };
            Isa {
                gemm: level(has!("avx512f"), has!("avx2") && has!("fma")).into(),
                burn_simd: level(v4, v3).into(),
                conv: if has!("avx2") && has!("fma") { "avx2+fma" } else { "gemm route" }.into(),
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            let arch = std::env::consts::ARCH.to_string();
            Isa { gemm: arch.clone(), burn_simd: arch, conv: "gemm route".into() }
        }
    }

    /// One string for comparing runs: equal keys, the same kernels.
    pub fn key(&self) -> String {
        format!("gemm {}, simd {}, conv {}", self.gemm, self.burn_simd, self.conv)
    }
}

/// Everything recorded about where and how a run was computed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// mmrl's crate version.
    pub mmrl_version: String,
    /// The git commit the binary was built from ("unknown" outside a checkout).
    pub git_commit: String,
    /// Whether tracked files differed from that commit at build time ("unknown" without git).
    pub git_dirty: String,
    /// SHA-256 of the running binary ("unknown" when it cannot be read).
    pub binary_sha256: String,
    /// `rustc --version` of the build.
    pub rustc: String,
    /// The CPU's model name (`/proc/cpuinfo`; in a VM often only the vendor's family name, e.g.
    /// "AMD EPYC").
    pub cpu_model: String,
    /// The CPU's family, model and caches ([`cpu_id`]): what tells apart two CPUs of one model
    /// name (empty in runs recorded before it existed).
    #[serde(default)]
    pub cpu_id: String,
    /// The CPU's vendor, family, model, stepping and caches as separate fields ([`CpuInfo`]);
    /// absent in runs recorded before they were.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cpu: Option<CpuInfo>,
    /// The instruction-set level of each kernel family.
    pub isa: Isa,
    /// Worker threads (rayon's pool).
    pub threads: usize,
    /// The host name.
    pub host: String,
    /// When this process started the run (UTC, RFC 3339).
    pub started: String,
    /// When it finished (UTC, RFC 3339); empty until then.
    #[serde(default)]
    pub finished: String,
    /// The step this process started at (1 for a fresh run, later for a resumed one, whose earlier
    /// steps may have run elsewhere: the start's provenance is in `config.toml`).
    #[serde(default = "one")]
    pub first_step: usize,
}

fn one() -> usize {
    1
}

impl Provenance {
    /// This process, now, starting at `first_step`.
    pub fn now(first_step: usize) -> Provenance {
        let cpu = CpuInfo::detect();
        Provenance {
            mmrl_version: env!("CARGO_PKG_VERSION").into(),
            git_commit: env!("MMRL_GIT_COMMIT").into(),
            git_dirty: env!("MMRL_GIT_DIRTY").into(),
            binary_sha256: binary_sha256(),
            rustc: env!("MMRL_RUSTC").into(),
            cpu_model: cpu_model(),
            cpu_id: cpu.id_text(),
            cpu: Some(cpu),
            isa: Isa::detect(),
            threads: rayon::current_num_threads(),
            host: host_name(),
            started: utc_now(),
            finished: String::new(),
            first_step,
        }
    }

    /// The same, marked finished now.
    pub fn finished_now(mut self) -> Provenance {
        self.finished = utc_now();
        self
    }

    /// The commit with its dirty flag, short: `0123abcd` or `0123abcd+dirty`.
    pub fn commit_label(&self) -> String {
        let short: String = self.git_commit.chars().take(8).collect();
        if self.git_dirty == "true" { format!("{short}+dirty") } else { short }
    }

    /// The CPU for a report's table: the model name, then family, model and stepping where
    /// recorded (`AMD EPYC (family 25 model 1 stepping 1)`; runs from before [`Provenance::cpu`]
    /// existed give family and model, runs from before [`Provenance::cpu_id`] the name alone).
    pub fn cpu_label(&self) -> String {
        if let Some(c) = &self.cpu {
            return format!("{} (family {} model {} stepping {})", self.cpu_model, c.family, c.model, c.stepping);
        }
        match self.cpu_id.split(';').next().map(str::trim).filter(|f| !f.is_empty()) {
            Some(family_model) => format!("{} ({family_model})", self.cpu_model),
            None => self.cpu_model.clone(),
        }
    }

    /// The comment block appended to a run's `config.toml` (every line starts with
    /// [`CONFIG_MARKER`], so readers can strip it: [`without_provenance`]).
    pub fn config_comment(&self) -> String {
        format!(
            "{CONFIG_MARKER} mmrl {} commit {} rustc {}\n{CONFIG_MARKER} binary sha256 {}\n\
             {CONFIG_MARKER} cpu {} ({}; {}), {} thread(s), host {}, started {}\n",
            self.mmrl_version,
            self.commit_label(),
            self.rustc,
            self.binary_sha256,
            self.cpu_model,
            self.cpu_id,
            self.isa.key(),
            self.threads,
            self.host,
            self.started
        )
    }
}

/// The first characters of each provenance line in `config.toml`.
pub const CONFIG_MARKER: &str = "# provenance:";

/// `config.toml`'s text without its provenance lines: the resolved config that runs compare.
pub fn without_provenance(text: &str) -> String {
    text.split_inclusive('\n').filter(|l| !l.starts_with(CONFIG_MARKER)).collect()
}

/// The running binary's SHA-256, hashed once per process (a `--jobs 1` study starts many runs).
fn binary_sha256() -> String {
    static HASH: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    HASH.get_or_init(hash_current_exe).clone()
}

fn hash_current_exe() -> String {
    let Ok(exe) = std::env::current_exe() else { return "unknown".into() };
    let Ok(mut file) = std::fs::File::open(exe) else { return "unknown".into() };
    let mut hasher = sha2::Sha256::new();
    match std::io::copy(&mut file, &mut hasher) {
        Ok(_) => format!("{:x}", hasher.finalize()),
        Err(_) => "unknown".into(),
    }
}

fn cpu_model() -> String {
    std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
        })
        .unwrap_or_else(|| "unknown".into())
}

/// This CPU's family and model (`/proc/cpuinfo`) and cpu0's caches (sysfs), as
/// `family 25 model 1; caches L1 Data 32K, L1 Instruction 32K, L2 Unified 512K, L3 Unified 32768K`
/// ("unknown" for what cannot be read). gemm sizes its blocks from the caches, so two CPUs of one
/// instruction-set level but other caches need not agree in the last bit; `tests/update_pinned.rs`
/// keys its digests by this.
pub fn cpu_id() -> String {
    CpuInfo::detect().id_text()
}

/// The CPU as `/proc/cpuinfo` (its first processor) and cpu0's sysfs caches describe it; a field
/// that cannot be read is `unknown`.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CpuInfo {
    /// `vendor_id` (`AuthenticAMD`, `GenuineIntel`).
    pub vendor: String,
    /// `cpu family` (a decimal number as the kernel prints it).
    pub family: String,
    /// `model`.
    pub model: String,
    /// `stepping`.
    pub stepping: String,
    /// Each cache level of cpu0: `L1 Data 32K`, `L2 Unified 512K`, ... (empty where sysfs has none).
    pub caches: Vec<String>,
}

impl CpuInfo {
    /// This machine's CPU.
    pub fn detect() -> CpuInfo {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        CpuInfo::parse(&cpuinfo, cpu0_caches())
    }

    /// [`cpu_id`]'s text: `family F model M; caches ...` (`unknown` without caches).
    pub fn id_text(&self) -> String {
        let caches = if self.caches.is_empty() { "unknown".to_string() } else { self.caches.join(", ") };
        format!("family {} model {}; caches {caches}", self.family, self.model)
    }

    /// The fields of the first processor in `cpuinfo` (the text of `/proc/cpuinfo`).
    pub fn parse(cpuinfo: &str, caches: Vec<String>) -> CpuInfo {
        let first = cpuinfo.split("\n\n").next().unwrap_or_default();
        let field = |name: &str| {
            first
                .lines()
                .find(|l| l.split(':').next().is_some_and(|k| k.trim() == name))
                .and_then(|l| l.split_once(':'))
                .map(|(_, v)| v.trim().to_string())
                .filter(|v| !v.is_empty())
                .unwrap_or_else(|| "unknown".to_string())
        };
        CpuInfo {
            vendor: field("vendor_id"),
            family: field("cpu family"),
            model: field("model"),
            stepping: field("stepping"),
            caches,
        }
    }
}

/// cpu0's caches from sysfs: `L<level> <type> <size>` each.
fn cpu0_caches() -> Vec<String> {
    (0..8)
        .map_while(|i| {
            let dir = format!("/sys/devices/system/cpu/cpu0/cache/index{i}");
            let read = |f: &str| std::fs::read_to_string(format!("{dir}/{f}")).ok().map(|t| t.trim().to_string());
            Some(format!("L{} {} {}", read("level")?, read("type")?, read("size")?))
        })
        .collect()
}

fn host_name() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .ok()
        .filter(|h| !h.is_empty())
        .unwrap_or_else(|| "unknown".into())
}

/// Now, as `YYYY-MM-DDTHH:MM:SSZ`.
pub fn utc_now() -> String {
    let secs = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_secs());
    rfc3339(secs)
}

/// Seconds since the Unix epoch as `YYYY-MM-DDTHH:MM:SSZ` (proleptic Gregorian, UTC).
pub fn rfc3339(secs: u64) -> String {
    let (days, rem) = (secs / 86_400, secs % 86_400);
    // Civil date from a day count (Hinnant's days-to-civil, era of 400 years).
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1_460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z", rem / 3600, rem % 3600 / 60, rem % 60)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_are_civil() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339(1_798_761_599), "2026-12-31T23:59:59Z");
    }

    #[test]
    fn provenance_lines_strip_back_to_the_config() {
        let config = "# run: variant A / condition C / seed 0 / 10 steps\n[sac]\nlr = 0.001\n";
        let p = Provenance::now(1);
        let written = format!("{config}{}", p.config_comment());
        assert_ne!(written, config);
        assert_eq!(without_provenance(&written), config);
        assert!(!p.git_commit.is_empty() && p.threads >= 1);
        assert!(p.binary_sha256.len() == 64 || p.binary_sha256 == "unknown");
    }

    #[test]
    fn the_cpu_label_adds_family_and_model_where_recorded() {
        let mut p = Provenance::now(1);
        p.cpu_model = "AMD EPYC".into();
        p.cpu = None;
        p.cpu_id = "family 25 model 1; caches L1 Data 32K, L2 Unified 512K".into();
        assert_eq!(p.cpu_label(), "AMD EPYC (family 25 model 1)");
        p.cpu_id = String::new();
        assert_eq!(p.cpu_label(), "AMD EPYC");
        // A summary written before the field existed reads back with it empty.
        let mut json = serde_json::to_value(&p).unwrap();
        json.as_object_mut().unwrap().remove("cpu_id");
        let old: Provenance = serde_json::from_value(json).unwrap();
        assert_eq!(old.cpu_id, "");
    }

    #[test]
    fn cpu_fields_come_from_the_first_processor() {
        let text = "processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 1\n\
                    model name\t: AMD EPYC 7763\nstepping\t: 1\n\nprocessor\t: 1\nvendor_id\t: Other\n";
        let c = CpuInfo::parse(text, vec!["L2 Unified 512K".into()]);
        assert_eq!((c.vendor.as_str(), c.family.as_str(), c.model.as_str()), ("AuthenticAMD", "25", "1"));
        assert_eq!(c.stepping, "1");
        assert_eq!(c.caches, vec!["L2 Unified 512K".to_string()]);
        let none = CpuInfo::parse("", Vec::new());
        assert_eq!((none.vendor.as_str(), none.stepping.as_str()), ("unknown", "unknown"));
        let mut p = Provenance::now(1);
        p.cpu_model = "AMD EPYC".into();
        p.cpu = Some(c);
        assert_eq!(p.cpu_label(), "AMD EPYC (family 25 model 1 stepping 1)");
    }

    #[test]
    fn the_cpu_id_names_family_model_and_caches() {
        let id = cpu_id();
        assert!(id.starts_with("family ") && id.contains(" model ") && id.contains("; caches "), "{id}");
        if std::path::Path::new("/sys/devices/system/cpu/cpu0/cache/index0/size").exists() {
            assert!(id.contains("L1 "), "{id}");
        }
    }
}
