//! The committed header, `include/bearing_nav.h`, is what cbindgen makes of
//! this crate now. After a change to the ABI, regenerate it with
//! `BN_BLESS_HEADER=1 cargo test -p bn-ffi --test header` and commit it.

#![allow(clippy::unwrap_used)] // tests may unwrap

use std::path::Path;

fn generate() -> String {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    let mut out = Vec::new();
    cbindgen::Builder::new()
        .with_crate(crate_dir)
        .with_config(config)
        .generate()
        .unwrap()
        .write(&mut out);
    String::from_utf8(out).unwrap()
}

#[test]
fn committed_header_equals_a_fresh_generation() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../include/bearing_nav.h");
    let fresh = generate();
    if std::env::var_os("BN_BLESS_HEADER").is_some() {
        std::fs::write(&path, &fresh).unwrap();
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == fresh,
        "include/bearing_nav.h is not what cbindgen generates from crates/bn-ffi: \
         regenerate it with `BN_BLESS_HEADER=1 cargo test -p bn-ffi --test header`"
    );
}

#[test]
fn the_header_declares_the_whole_abi() {
    let h = generate();
    for item in [
        "#define BN_ABI_VERSION 1",
        "#define BN_ALIGN 16",
        "uint32_t bn_abi_version(void);",
        "const char *bn_version(void);",
        "const char *bn_status_name(int32_t code);",
        "typedef struct bn_estimator bn_estimator;",
        "size_t bn_estimator_size(uint32_t kind);",
        "enum bn_status bn_estimator_step(",
        "enum bn_status bn_lstm_init(",
        "enum bn_status bn_bearing_nav_init(",
        "enum bn_status bn_method_step(",
        "enum bn_status bn_controller_step(",
        "BN_ERR_MISALIGNED = 3,",
    ] {
        assert!(h.contains(item), "the header lacks `{item}`:\n{h}");
    }
    // Every function and struct field is documented.
    let undocumented: Vec<&str> = h
        .lines()
        .collect::<Vec<_>>()
        .windows(2)
        .filter(|w| {
            // A function declaration starts in column 0; a struct field
            // or enum variant is indented by two spaces (continuation lines
            // of a declaration by more).
            let function = !w[1].starts_with([' ', '#', '/', '*', '}']) && w[1].contains('(');
            let member = w[1].starts_with("  ")
                && !w[1].starts_with("   ")
                && (w[1].ends_with(';') || w[1].ends_with(','));
            (function || member) && !w[0].trim_end().ends_with("*/")
        })
        .map(|w| w[1])
        .collect();
    assert!(
        undocumented.is_empty(),
        "undocumented in the header: {undocumented:#?}"
    );
}
