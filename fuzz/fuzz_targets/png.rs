#![no_main]
libfuzzer_sys::fuzz_target!(|data: &[u8]| {
    gonio::fuzzing::parse("png", data);
});
