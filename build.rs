// With the `mujoco` feature, embeds the MuJoCo library directory (`native/mujoco`, set as
// `MUJOCO_DYNAMIC_LINK_DIR` by the workspace's `.cargo/config.toml`) as the RUNPATH of this
// package's binaries, tests, benches and examples, so they run with no variable set by hand.
// A build script's link arguments reach only its own package's targets, hence one per package.
fn main() {
    println!("cargo::rerun-if-env-changed=MUJOCO_DYNAMIC_LINK_DIR");
    if std::env::var_os("CARGO_FEATURE_MUJOCO").is_none() {
        return;
    }
    if let Ok(dir) = std::env::var("MUJOCO_DYNAMIC_LINK_DIR") {
        if dir.contains(',') {
            println!(
                "cargo::error=MUJOCO_DYNAMIC_LINK_DIR {dir} contains a comma, which -Wl,-rpath cannot carry"
            );
            std::process::exit(1);
        }
        println!("cargo::rustc-link-arg=-Wl,-rpath,{dir}");
    }
}
