// Export the cargo profile to the crate, so Python can refuse to time a debug build, and tell
// native.rs where the generated parameter layout is (AUTOBERTH_SOLVER_DIR overrides the default
// build/solver, for the scaling study's per-size builds).
fn main() {
    let profile = std::env::var("PROFILE").unwrap_or_else(|_| "unknown".into());
    println!("cargo:rustc-env=PROFILE={profile}");
    let dir = std::env::var("AUTOBERTH_SOLVER_DIR").unwrap_or_else(|_| {
        format!("{}/../../build/solver", std::env::var("CARGO_MANIFEST_DIR").unwrap())
    });
    println!("cargo:rustc-env=AUTOBERTH_LAYOUT={dir}/layout.rs");
    println!("cargo:rerun-if-env-changed=AUTOBERTH_SOLVER_DIR");
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed={dir}/layout.rs");
}
