//! With the `mujoco` feature: record where the MuJoCo library was linked from, so that the `dmc`
//! env finds the model files the setup script put beside it (`MMRL_MUJOCO_LIB_DIR`, read by
//! `DmcConfig::suite_dir`) and this crate's own tests find the library at run time (an rpath;
//! the root crate's build script adds the same rpath to mmrl's binaries).

fn main() {
    println!("cargo::rerun-if-changed=build.rs");
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    match std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        Ok(dir) if !dir.is_empty() => {
            println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
            println!("cargo::rustc-env=MMRL_MUJOCO_LIB_DIR={dir}");
        }
        _ => println!(
            "cargo::warning=feature `mujoco` without MUJOCO_DYNAMIC_LINK_DIR: run scripts/setup-mujoco.sh and export the directory it prints"
        ),
    }
}
