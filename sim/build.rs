//! Makes the MuJoCo shared library (installed by `scripts/setup-mujoco.sh`) available at link and
//! run time: it is copied into `OUT_DIR`, which Cargo puts on the dynamic-library search path for
//! `cargo run`/`cargo test`/`cargo bench`, and is also added as an rpath for this crate's own test,
//! bench and example binaries. So no `LD_LIBRARY_PATH` is needed.

use std::env;
use std::fs;
use std::path::{Path, PathBuf};

const MUJOCO_VERSION: &str = "3.17.0";

fn fail(msg: &str) -> ! {
    eprintln!("\nerror: {msg}\n");
    println!("cargo::warning={}", msg.replace('\n', " "));
    std::process::exit(1);
}

fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    println!("cargo::rerun-if-changed=build.rs");
    if env::var_os("DOCS_RS").is_some() {
        return;
    }
    let manifest = PathBuf::from(env::var("CARGO_MANIFEST_DIR").expect("CARGO_MANIFEST_DIR"));
    let lib_dir = env::var_os("MUJOCO_DYNAMIC_LINK_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| manifest.join("../third_party/mujoco/lib"));
    let soname = format!("libmujoco.so.{MUJOCO_VERSION}");
    let lib = lib_dir.join(&soname);
    println!("cargo::rerun-if-changed={}", lib.display());

    let target_os = env::var("CARGO_CFG_TARGET_OS").unwrap_or_default();
    if target_os != "linux" {
        fail(&format!(
            "synergait-sim supports Linux only for now (target OS '{target_os}'); \
             scripts/setup-mujoco.sh installs the Linux library."
        ));
    }
    if !lib.is_file() {
        fail(&format!(
            "MuJoCo {MUJOCO_VERSION} is not installed: '{}' is missing.\n\
             Run `scripts/setup-mujoco.sh` from the repository root (it downloads the mujoco=={MUJOCO_VERSION} \
             wheel from PyPI with pip, checks it and unpacks the library into third_party/mujoco/).",
            lib.display()
        ));
    }

    let out = PathBuf::from(env::var("OUT_DIR").expect("OUT_DIR")).join("mujoco-lib");
    if let Err(e) = copy_lib(&lib, &out, &soname) {
        fail(&format!("could not copy '{}' into '{}': {e}", lib.display(), out.display()));
    }
    println!("cargo::rustc-link-search=native={}", out.display());
    println!("cargo::rustc-link-arg=-Wl,-rpath,{}", out.display());
}

fn copy_lib(lib: &Path, out: &Path, soname: &str) -> std::io::Result<()> {
    fs::create_dir_all(out)?;
    let dst = out.join(soname);
    let fresh = match (fs::metadata(lib), fs::metadata(&dst)) {
        (Ok(a), Ok(b)) => a.len() != b.len() || a.modified()? > b.modified()?,
        _ => true,
    };
    if fresh {
        let tmp = out.join(format!("{soname}.tmp"));
        fs::copy(lib, &tmp)?;
        fs::rename(&tmp, &dst)?;
    }
    let link = out.join("libmujoco.so");
    if fs::symlink_metadata(&link).is_err() {
        std::os::unix::fs::symlink(soname, &link)?;
    }
    Ok(())
}
