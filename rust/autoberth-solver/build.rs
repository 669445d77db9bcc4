// Export to the crate the cargo profile, so Python can refuse to time a debug build; the
// compiler flags and the optimization_engine version actually locked (Cargo.lock), so
// provenance measures them rather than repeating them; and where the generated parameter
// layout is (../../build/solver, beside the crate as in the repository, also in the scaling
// study's per-size copies).
fn main() {
    let profile = std::env::var("PROFILE").unwrap_or_else(|_| "unknown".into());
    println!("cargo:rustc-env=PROFILE={profile}");
    // the compiler flags (build.sh: -C target-cpu=native unless RUSTFLAGS says otherwise)
    let flags = std::env::var("CARGO_ENCODED_RUSTFLAGS").unwrap_or_default().replace('\x1f', " ");
    println!("cargo:rustc-env=AUTOBERTH_RUSTFLAGS={flags}");
    let manifest = std::env::var("CARGO_MANIFEST_DIR").unwrap();
    let lock = std::fs::read_to_string(format!("{manifest}/Cargo.lock")).unwrap_or_default();
    let version = lock
        .split("[[package]]")
        .find(|p| p.contains("name = \"optimization_engine\""))
        .and_then(|p| p.lines().find_map(|l| l.strip_prefix("version = ")))
        .map(|v| v.trim().trim_matches('"').to_string())
        .unwrap_or_else(|| "unknown".into());
    println!("cargo:rustc-env=ENGINE_VERSION={version}");
    println!("cargo:rerun-if-changed=Cargo.lock");
    let dir = format!("{manifest}/../../build/solver");
    println!("cargo:rustc-env=AUTOBERTH_LAYOUT={dir}/layout.rs");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed={dir}/layout.rs");
}
